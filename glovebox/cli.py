"""`glovebox`: the one command, with a sub-command per job.

Every flag's default is read from where it lives (the process's config, the
planner's Options, the bridge's Rules), never written here again.
"""

from __future__ import annotations

import argparse
import dataclasses
import signal
import sys
import threading
from pathlib import Path

import numpy as np

from app.config import AppConfig
from app.errors import AppError
from bridge.config import BridgeConfig
from bridge.engine.config import EngineConfig
from bridge.errors import BridgeError
from bridge.safety import Rules
from glovebox.errors import UpError
from planner.errors import PlannerError
from planner.nlp import BALANCES, SOLVERS, Options
from planner.physics import CONTROLLERS
from planner.scene import DEFAULT_SCENE
from planner_service.config import CMD_QOS, PlannerConfig
from planner_service.errors import PlannerServiceError
from records.config import RecordConfig
from records.recording import RecordingError
from wire.errors import WireError
from wire.keys import DEFAULT_PREFIX
from wire.pki import ROLES
from wire.session import INSECURE_ROUTER, RELAY, ROUTER, Endpoints

#: every error a sub-command may raise on bad input; the CLI says it in one line and exits with 2
ERRORS = (PlannerError, WireError, BridgeError, PlannerServiceError, AppError, RecordingError, UpError)
RECORDED_SCENE = "scene name or .toml path (default: the scene attached to the recording)"
SCENE = "scene name in assets/scenes, or a .toml path (default %(default)s)"


def _plan(args) -> int:
    from planner.planning import Planner
    from planner.report import plan_document, table, write
    from planner.world import load_world

    world = load_world(args.scene)
    options = _options(args)
    planner = Planner(world, options)
    if args.goal is None:
        plan = planner.plan()
    else:
        goal = np.array(args.goal, dtype=float)
        plan = planner.plan_goal(goal)
        if plan.feasible and not plan.reached:  # as the planner service plans: with the start's reach map at hand
            from planner.planning import ReachMapBuilder

            start = ReachMapBuilder(planner.problems, planner.q_start, np.zeros(len(planner.candidates))).build()
            plan = planner.plan_goal(goal, reach=start)
    doc = plan_document(world, options, plan)
    write(world, plan, doc, Path(args.out))
    print(table(doc))
    if args.goal is not None:
        print(f"goal ({args.goal[0]:.3f}, {args.goal[1]:.3f}): " + (
            f"reached, {1e3 * plan.final_error:.1f} mm" if plan.reached else plan.shortfall or plan.reason
        ))  # fmt: skip
    print(f"wrote {Path(args.out) / 'plan.json'} and configurations.png, zmp.png, forces.png")
    if not doc["feasible"]:
        print("plan is NOT feasible: at least one waypoint failed; see the reasons above", file=sys.stderr)
        return 1
    return 0


def _options(args) -> Options:
    controller = getattr(args, "controller", Options().controller)  # `plan` alone takes --controller
    return Options(solver=args.solver, balance=args.balance, torque_limits=not args.no_torque_limits, controller=controller)


def _endpoints(args, default: Endpoints) -> Endpoints:
    """The session of a process: its config's role and mode, with the flags' endpoints, security and prefix."""
    config = Path(args.zenoh_config) if args.zenoh_config else None
    if config is not None and not config.is_file():
        raise WireError(f"--zenoh-config {config}: no such file")
    secure = not args.insecure
    if default.mode == "router":
        base = Endpoints.router(secure=secure, prefix=args.prefix)
    else:
        base = Endpoints.client(default.role, secure=secure, prefix=args.prefix)
    return dataclasses.replace(
        base,
        listen=tuple(args.listen or (() if config else base.listen)),
        connect=tuple(args.connect or (() if config else base.connect)),
        config_file=config,
        router_names=tuple(args.router_name or ()),
    )


def _users(args) -> int:
    from app.users import Users, login_url
    from wire.home import home

    users = Users(home())
    base = args.url.rstrip("/")
    if args.action == "add":
        print(login_url(base, users.add(args.name, args.role)))
        print(f"a one-time link for {args.name} ({args.role}): it logs in one browser, once", file=sys.stderr)
    elif args.action == "login":
        print(login_url(base, users.new_token(args.name)))
    elif args.action == "remove":
        users.remove(args.name)
        print(f"removed {args.name}, with their links and logins")
    else:
        for user in users.list():
            print(f"{user.name}\t{user.role}")
    return 0


