"""Physics benchmark: the MuJoCo backend behind the bridge, against the quasi-static one, over real Zenoh.

    python -m benchmarks.physics [--rate 500] [--rounds 3]

Real bridge, planner and app processes on 127.0.0.1 (`glovebox.harness.Stack`, mTLS),
the product's watchdog and segment time. Side by side in one run:

- the engine in real time (`--backend mujoco`, not lock-step) with the whole stack running
  and a headless Chromium showing the GUI, while the paper scene's goal (0, 0.92) executes:
  its real-time factor (engine time over wall time while running free, over the bridge's
  whole life) and each step's cost, from the bridge's `--stats FILE.engine.npy`;
- the bridge's time in the command callback, per command (`--stats FILE.npy`, column 4), on
  `--backend mujoco` against `--backend quasistatic`, the same goal, the browser on both;
- measured against planned on both scenes (paper: the goal (0, 0.92); Valkyrie: its
  path's end), on mujoco in lock-step (so the motion does not depend on the machine's load)
  and on the quasi-static model: at the first state at or past each integer phase k >= 1
  (waypoint k - 1), the measured ZMP distance from the centre against the waypoint's, and the
  measured support forces against the planned ones where the plan loads more than 5 N.
"""

from __future__ import annotations

import argparse
import re
import tempfile
import time
from contextlib import nullcontext
from pathlib import Path

import numpy as np

from benchmarks.markdown import write_section
from benchmarks.planner import WIDE
from benchmarks.runtime import browser_on
from glovebox.harness import Stack, free_port, wait_for
from planner.nlp import Options
from planner.planning import Planner
from planner.world import load_world
from planner_service.config import PlannerConfig
from wire import schema
from wire.schema import MOVING

HEADING = "Issue 20: MuJoCo behind the bridge"
#: the paper scene's goal: 30 cm forward, within the reach
PAPER_TARGET = [0.0, 0.92]
#: N: a planned support under this is too small to compare (records.summary.LOADED)
LOADED = 5.0
#: the targets of part 1
RTF_MIN, STEP_P99_MS = 1.0, 0.5


def target_of(scene_name: str) -> list[float]:
    """The goal of each scene: the paper's 30 cm; Valkyrie's path end."""
    if scene_name == "paper":
        return PAPER_TARGET
    return [float(x) for x in load_world(scene_name).scene.path_xy()[-1]]


def _goal(stack: Stack, goal_id: int, target, timeout: float) -> schema.Plan:
    """stack.goal with a longer wait: Valkyrie's goal plans for tens of seconds."""
    n = len(stack.plans)
    stack.put(stack.keys.goal, schema.Goal(goal_id=goal_id, stamp_ns=time.time_ns(), target=schema.pack(target), who="benchmark"))
    wait_for(lambda: len(stack.plans) > n and stack.plans[-1].goal_id == goal_id, timeout, f"the preview of goal {goal_id}")
    return stack.plans[-1]


def _execute(stack: Stack, target, timeout: float) -> tuple[schema.Plan, int]:
    """Plan, approve (planning again if the bridge refuses the start), and wait until the motion ends.
    Returns the plan and the index in stack.states where the approval was given."""
    for attempt in range(3):
        plan = _goal(stack, 100 + attempt, target, timeout)
        assert plan.feasible, plan.reason
        first = len(stack.states)
        reply = stack.approve(plan.plan_id)
        if reply.accepted:
            break
        print(f"benchmark: approval refused ({reply.reason}); planning again", flush=True)
        time.sleep(0.5)
    else:
        raise AssertionError(f"the bridge refused three plans: {reply.reason}")
    wait_for(lambda: any(s.mode in MOVING for s in stack.states[first:]), 10, "the motion to start")
    length = plan.segment_s * (len(plan.waypoints) + 1)
    stack.wait_done(length * 3 + 30)
    return plan, first


def _startup_fault(stack: Stack) -> str:
    """The fault the bridge latched before any plan, "" when none; reset, so the goal can run.

    A start-up fault is reported, not hidden: on mujoco the engine settles its contacts while the
    bridge holds (in lock-step before the bridge is up, EngineConfig.settle_s), and the first runs of
    this benchmark met Valkyrie's NaN ZMP there (its soles exactly on the floor, no contact listed;
    they now sink 0.1 mm, bridge.engine.world)."""
    time.sleep(1.0)  # in real time the engine settles while the bridge holds
    state = stack.state
    if state.mode != "FAULT":
        return ""
    stack.put(stack.keys.reset, schema.Reset(stamp_ns=time.time_ns(), who="benchmark"))
    stack.wait_mode("IDLE")
    print(f"benchmark: the bridge was FAULT at start-up ({state.fault}); reset", flush=True)
    return state.fault


