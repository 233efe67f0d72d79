"""`glovebox`: the one command, with a sub-command per job."""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from pathlib import Path

from planner.errors import GloveboxError

DEFAULT_PREFIX = "glovebox/valkyrie"
RECORDED_SCENE = "scene name or .toml path (default: the scene attached to the recording)"


def _plan(args) -> int:
    from planner.model import load_robot
    from planner.plan import Planner
    from planner.report import plan_document, table, write
    from planner.scene import load_scene

    scene = load_scene(args.scene)
    robot = load_robot(scene.robot)
    planner = Planner(robot, scene, _options(args))
    doc = plan_document(planner, planner.plan())
    write(doc, Path(args.out))
    print(table(doc))
    print(f"wrote {Path(args.out) / 'plan.json'} and configurations.png, zmp.png, forces.png")
    if not doc["feasible"]:
        print("plan is NOT feasible: at least one waypoint failed; see the reasons above", file=sys.stderr)
        return 1
    return 0


def _options(args):
    from planner.nlp import Options

    return Options(solver=args.solver, balance=args.balance, torque_limits=not args.no_torque_limits)


def _endpoints(args, mode: str, listen: list[str], connect: list[str]):
    from glovebox.session import Endpoints

    config = Path(args.zenoh_config) if args.zenoh_config else None
    if config is not None and not config.is_file():
        raise GloveboxError(f"--zenoh-config {config}: no such file")
    return Endpoints(mode=mode, listen=tuple(args.listen or listen), connect=tuple(args.connect or connect), config_file=config)


def _until_signal(run) -> int:
    """Run `run(stop)` until SIGINT or SIGTERM sets stop; sessions close on every path."""
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    run(stop)
    return 0


def _bridge(args) -> int:
    from bridge.service import Bridge, BridgeConfig
    from glovebox.session import ROUTER

    cfg = BridgeConfig(
        endpoints=_endpoints(args, "router", [ROUTER], []),
        prefix=args.prefix,
        scene=args.scene,
        state_hz=args.state_rate,
        watchdog_ms=args.watchdog_ms,
        path_tolerance=args.path_tolerance,
        bar_mass=args.bar_mass,
        q_noise=args.q_noise,
        force_noise=args.force_noise,
        seed=args.seed,
        stats=Path(args.stats) if args.stats else None,
        cpus_awake=not args.let_cpus_sleep,
    )
    return _until_signal(Bridge(cfg).run)


def _planner(args) -> int:
    from glovebox.session import ROUTER
    from planner.service import PlannerConfig, PlannerService

    cfg = PlannerConfig(
        endpoints=_endpoints(args, "client", [], [ROUTER]),
        prefix=args.prefix,
        scene=args.scene,
        rate_hz=args.rate,
        segment_s=args.segment_time,
        options=_options(args),
        cmd_qos=args.cmd_qos,
        cpus_awake=not args.let_cpus_sleep,
    )
    return _until_signal(PlannerService(cfg).run)


def _app(args) -> int:
    from app.service import App, AppConfig
    from glovebox.session import ROUTER

    cfg = AppConfig(
        endpoints=_endpoints(args, "client", [], [ROUTER]), prefix=args.prefix, scene=args.scene, host=args.host, port=args.port
    )
    return _until_signal(App(cfg).run)


def _record(args) -> int:
    from glovebox.record import RecordConfig, Recorder
    from glovebox.session import ROUTER

    cfg = RecordConfig(
        endpoints=_endpoints(args, "client", [], [ROUTER]), prefix=args.prefix, out=Path(args.out), scene=args.scene
    )
    return _until_signal(Recorder(cfg).run)


def _replay(args) -> int:
    from app.replay import replay

    return _until_signal(lambda stop: replay(Path(args.file), args.host, args.port, stop, scene_name=args.scene))


def _report(args) -> int:
    from glovebox.session_report import report

    print(report(Path(args.file), Path(args.out), args.scene))
    return 0


def _up(args) -> int:
    from glovebox.up import up

    return up(args)


def _zenoh_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--prefix", default=DEFAULT_PREFIX, help="key prefix (default %(default)s)")
    p.add_argument("--connect", action="append", metavar="ENDPOINT", help="zenoh endpoint to connect to (repeatable)")
    p.add_argument("--listen", action="append", metavar="ENDPOINT", help="zenoh endpoint to listen on (repeatable)")
    p.add_argument("--zenoh-config", metavar="FILE", help="a zenoh JSON5 config file; --connect/--listen override its endpoints")


def _solver_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scene", default="paper", help="scene name in assets/scenes, or a .toml path")
    p.add_argument("--solver", choices=("sqp", "ipopt"), default="sqp")
    p.add_argument("--balance", choices=("none", "uniform"), default="none")
    p.add_argument("--no-torque-limits", action="store_true", help="drop the joint-torque constraints")