def _credentials(args) -> int:
    from wire import credentials, pki

    if args.role == pki.ROUTER_ROLE:
        ep = Endpoints.router(*(args.listen or ()), prefix=args.prefix)
    else:
        ep = Endpoints.client(args.role, *(args.connect or ()), prefix=args.prefix)
    ep = dataclasses.replace(ep, router_names=tuple(args.router_name or ()))
    path = credentials.write(ep, Path(args.export) if args.export else None)
    print(path)
    if args.export:
        print(f"copy {args.export} to the {args.role}'s machine and set GLOVEBOX_HOME={args.export} there", file=sys.stderr)
    return 0


def _until_signal(run) -> int:
    """Run `run(stop)` until SIGINT or SIGTERM sets stop; sessions close on every path."""
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    run(stop)
    return 0


def _rules(args) -> Rules:
    return Rules(watchdog_ms=args.watchdog_ms, ride_through_ms=args.ride_through_ms, path_tolerance=args.path_tolerance)


def _bridge(args) -> int:
    from bridge.service import Bridge

    cfg = BridgeConfig(
        endpoints=_endpoints(args, BridgeConfig.endpoints),
        prefix=args.prefix,
        scene=args.scene,
        state_hz=args.state_rate,
        rules=_rules(args),
        backend=args.backend,
        bar_mass=args.bar_mass,
        q_noise=args.q_noise,
        force_noise=args.force_noise,
        seed=args.seed,
        fail_after=args.fail_after,
        engine=EngineConfig(
            lockstep=args.lockstep,
            supports=not args.no_supports,
            push=args.push,
            push_at_s=args.push_at,
            viewer=args.viewer,
            port_friction=args.port_friction,
        ),
        zmp_fault=not args.no_zmp_fault,
        stats=Path(args.stats) if args.stats else None,
        cpus_awake=not args.let_cpus_sleep,
    )
    return _until_signal(Bridge(cfg).run)


def _planner(args) -> int:
    from planner_service.service import PlannerService

    cfg = PlannerConfig(
        endpoints=_endpoints(args, PlannerConfig.endpoints),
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
    from app.service import App

    cfg = AppConfig(
        endpoints=_endpoints(args, AppConfig.endpoints),
        prefix=args.prefix,
        scene=args.scene,
        host=args.host,
        port=args.port,
        draw_every_pose=args.draw_every_pose,
    )
    return _until_signal(App(cfg).run)


def _record(args) -> int:
    from records.recorder import Recorder

    cfg = RecordConfig(
        endpoints=_endpoints(args, RecordConfig.endpoints), prefix=args.prefix, out=Path(args.out), scene=args.scene
    )
    return _until_signal(Recorder(cfg).run)


def _replay(args) -> int:
    from app.replay import replay

    return _until_signal(lambda stop: replay(Path(args.file), args.host, args.port, stop, scene_name=args.scene))


def _report(args) -> int:
    from records.summary import report

    print(report(Path(args.file), Path(args.out), args.scene))
    return 0


def _relay(args) -> int:
    from glovebox import relay

    ep = Endpoints.relay(args.listen, args.connect, prefix=args.prefix)
    return _until_signal(lambda stop: relay.run(dataclasses.replace(ep, router_names=tuple(args.router_name or ())), stop))


def _up(args) -> int:
    from glovebox.up import up

    return up(args)


def _zenoh_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--prefix", default=DEFAULT_PREFIX, help="key prefix (default %(default)s)")
    p.add_argument("--connect", action="append", metavar="ENDPOINT", help=f"zenoh endpoint to connect to (default {ROUTER})")
    p.add_argument("--listen", action="append", metavar="ENDPOINT", help=f"zenoh endpoint to listen on (default {ROUTER})")
    p.add_argument("--zenoh-config", metavar="FILE", help="a zenoh JSON5 config file; --connect/--listen override its endpoints")
    _security_args(p)


def _security_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--insecure",
        action="store_true",
        help=f"plain tcp ({INSECURE_ROUTER}), no certificates, no access control: anyone who reaches it commands the robot",
    )
    p.add_argument(
        "--router-name",
        action="append",
        metavar="NAME",
        help="an IP or DNS name the router is dialled by, for its certificate (repeatable; its --listen hosts are added)",
    )


def _solver_args(p: argparse.ArgumentParser) -> None:
    o = Options()
    p.add_argument("--scene", default=DEFAULT_SCENE, help=SCENE)
    p.add_argument("--solver", choices=SOLVERS, default=o.solver)
    p.add_argument("--balance", choices=BALANCES, default=o.balance)
    p.add_argument("--no-torque-limits", action="store_true", help="drop the joint-torque constraints")