def _motion(states: list[schema.State], plan_id: str) -> list[schema.State]:
    """The states of the executed motion: while moving on plan_id, and the one it ended in."""
    out, moving = [], False
    for s in states:
        if s.mode in MOVING and s.plan_id == plan_id:
            moving = True
            out.append(s)
        elif moving:
            out.append(s)
            break
    return out


def versus(plan: schema.Plan, states: list[schema.State], scene) -> dict:
    """Measured against planned at each waypoint the motion reached (module docstring)."""
    k = len(plan.contact_names)
    dz, dzv, dg = [], [], []
    for i, w in enumerate(plan.waypoints):
        at = next((s for s in states if s.phase >= i + 1), None)
        if at is None:
            break
        planned_zmp = schema.unpack(w.zmp, 2)
        measured_zmp = schema.unpack(at.zmp, 2)
        dz.append(abs(at.zmp_distance - float(np.linalg.norm(planned_zmp - scene.zmp_desired))))
        dzv.append(float(np.linalg.norm(measured_zmp - planned_zmp)))
        planned_g, measured_g = schema.unpack(w.gamma, k), schema.unpack(at.gamma, k)
        loaded = planned_g > LOADED
        if loaded.any():
            dg.append(float(np.max(np.abs(measured_g - planned_g)[loaded])))
    dz, dzv = np.array(dz), np.array(dzv)
    end = states[-1]
    return {
        "reached": len(dz),
        "waypoints": len(plan.waypoints),
        "dz_max": np.nanmax(dz) if dz.size else np.nan,
        "dz_rms": float(np.sqrt(np.nanmean(dz**2))) if dz.size else np.nan,
        "dzv_max": np.nanmax(dzv) if dzv.size else np.nan,
        "dg_max": max(dg) if dg else np.nan,
        "ended": end.mode if end.mode == "IDLE" and not end.fault else f"{end.mode} at phase {end.phase:.2f}",
        "fault": end.fault,
        "max_zmp": max((s.zmp_distance for s in states), default=np.nan),
    }


def run(tmp: Path, scene_name: str, backend: str, rate: float, lockstep: bool = False, browser: bool = False) -> dict:
    """One stack, one goal executed; the bridge's statistics and the motion against its plan."""
    stats = tmp / f"stats-{scene_name}-{backend}-{time.monotonic_ns()}.npy"
    port = free_port() if browser else None
    bridge = ["--scene", scene_name, "--backend", backend, "--stats", str(stats), *(["--lockstep"] if lockstep else [])]
    world = load_world(scene_name)
    t0 = time.monotonic()
    home = tmp / stats.stem  # a stack of its own: its logs, its $GLOVEBOX_HOME
    home.mkdir()
    stack = Stack(
        home,
        segment_time=PlannerConfig().segment_s,
        watchdog_ms=None,
        ride_through_ms=None,
        bridge_args=bridge,
        planner_args=["--scene", scene_name, "--rate", str(rate)],
        app_port=port,
    )
    try:
        with browser_on(port, stack.home) if browser else nullcontext():
            startup = _startup_fault(stack)
            plan, first = _execute(stack, target_of(scene_name), 180)
            with stack.lock:
                states = list(stack.states[first:])
    finally:
        stack.close()
    wait_for(lambda: stats.exists(), 20, f"the bridge's {stats.name}")
    cmds = np.load(stats)
    engine = np.load(stats.with_suffix(".engine.npy")) if backend == "mujoco" else None
    motion = _motion(states, plan.plan_id)
    out = {
        "scene": scene_name,
        "backend": backend + (", lock-step" if lockstep else ", real time") * (backend == "mujoco"),
        "browser": browser,
        "commands": len(cmds),
        "busy_p50": np.median(cmds[:, 3]) / 1e6 if len(cmds) else np.nan,
        "busy_p99": np.percentile(cmds[:, 3], 99) / 1e6 if len(cmds) else np.nan,
        "seconds": time.monotonic() - t0,
        "startup": startup,
        **versus(plan, motion, world.scene),
    }
    if engine is not None:
        engine_s, wall_s, steps, late = engine[:4]
        cost = engine[4:] / 1e6
        out |= {
            "rtf": engine_s / wall_s if wall_s > 0 else np.nan,
            "engine_s": engine_s,
            "wall_s": wall_s,
            "steps": int(steps),
            "late": int(late),
            "step_n": len(cost),
            "step_p50": np.median(cost),
            "step_p99": np.percentile(cost, 99),
            "step_max": cost.max(),
        }
    print(f"benchmark: {out['scene']} {out['backend']}: {out['ended']} {out['fault']}", flush=True)
    return out


