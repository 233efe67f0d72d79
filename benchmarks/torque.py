"""Torque benchmark: the two torque laws side by side on the same plans, and what the rims would really carry.

    python -m benchmarks.torque [--scene paper|valkyrie|both] [--timing 5]

For each scene and each law (planner.physics.CONTROLLERS: "equilibrium", the product's,
τ = τ_g + τ_S + τ_h; "paper", Eq. 10, τ = τ_g + τ_S + N_S τ_h), one planner plans with its
torque rows on that law:

1. The scene's path and the goals a supervisor drags to (the 40 cm goal, and for Valkyrie
   the scene path's end): feasible, reached, final error, plan time (median of `--timing`).
2. At the path's last waypoint, what leaning buys: ‖τ‖ and the largest |τ_j|/τ_max,j with
   the plan's support forces and with none at the same q (the arms holding the bar alone).
3. What the supports would really carry: the torque each law streams, read by the bridge's
   simulated robot (bridge.sim: the arms' frictionless statics, independent of the law), at
   every waypoint; the largest difference from the planned γ, in N.
4. The heaviest bar a start grasp holds (the scene's mass raised until `load_world` finds
   none, by bisection to 0.25 kg): the start leans on nothing, so both laws give the same.

Writes a section per scene to BENCHMARKS.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from benchmarks.markdown import write_section
from bridge.sim import SimRobot
from planner.errors import PlannerError
from planner.nlp import Options
from planner.physics import CONTROLLERS, Controller
from planner.planning import Planner
from planner.scene import load_scene
from planner.world import load_world

#: m from the bar's start: the goals each scene is timed on
GOALS = {"paper": {"40 cm": (0.0, 0.40)}, "valkyrie": {"40 cm": (0.0, 0.40), "the scene's path end": (0.0, 0.20)}}


def _timed(fn, repeats: int):
    ms, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        ms.append((time.perf_counter() - t0) * 1e3)
    return out, float(np.median(ms))


def _carried(world, law: str, plan) -> float:
    """N: the largest |γ_read − γ_planned| over the plan's waypoints, the law's torque read by the simulated robot."""
    ctrl = Controller(world.robot, world.scene, list(world.candidates), law=law)
    sim = SimRobot(world.robot, world.scene, world.candidates, plan.start)
    worst = 0.0
    for w in plan.waypoints:
        sim.command(w.q, ctrl(w.q, w.gamma))
        worst = max(worst, float(np.max(np.abs(sim.measure().gamma - w.gamma))))
    return worst


def _leaning(world, law: str, plan) -> tuple[float, float, float, float]:
    """At the path's last waypoint: (‖τ‖, max |τ|/τ_max) with its γ, and the same with γ = 0."""
    ctrl = Controller(world.robot, world.scene, list(world.candidates), law=law)
    w = plan.waypoints[-1]
    lean, alone = ctrl(w.q, w.gamma), ctrl(w.q, np.zeros_like(w.gamma))
    limit = world.robot.effort_limit
    return (
        float(np.linalg.norm(lean)),
        float(np.max(np.abs(lean) / limit)),
        float(np.linalg.norm(alone)),
        float(np.max(np.abs(alone) / limit)),
    )


#: kg over the scene's mass past which the search stops: the effort limits do not bound the bar
UNBOUNDED = 64


def heaviest_bar(scene_name: str, step: float = 0.25) -> float | None:
    """kg: the heaviest bar a start grasp holds within the effort limits (bisection on the scene's object_mass).

    The start must exist (`load_world`: Valkyrie's grasp search has the torque rows) and its
    torque at γ = 0 must be within every effort limit (the planar start's IK has no torque row).
    None when UNBOUNDED times the scene's mass still holds: the planar arms' joints turn about
    the vertical, so the bar's weight loads none of them.
    """
    scene = load_scene(scene_name)  # as the file says: load_world fits it to its robot

    def holds(mass: float) -> bool:
        try:
            world = load_world(dataclasses.replace(scene, object_mass=mass))
        except PlannerError:
            return False
        ctrl = Controller(world.robot, world.scene, list(world.candidates))
        tau = ctrl(world.q_start, np.zeros(len(world.candidates)))
        return bool(np.all(np.abs(tau) <= world.robot.effort_limit))

    if not holds(scene.object_mass):
        raise PlannerError(f"{scene.path.name}: no start grasp holds the scene's own {scene.object_mass:g} kg bar")
    lo, hi = scene.object_mass, scene.object_mass * 2
    while holds(hi):
        if hi > UNBOUNDED * scene.object_mass:
            return None
        lo, hi = hi, hi * 2
    while hi - lo > step:
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if holds(mid) else (lo, mid)
    return lo