def _realtime_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--let-cpus-sleep",
        action="store_true",
        help="do not hold idle CPUs awake (saves power; an idle CPU may then add up to ~1 ms to each command)",
    )


def _bridge_args(p: argparse.ArgumentParser) -> None:
    c, r = BridgeConfig(), Rules()
    p.add_argument("--state-rate", type=float, default=c.state_hz, help="state publishing rate, Hz (default %(default)s)")
    p.add_argument(
        "--watchdog-ms",
        type=float,
        default=r.watchdog_ms,
        help="hold after this long without a valid command, when not riding through (default %(default)s)",
    )
    p.add_argument(
        "--ride-through-ms",
        type=float,
        default=r.ride_through_ms,
        help="follow the verified plan alone for at most this long when the stream goes quiet, then hold; "
        "0: hold on the watchdog (default %(default)s)",
    )
    p.add_argument(
        "--path-tolerance", type=float, default=r.path_tolerance, help="rad a command may stray from the approved path"
    )
    e = EngineConfig()
    p.add_argument(
        "--backend",
        choices=["quasistatic", "mujoco"],
        default=c.backend,
        help="the robot: the quasi-static model, or MuJoCo's dynamics (default %(default)s)",
    )
    p.add_argument("--viewer", action="store_true", help="mujoco: MuJoCo's viewer window (needs a display)")
    p.add_argument(
        "--lockstep", action="store_true", help="mujoco: the engine advances with the command stream, not the wall clock"
    )
    p.add_argument(
        "--port-friction",
        type=float,
        default=e.port_friction,
        help="mujoco: Coulomb friction of the port rims and edges (the planner assumes 0; default %(default)s)",
    )
    p.add_argument("--push", type=float, default=e.push, metavar="N", help="mujoco: push the bar forward with N newtons...")
    p.add_argument("--push-at", type=float, default=e.push_at_s, metavar="S", help="...from S s into each stream, for 0.2 s")
    # test-only: a world with nothing to lean on, and (with GLOVEBOX_UNSAFE_TEST=1) no ZMP fault
    p.add_argument("--no-supports", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--no-zmp-fault", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--bar-mass", type=float, help="simulated bar mass, kg (default: the scene's)")
    p.add_argument("--q-noise", type=float, default=c.q_noise, help="simulated joint sensor noise, rad (std)")
    p.add_argument("--force-noise", type=float, default=c.force_noise, help="simulated support-force sensor noise, N (std)")
    p.add_argument("--seed", type=int, help="noise seed")
    p.add_argument("--fail-after", type=int, metavar="N", help="simulated: the robot's interface fails at command N, for good")
    p.add_argument("--stats", metavar="FILE.npy", help="write every command's (seq, stamp, receipt) ns here on exit")


def _planner_args(p: argparse.ArgumentParser) -> None:
    c = PlannerConfig()
    p.add_argument("--rate", type=float, default=c.rate_hz, help="command rate, Hz, up to 1000 (default %(default)s)")
    p.add_argument("--segment-time", type=float, default=c.segment_s, help="execution time per waypoint segment, s")
    p.add_argument("--cmd-qos", choices=CMD_QOS, default=c.cmd_qos, help="Zenoh QoS of the command stream")


def _gui_args(p: argparse.ArgumentParser, host: bool = True) -> None:
    c = AppConfig()
    if host:
        p.add_argument("--host", default=c.host, help="interface to serve the GUI on (default %(default)s; 0.0.0.0 exposes it)")
    p.add_argument("--port", type=int, default=c.port, help="GUI port (default %(default)s); a busy port is an error")