def _f(x: float, fmt: str = ".3f") -> str:
    return "–" if x is None or not np.isfinite(x) else format(x, fmt)


WIDE_HEADING = "Issue 20: the wide goals in physics"
#: goals per side of each scene's wide grid (benchmarks.planner.WIDE): Valkyrie's plan for tens of seconds each
WIDE_GRID = {"paper": 3, "valkyrie": 2}


def wide(tmp: Path, rate: float) -> str:
    """The wide-goal benchmark's goals (benchmarks.planner.WIDE, a grid from the bar's start), each from the start in
    a stack of its own, on mujoco in lock-step and on the quasi-static model: which end IDLE with the measured ZMP
    inside r_s at every state."""
    lines = [
        f"`python -m benchmarks.physics --wide`, {time.strftime('%Y-%m-%d')}: each goal of the wide grid (benchmarks.planner"
        ".WIDE; paper 3x3, Valkyrie 2x2, its corners) planned from the start on a fresh stack and executed; mujoco in "
        "lock-step, so the outcome does not depend on the machine's load.",
        "",
        "| scene | goal (x, y) m | backend | plan | ended | max ZMP distance (mm) | r_s (mm) | inside r_s, IDLE |",
        "|---|---|---|---|---|---|---|---|",
    ]
    summary = []
    for scene_name, n in WIDE_GRID.items():
        world = load_world(scene_name)
        (x0, x1), (y0, y1) = WIDE[scene_name]
        start = world.scene.object_start
        goals = [start + [x, y] for y in np.linspace(y0, y1, n) for x in np.linspace(x0, x1, n)]
        for backend in ("mujoco", "quasistatic"):
            ok = 0
            for goal in goals:
                r = _wide_one(tmp, scene_name, backend, rate, [float(goal[0]), float(goal[1])])
                good = r["ended"] == "IDLE" and r["max_zmp"] <= world.scene.safe_radius
                ok += good
                lines.append(
                    f"| {scene_name} | ({goal[0]:+.2f}, {goal[1]:.2f}) | {backend} | {r['plan']} | {r['ended']} "
                    f"| {_f(r['max_zmp'] * 1e3, '.1f')} | {world.scene.safe_radius * 1e3:.0f} | {'yes' if good else 'no'} |"
                )
            summary.append(f"{scene_name} on {backend}: {ok} of {len(goals)}")
    lines += ["", "Goals that end IDLE with the ZMP inside r_s: " + "; ".join(summary) + "."]
    return "\n".join(lines)


def _wide_one(tmp: Path, scene_name: str, backend: str, rate: float, target) -> dict:
    home = tmp / f"wide-{scene_name}-{backend}-{time.monotonic_ns()}"
    home.mkdir()
    bridge = ["--scene", scene_name, "--backend", backend, *(["--lockstep"] if backend == "mujoco" else [])]
    stack = Stack(
        home,
        segment_time=PlannerConfig().segment_s,
        watchdog_ms=None,
        ride_through_ms=None,
        bridge_args=bridge,
        planner_args=["--scene", scene_name, "--rate", str(rate)],
    )
    try:
        time.sleep(1.0)  # in real time the engine settles while the bridge holds (lock-step: before it is up)
        plan = _goal(stack, 1, target, 180)
        if not plan.feasible:
            return {"plan": "not feasible", "ended": "–", "max_zmp": np.nan}
        first = len(stack.states)
        reply = stack.approve(plan.plan_id)
        if not reply.accepted:
            return {"plan": f"refused: {reply.reason[:60]}", "ended": "–", "max_zmp": np.nan}
        wait_for(lambda: any(s.mode in MOVING for s in stack.states[first:]), 10, "the motion to start")
        stack.wait_done(plan.segment_s * (len(plan.waypoints) + 1) * 3 + 30)
        with stack.lock:
            states = _motion(list(stack.states[first:]), plan.plan_id)
        end = states[-1]
        reach = (
            "reaches"
            if plan.final_error <= load_world(scene_name).scene.goal_tolerance
            else f"{plan.final_error * 100:.1f} cm short"
        )
        return {
            "plan": f"{len(plan.waypoints)} waypoints, {reach}",
            "ended": end.mode if end.mode == "IDLE" and not end.fault else f"{end.mode} at phase {end.phase:.2f}",
            "max_zmp": max(s.zmp_distance for s in states),
        }
    finally:
        stack.close()


