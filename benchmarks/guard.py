"""The guard's cost per command, in one process: with the ZMP predicted, and without.

    python -m benchmarks.guard [--rounds 5]

The genuine stream of a plan (the paper's 40 cm path; Valkyrie 22.5 cm forward, leaning
on both rims) goes command by command through `bridge.safety.Guard.command`, with no
Zenoh and no robot: only the checks. Side by side, interleaved in rounds, the same
stream through three guards:

- the tolerances only (the guard before the prediction: what it let through includes
  commands that tip the robot, tests/bridge/lies.py);
- the prediction on Pinocchio's kinematics (`planner.physics.check.Checker.held`, what a user
  of this package would reach for first);
- the prediction as the bridge makes it (`bridge.verify.Predictor`: planner.physics.balance's
  compiled function, on casadi's buffer call).

Medians over the rounds of each round's per-command median and p99 (µs).
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from benchmarks.markdown import write_section
from bridge.safety import Guard, Limits
from bridge.verify import Prediction, Predictor, VerifiedPlan, Verifier
from planner.nlp import Options
from planner.physics import Checker, Controller
from planner.planning import Planner, interpolate, stream_length
from planner.world import World, load_world
from planner_service.config import PlannerConfig
from planner_service.service import preview

GOALS = {"paper": None, "valkyrie": [0.0, 0.225]}  # m from the bar's start; None: the paper's path


class HeldPredictor:
    """Predictor's prediction on Checker.held: Pinocchio's kinematics, then the compiled statics."""

    def __init__(self, world: World):
        self.checker = Checker(world.robot, world.scene, list(world.candidates), grasp=world.grasp)
        self.centre, self.names = world.scene.zmp_desired, tuple(c.name for c in world.candidates)

    def __call__(self, q: np.ndarray, tau: np.ndarray, ref) -> Prediction:
        gamma = ref.pushed(tau)
        zmp, lost = self.checker.held(q, gamma)
        return Prediction(gamma, lost, math.hypot(*(zmp - self.centre)), self.names)


def no_prediction(q: np.ndarray, tau: np.ndarray, ref) -> Prediction:
    """The guard before the prediction: every command inside the circle, whatever it does."""
    return Prediction(ref.support, np.zeros(len(ref.support), bool), 0.0, ())


def stream(world: World, plan: VerifiedPlan) -> list[tuple]:
    """The genuine commands (seq, q_des, tau_ff, phase, final) as the planner streams them."""
    ctrl = Controller(world.robot, world.scene, list(world.candidates))
    n = stream_length(plan.rate_hz, plan.durations)
    out = []
    for seq in range(n + 1):
        phase = plan.phase_of(seq)
        q = interpolate(plan.path, phase)
        out.append((seq, q, ctrl(q, plan.support_at(phase)), phase, seq == n))
    return out


def per_command(world: World, plan: VerifiedPlan, commands: list[tuple], predict) -> np.ndarray:
    """µs per command through a fresh guard; every command must be accepted."""
    guard = Guard(Limits.of(world), world.robot.joint_names, predict, contacts=len(world.candidates))
    assert guard.saw_plan(plan.plan_id, plan.digest, 0, 0) == ""
    assert guard.approve(plan, plan.path[0], 0)[0]
    period = int(1e9 / plan.rate_hz)
    times = np.empty(len(commands))
    for i, (seq, q, tau, phase, final) in enumerate(commands):
        now = (seq + 1) * period
        t = time.perf_counter_ns()
        d = guard.command(seq, now, plan.plan_id, q, tau, phase, final, now)
        times[i] = time.perf_counter_ns() - t
        assert d.accepted, d.reason
    return times / 1e3


def run(rounds: int) -> str:
    rows, added = [], []
    for scene, goal in GOALS.items():
        try:
            planner = Planner(load_world(scene), Options(solver="sqp"))
        except Exception as exc:  # Valkyrie needs the optional extra
            rows.append(f"| {scene} | not run: {exc} | | | | | | |")
            continue
        world = planner.world
        plan = planner.plan() if goal is None else planner.plan_goal(world.scene.object_start + np.array(goal))
        msg = preview("bench", 1, plan, np.zeros(len(world.candidates)), planner, PlannerConfig())
        verified = Verifier(world).verify(msg, "d" * 64)
        commands = stream(world, verified)
        guards = {"tolerances only": no_prediction, "held": HeldPredictor(world), "predictor": Predictor(world)}
        stats = {name: [] for name in guards}
        for _ in range(rounds):
            for name, predict in guards.items():
                t = per_command(world, verified, commands, predict)
                stats[name].append((np.median(t), np.percentile(t, 99)))
        med = {name: np.median(np.array(s), axis=0) for name, s in stats.items()}
        base, held, pred = med["tolerances only"], med["held"], med["predictor"]
        added.append((scene, pred[0] - base[0], pred[1] - base[1]))
        rows.append(
            f"| {scene} | {len(commands)} | {base[0]:.1f} / {base[1]:.1f} | {held[0]:.1f} / {held[1]:.1f} "
            f"| {pred[0]:.1f} / {pred[1]:.1f} | +{pred[0] - base[0]:.1f} | +{held[0] - base[0]:.1f} "
            f"| {(held[0] - base[0]) / (pred[0] - base[0]):.1f}x |"
        )
        print(rows[-1], flush=True)
    return "\n".join(
        [
            f"`python -m benchmarks.guard --rounds {rounds}`, {time.strftime('%Y-%m-%d')}.",
            "",
            "Per command through `Guard.command`, in one process (µs, p50 / p99; medians of the rounds):",
            "",
            "| scene | commands | tolerances only | + ZMP on Checker.held | + ZMP on Predictor | Predictor adds (p50) "
            "| Checker.held adds (p50) | held / Predictor, added |",
            "|---|---|---|---|---|---|---|---|",
            *rows,
            "",
            *(
                f"{scene}: the ZMP rule adds {p50:.1f} µs a command at p50 and {p99:.1f} µs at p99, in one process, "
                "on top of the other checks (the trust issue's budget, 100 µs for all of them at 1 kHz, is judged "
                "over Zenoh: `benchmarks.runtime`)."
                for scene, p50, p99 in added
            ),
        ]
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rounds", type=int, default=5)
    body = run(ap.parse_args().rounds)
    write_section("Guard (`python -m benchmarks.guard`)", body)
    print(body)


if __name__ == "__main__":
    main()