def _draw_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--draw-every-pose",
        action="store_true",
        help="send every link's pose at every state, not only the links that moved visibly (the GUI benchmark's before)",
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="glovebox", description="Contact-implicit glovebox supervisor")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("plan", help="plan the scene's path (or a goal) and write plan.json and the paper's figures")
    _solver_args(p)
    p.add_argument(
        "--controller",
        choices=CONTROLLERS,
        default=Options().controller,
        help="the torque law of plan.json's tau and of the torque limits: the plan's equilibrium (default), or the "
        "paper's Eq. 10 (its N_S projects away forces a frictionless rim cannot carry; the bridge refuses such a plan)",
    )
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument(
        "--goal",
        nargs=2,
        type=float,
        metavar=("X", "Y"),
        help="plan from the scene's start to the bar's centre at (X, Y), m, as the GUI does (path and settle phase)",
    )
    p.set_defaults(run=_plan)

    p = sub.add_parser("bridge", help="the robot bridge and safety authority (Zenoh router by default)")
    p.add_argument("--scene", default=DEFAULT_SCENE, help=SCENE)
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
    p.add_argument("--scene", default=DEFAULT_SCENE, help=SCENE)
    _zenoh_args(p)
    _gui_args(p)
    _draw_args(p)
    p.set_defaults(run=_app)

    p = sub.add_parser("record", help="record every message under the prefix into recordings/*.mcap")
    _zenoh_args(p)
    p.add_argument("--out", default=str(RecordConfig.out), help="directory for the MCAP files (default %(default)s)")
    p.add_argument("--scene", default=DEFAULT_SCENE, help="the session's scene, attached to the file (default %(default)s)")
    p.set_defaults(run=_record)

    p = sub.add_parser("replay", help="open the GUI on a recording: no robot, no planner, no commands")
    p.add_argument("file", help="an MCAP file written by glovebox record")
    _gui_args(p)
    p.add_argument("--scene", help=RECORDED_SCENE)
    p.set_defaults(run=_replay)

    p = sub.add_parser("report", help="the paper's figures and a summary of an executed motion, from a recording")
    p.add_argument("file", help="an MCAP file written by glovebox record")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--scene", help=RECORDED_SCENE)
    p.set_defaults(run=_report)

    p = sub.add_parser("users", help="the GUI's users: add one (prints a one-time login URL), a new link, remove, list")
    users = p.add_subparsers(dest="action", required=True)
    for action, what in (("add", "a new user"), ("login", "a new one-time login link for a user"), ("remove", "a user")):
        q = users.add_parser(action, help=what)
        q.add_argument("name")
        if action == "add":
            q.add_argument("--role", required=True, choices=["supervisor", "observer"], help="observers command only Abort")
        q.add_argument("--url", default=f"http://127.0.0.1:{AppConfig.port}", help="the GUI's URL (default %(default)s)")
        q.set_defaults(run=_users)
    users.add_parser("list", help="every user and their role").set_defaults(run=_users, url="")

    p = sub.add_parser("credentials", help="print the path of a role's Zenoh config (mTLS), made on first use")
    p.add_argument("role", choices=ROLES, help="the certificate's role: who the router's access control takes you for")
    p.add_argument("--export", metavar="DIR", help="write the role's key material and config into DIR, for another machine")
    p.add_argument("--prefix", default=DEFAULT_PREFIX, help="key prefix the router's access control names (default %(default)s)")
    p.add_argument(
        "--connect",
        action="append",
        metavar="ENDPOINT",
        help=f"where the role connects (default {ROUTER}; an observer: the relay, {RELAY})",
    )
    p.add_argument("--listen", action="append", metavar="ENDPOINT", help=f"bridge: where it listens (default {ROUTER})")
    p.add_argument("--router-name", action="append", metavar="NAME", help="an IP or DNS name the router is dialled by")
    p.set_defaults(run=_credentials)

    p = sub.add_parser("relay", help="the observers' router: observers connect here, never to the bridge's router")
    p.add_argument("--listen", default=RELAY, metavar="ENDPOINT", help="where observers connect (default %(default)s)")
    p.add_argument("--connect", default=ROUTER, metavar="ENDPOINT", help="the bridge's router (default %(default)s)")
    p.add_argument("--prefix", default=DEFAULT_PREFIX, help="key prefix (default %(default)s)")
    p.add_argument("--router-name", action="append", metavar="NAME", help="an IP or DNS name observers dial the relay by")
    p.set_defaults(run=_relay)

    p = sub.add_parser("up", help="start bridge, planner and GUI on 127.0.0.1; Ctrl-C stops them all")
    _solver_args(p)
    _bridge_args(p)
    _planner_args(p)
    _realtime_args(p)
    p.add_argument("--prefix", default=DEFAULT_PREFIX, help="key prefix (default %(default)s)")
    p.add_argument("--router", help=f"the bridge's router endpoint (default {ROUTER}, or {INSECURE_ROUTER} with --insecure)")
    p.add_argument(
        "--relay", default=RELAY, help="the observers' relay (default %(default)s; none with --insecure: no observer role there)"
    )
    p.add_argument(
        "--insecure",
        action="store_true",
        help="plain tcp, no certificates, no access control: anyone who reaches the router commands the robot",
    )
    _gui_args(p)
    _draw_args(p)
    p.add_argument("--no-record", action="store_true", help="do not record the session")
    p.add_argument(
        "--recordings", default=str(RecordConfig.out), help="directory for the session's MCAP file (default %(default)s)"
    )
    p.set_defaults(run=_up)

    args = parser.parse_args(argv)
    try:
        return args.run(args)
    except ERRORS as exc:
        print(f"glovebox {args.command}: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