LEAN_HEADING = "Issue 20: where Valkyrie's lean is missed in physics"
#: (zmp_margin m, segment time s) of each row: the scene's margin, and wider ones; the product's segment
#: time, and one 4x slower, which would shrink any inertial part of the ZMP's excess 16-fold
LEAN_CASES = ((None, None), (None, 2.0), (0.004, None), (0.006, None), (0.008, None), (0.010, None))


def _scene_with_margin(tmp: Path, scene: Path, margin: float) -> Path:
    """A copy of Valkyrie's scene file with its planner's zmp_margin replaced (nothing else changed)."""
    text = scene.read_text()
    out, n = re.subn(r"(?m)^zmp_margin = [0-9.e-]+", f"zmp_margin = {margin!r}", text)
    if n != 1:
        raise SystemExit(f"benchmark: found {n} zmp_margin lines in Valkyrie's scene file, expected 1")
    path = tmp / f"valkyrie-margin-{margin * 1e3:g}mm.toml"
    path.write_text(out)
    return path


def lean(tmp: Path, rate: float) -> str:
    """Valkyrie's path end on mujoco in lock-step, per LEAN_CASES: the measured ZMP against the plan's, and when
    the engine's rims first carry the forearms against when the plan first loads them."""
    scene = load_world("valkyrie").scene
    lines = [
        f"`python -m benchmarks.physics --lean --rate {rate:g}`, {time.strftime('%Y-%m-%d')}: Valkyrie's path end "
        "planned from the start on a stack of its own and executed on mujoco in lock-step (the engine advances "
        "only with the stream, from a start settled for EngineConfig.settle_s, and the bridge checks the measured "
        'ZMP after each command, so the fault comes at the same command in every run; "measured max" is over '
        'the states published while moving, a sample of the commands that the bus\'s timing picks; "rides", the '
        "bridge's ride-throughs of a late stream, whose references come from its clock, not the stream's). "
        f'r_s = {scene.safe_radius * 1e3:g} mm. "planned loads" is the first waypoint whose support force exceeds '
        f'{LOADED:g} N (reached at phase index + 1); "engine carries" the first state whose measured support force '
        "does, with that force beside the plan's at the waypoints around it. Why the rims carry late or never: README.md, "
        "In physics (the forearm's mesh against its capsule, measured in the engine).",
        "",
        "| zmp_margin (mm) | segment (s) | plan's max ZMP (mm) | measured max (mm) | planned loads | engine carries "
        "| at first touch: measured / planned (N) | rides | ended |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for margin, segment in LEAN_CASES:
        margin = scene.zmp_margin if margin is None else margin
        segment = PlannerConfig().segment_s if segment is None else segment
        name = "valkyrie" if margin == scene.zmp_margin else str(_scene_with_margin(tmp, scene.path, margin))
        # compiled here first (minutes, cold, per margin: the radius is in the NLP): the stack's planner must
        # come up within the harness's start-up wait
        Planner(load_world(name), Options()).terminal_nlp(Options().solver)
        home = tmp / f"lean-{margin * 1e3:g}-{segment:g}"
        home.mkdir()
        stack = Stack(
            home,
            segment_time=segment,
            watchdog_ms=None,
            ride_through_ms=None,
            bridge_args=["--scene", name, "--backend", "mujoco", "--lockstep"],
            planner_args=["--scene", name, "--rate", str(rate)],
        )
        try:
            _startup_fault(stack)
            plan, first = _execute(stack, target_of("valkyrie"), 600)
            with stack.lock:
                motion = _motion(list(stack.states[first:]), plan.plan_id)
        finally:
            stack.close()
        k = len(plan.contact_names)
        gammas = [schema.unpack(w.gamma, k) for w in plan.waypoints]
        loads = next((i for i, g in enumerate(gammas) if g.max() > LOADED), None)
        touch = next((s for s in motion if schema.unpack(s.gamma, k).max() > LOADED), None)
        carried, at_touch = "never", "–"
        if touch is not None:
            i = min(int(touch.phase) - 1, len(gammas) - 1)
            around = " – ".join(f"{gammas[j].max():.1f}" for j in (i, i + 1) if 0 <= j < len(gammas))
            carried, at_touch = f"phase {touch.phase:.2f}", f"{schema.unpack(touch.gamma, k).max():.1f} / {around}"
        end = motion[-1]
        ended = "IDLE" if end.mode == "IDLE" and not end.fault else f"{end.mode} at phase {end.phase:.2f}: {end.fault}"
        planned = max(float(np.linalg.norm(schema.unpack(w.zmp, 2) - scene.zmp_desired)) for w in plan.waypoints)
        # while moving: the state the fault is published in was measured in the hold after it, in real time
        measured = max(s.zmp_distance for s in motion if s.mode in MOVING)
        loaded = "none" if loads is None else f"waypoint {loads} ({gammas[loads].max():.1f} N)"
        lines.append(
            f"| {margin * 1e3:g} | {segment:g} | {planned * 1e3:.2f} | {measured * 1e3:.2f} "
            f"| {loaded} | {carried} | {at_touch} | {end.rides} | {ended} |"
        )
        print(lines[-1], flush=True)
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rate", type=float, default=PlannerConfig().rate_hz, help="the command rate, Hz (default: the product's)")
    # the median of 3 outlasts one stall of this shared machine
    ap.add_argument("--rounds", type=int, default=3, help="interleaved rounds of the five stacks")
    ap.add_argument("--wide", action="store_true", help="only the wide goals in physics (their own section)")
    ap.add_argument("--lean", action="store_true", help="only Valkyrie's path at several margins (their own section)")
    args = ap.parse_args()
    section = (LEAN_HEADING, lean) if args.lean else (WIDE_HEADING, wide) if args.wide else None
    if section is not None:
        heading, measure = section
        with tempfile.TemporaryDirectory() as d:
            text = measure(Path(d), args.rate)
        print(text)
        write_section(heading, text)
        return
    started = time.monotonic()
    rounds = []
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        for _ in range(args.rounds):
            rounds.append(
                {
                    # parts 1 and 2: the whole stack with the browser, the same goal on each backend
                    "live": run(tmp, "paper", "mujoco", args.rate, browser=True),
                    "quasi": run(tmp, "paper", "quasistatic", args.rate, browser=True),
                    # part 3: measured against planned; mujoco in lock-step
                    "paper_lock": run(tmp, "paper", "mujoco", args.rate, lockstep=True),
                    "valk_lock": run(tmp, "valkyrie", "mujoco", args.rate, lockstep=True),
                    "valk_quasi": run(tmp, "valkyrie", "quasistatic", args.rate),
                }
            )
    total = time.monotonic() - started
    lines = [
        f"`python -m benchmarks.physics --rate {args.rate:g} --rounds {args.rounds}`, {time.strftime('%Y-%m-%d')}. "
        "The machine has 2 shared cores, and other work was running on it.",
        "",
        "Bridge, planner and app as processes on 127.0.0.1 (mTLS, the router's access control), the product's watchdog",
        f"(20 ms) and segment time ({PlannerConfig().segment_s:g} s), the planner streaming at {args.rate:g} Hz; each row "
        "a stack of its own that plans, approves and executes one goal: the paper scene's (0, 0.92), Valkyrie's path",
        f"end. The engine steps at 1 kHz (1 ms timestep). The five stacks in turn, {args.rounds} rounds.",
        "",
        "Engine in real time, the whole stack and a headless Chromium on the GUI, the paper goal executing:",
        "",
        "| round | backend | real-time factor | engine s | wall s | steps | late steps | step cost p50 (ms) | p99 | max "
        "| steps timed | ended |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for n, rr in enumerate(rounds, 1):
        r = rr["live"]
        lines.append(
            f"| {n} | {r['backend']} | {r['rtf']:.3f} | {r['engine_s']:.1f} | {r['wall_s']:.1f} | {r['steps']} "
            f"| {r['late']} | {r['step_p50']:.3f} | {r['step_p99']:.3f} | {r['step_max']:.2f} | {r['step_n']} "
            f"| {r['ended']} |"
        )
    rtf = float(np.median([rr["live"]["rtf"] for rr in rounds]))
    step99 = float(np.median([rr["live"]["step_p99"] for rr in rounds]))
    lines += [
        "",
        "The factor is over the bridge's whole life (from its first hold to SIGTERM: start-up, the browser's login,",
        "planning and the motion), the step costs over the latest 65536 steps at most, each timed around mj_step on the",
        f"wall clock (so a step the OS or the GIL holds up counts whole). Median over the rounds: factor {rtf:.3f}, "
        f"step p99 {step99:.3f} ms.",
        "",
        "Bridge per command (its time in the command callback, `--stats` column 4), the same goal on each backend:",
        "",
        "| round | scene | backend | browser | commands | per command p50 (ms) | p99 | ended |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for n, rr in enumerate(rounds, 1):
        for r in rr.values():
            lines.append(
                f"| {n} | {r['scene']} | {r['backend']} | {'yes' if r['browser'] else 'no'} | {r['commands']} "
                f"| {r['busy_p50']:.3f} | {r['busy_p99']:.3f} | {r['ended']} |"
            )
    ratios = [rr["live"]["busy_p99"] / rr["quasi"]["busy_p99"] for rr in rounds]
    ratios50 = [rr["live"]["busy_p50"] / rr["quasi"]["busy_p50"] for rr in rounds]
    lines += [
        "",
        "Paper, browser on both, p99 mujoco (real time) / quasistatic, per round: "
        + ", ".join(
            f"{x:.2f}x ({rr['live']['busy_p99']:.3f} / {rr['quasi']['busy_p99']:.3f} ms)" for x, rr in zip(ratios, rounds)
        )
        + f"; median {np.median(ratios):.2f}x (p50: median {np.median(ratios50):.2f}x). In lock-step the callback also",
        "steps the engine to the command's stream time.",
        "",
        "Measured against planned, at the first state at or past each integer phase k >= 1 (waypoint k - 1):",
        "|ΔZMP| the measured ZMP's distance from the centre less the plan's, |ΔZMP vector| the distance between the",
        f"two points, |Δγ| over the supports the plan loads by more than {LOADED:g} N:",
        "",
        "| round | scene | backend | browser | waypoints reached | max \\|ΔZMP\\| (mm) | RMS | max \\|ΔZMP vector\\| (mm) "
        "| max \\|Δγ\\| (N) | max ZMP distance (mm) | ended | fault |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for n, rr in enumerate(rounds, 1):
        for key in ("paper_lock", "quasi", "live", "valk_lock", "valk_quasi"):
            r = rr[key]
            fault = r["fault"].replace("|", "\\|") or "–"
            lines.append(
                f"| {n} | {r['scene']} | {r['backend']} | {'yes' if r['browser'] else 'no'} "
                f"| {r['reached']}/{r['waypoints']} | {_f(r['dz_max'] * 1e3, '.2f')} | {_f(r['dz_rms'] * 1e3, '.2f')} "
                f"| {_f(r['dzv_max'] * 1e3, '.2f')} | {_f(r['dg_max'], '.1f')} | {_f(r['max_zmp'] * 1e3, '.1f')} "
                f"| {r['ended']} | {fault} |"
            )
    met = rtf >= RTF_MIN and step99 <= STEP_P99_MS
    lines += [
        "",
        f"Targets: real-time factor >= {RTF_MIN:g} at 1 kHz and step p99 <= {STEP_P99_MS:g} ms: "
        + ("met" if met else "**not met**")
        + f" (medians over the rounds: factor {rtf:.3f}, step p99 {step99:.3f} ms).",
        f"The run took {total / 60:.1f} min.",
    ]
    startups = {(r["scene"], r["backend"], r["startup"]) for rr in rounds for r in rr.values() if r["startup"]}
    for scene_name, backend, fault in sorted(startups):
        count = sum(
            r["startup"] == fault and r["scene"] == scene_name and r["backend"] == backend for rr in rounds for r in rr.values()
        )
        lines.append(
            f"{scene_name} on {backend}: the bridge was FAULT at start-up, before any plan, in {count} of {args.rounds} "
            f"rounds ({fault}); the benchmark reset it and went on."
        )
    text = "\n".join(lines)
    print(text)
    write_section(HEADING, text)


if __name__ == "__main__":
    main()