def _realtime_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--let-cpus-sleep",
        action="store_true",
        help="do not hold idle CPUs awake (saves power; an idle CPU may then add up to ~1 ms to each command)",
    )


def _bridge_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--state-rate", type=float, default=100.0, help="state publishing rate, Hz (default %(default)s)")
    p.add_argument("--watchdog-ms", type=float, default=20.0, help="hold after this long without a valid command")
    p.add_argument("--path-tolerance", type=float, default=0.02, help="rad a command may stray from the approved path")
    p.add_argument("--bar-mass", type=float, help="simulated bar mass, kg (default: the scene's)")
    p.add_argument("--q-noise", type=float, default=0.0, help="simulated joint sensor noise, rad (std)")
    p.add_argument("--force-noise", type=float, default=0.0, help="simulated support-force sensor noise, N (std)")
    p.add_argument("--seed", type=int, help="noise seed")
    p.add_argument("--stats", metavar="FILE.npy", help="write every command's (seq, stamp, receipt) ns here on exit")


def _planner_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--rate", type=float, default=500.0, help="command rate, Hz, up to 1000 (default %(default)s)")
    p.add_argument("--segment-time", type=float, default=0.5, help="execution time per waypoint segment, s")
    p.add_argument("--cmd-qos", choices=("realtime", "default"), default="realtime", help="Zenoh QoS of the command stream")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="glovebox", description="Contact-implicit glovebox supervisor")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("plan", help="plan the scene's path and write plan.json and the paper's figures")
    _solver_args(p)
    p.add_argument("--out", required=True, help="output directory")
    p.set_defaults(run=_plan)

    p = sub.add_parser("bridge", help="the robot bridge and safety authority (Zenoh router by default)")
    p.add_argument("--scene", default="paper", help="scene name in assets/scenes, or a .toml path")
    _zenoh_args(p)
    _bridge_args(p)
    _realtime_args(p)
    p.set_defaults(run=_bridge)

    p = sub.add_parser("planner", help="the planner service: goals in, previews out, approved plans streamed")
    _solver_args(p)
    _zenoh_args(p)
    _planner_args(p)
    _realtime_args(p)
    p.set_defaults(run=_planner)

    p = sub.add_parser("app", help="the browser supervisor (viser), a client of the bridge")
    p.add_argument("--scene", default="paper", help="scene name in assets/scenes, or a .toml path")
    _zenoh_args(p)
    p.add_argument("--host", default="127.0.0.1", help="interface to serve the GUI on (default %(default)s; 0.0.0.0 exposes it)")
    p.add_argument("--port", type=int, default=8080, help="GUI port (default %(default)s); a busy port is an error")
    p.set_defaults(run=_app)

    p = sub.add_parser("record", help="record every message under the prefix into recordings/*.mcap")
    _zenoh_args(p)
    p.add_argument("--out", default="recordings", help="directory for the MCAP files (default %(default)s)")
    p.add_argument("--scene", default="paper", help="the session's scene, attached to the file (default %(default)s)")
    p.set_defaults(run=_record)

    p = sub.add_parser("replay", help="open the GUI on a recording: no robot, no planner, no commands")
    p.add_argument("file", help="an MCAP file written by glovebox record")
    p.add_argument("--host", default="127.0.0.1")
    p.add_argument("--port", type=int, default=8080)
    p.add_argument("--scene", help=RECORDED_SCENE)
    p.set_defaults(run=_replay)

    p = sub.add_parser("report", help="the paper's figures and a summary of an executed motion, from a recording")
    p.add_argument("file", help="an MCAP file written by glovebox record")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--scene", help=RECORDED_SCENE)
    p.set_defaults(run=_report)

    p = sub.add_parser("up", help="start bridge, planner and GUI on 127.0.0.1; Ctrl-C stops them all")
    _solver_args(p)
    _bridge_args(p)
    _planner_args(p)
    _realtime_args(p)
    p.add_argument("--prefix", default=DEFAULT_PREFIX, help="key prefix (default %(default)s)")
    p.add_argument("--router", default="tcp/127.0.0.1:7447", help="the bridge's router endpoint (default %(default)s)")
    p.add_argument("--port", type=int, default=8080, help="GUI port on 127.0.0.1 (default %(default)s)")
    p.add_argument("--no-record", action="store_true", help="do not record the session")
    p.add_argument("--recordings", default="recordings", help="directory for the session's MCAP file (default %(default)s)")
    p.set_defaults(run=_up)

    args = parser.parse_args(argv)
    try:
        return args.run(args)
    except GloveboxError as exc:
        print(f"glovebox {args.command}: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