def run(scene_name: str, timing: int) -> str:
    world = load_world(scene_name)
    start = np.asarray(world.scene.object_start, float)
    rows, lean_rows, carry_rows = [], [], []
    for law in CONTROLLERS:
        planner = Planner(world, Options(controller=law))
        planner.terminal_nlp("sqp")
        path, path_ms = _timed(planner.plan, timing)
        rows.append(f"| {law} | the scene's path | {path.feasible} | {100 * path.final_error:.1f} | {path_ms:.1f} |")
        gamma_max = max(w.gamma.max() for w in path.waypoints)
        carry = [("path", path)]
        for name, goal in GOALS[scene_name].items():
            plan, ms = _timed(lambda p=planner, goal=goal: p.plan_goal(start + np.array(goal)), timing)
            rows.append(f"| {law} | {name} | {plan.feasible} | {100 * plan.final_error:.1f} | {ms:.1f} |")
            gamma_max = max(gamma_max, max(w.gamma.max() for w in plan.waypoints))
            carry.append((name, plan))
        n_lean, r_lean, n_alone, r_alone = _leaning(world, law, path)
        lean = f"{n_lean:.1f} | {100 * r_lean:.0f} % | {n_alone:.1f} | {100 * r_alone:.0f} %"
        lean_rows.append(f"| {law} | {lean} | {gamma_max:.1f} |")
        for name, plan in carry:
            if plan.feasible:
                carry_rows.append(f"| {law} | {name} | {_carried(world, law, plan):.2f} |")
    heavy = heaviest_bar(scene_name)
    return "\n".join(
        [
            f"`python -m benchmarks.torque --scene {scene_name} --timing {timing}`, one process, both laws on the same code "
            f"(each with the scene's max_support_force, {world.scene.max_support_force:g} N).",
            "",
            "| law | plan | feasible | final error (cm) | plan time, median (ms) |",
            "|---|---|---|---|---|",
            *rows,
            "",
            "At the path's last waypoint, leaning and not (the same q, γ = 0); and the largest γ any of these plans asks:",
            "",
            "| law | ‖τ‖ leaning (N·m) | max \\|τ\\|/τ_max leaning | ‖τ‖ alone (N·m) | max \\|τ\\|/τ_max alone | max γ (N) |",
            "|---|---|---|---|---|---|",
            *lean_rows,
            "",
            "What the supports would carry: each law's torque read by the simulated robot's frictionless statics "
            "(bridge.sim), the largest |γ_read − γ_planned| over the plan's waypoints:",
            "",
            "| law | plan | max \\|γ_read − γ_planned\\| (N) |",
            "|---|---|---|",
            *carry_rows,
            "",
            "Heaviest bar with a start grasp (the start leans on nothing: the same for both laws): "
            + (
                f"{heavy:.2f} kg (the scene's is {world.scene.object_mass:g} kg)."
                if heavy is not None
                else f"no bound: {UNBOUNDED}x the scene's {world.scene.object_mass:g} kg still holds, since the bar's "
                "weight loads none of the arms' joints (they turn about the vertical); what bounds the bar is balance."
            ),
        ]
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scene", default="both", choices=["paper", "valkyrie", "both"])
    ap.add_argument("--timing", type=int, default=5)
    args = ap.parse_args()
    for scene in ["paper", "valkyrie"] if args.scene == "both" else [args.scene]:
        body = run(scene, args.timing)
        print(f"## Torque laws ({scene})\n\n{body}\n", flush=True)
        write_section(f"Torque laws ({scene})", body)


if __name__ == "__main__":
    main()
