"""The settle's two stages against its first alone, side by side in one run, on both scenes' wide goals.

    python -m benchmarks.settle [--grid 5]

The planner plans each goal of benchmarks.planner's wide grid as the GUI does (with the start's
reach map), once with the settle as shipped (Options(settle="staged"): w_o = SETTLE_W_OBJECT until a
step stops gaining, then SETTLE_W_FINAL, planner.planning.settle) and once with its first stage alone
(Options(settle="single"), the settle before), interleaved per goal, each first on every other goal.
Per variant: goals reached, the final error, the gap to the closest point (planner.planning.closest,
from the start and both variants' ends) and the plan time.
Writes the table to BENCHMARKS.md.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from benchmarks.markdown import write_section
from benchmarks.planner import WIDE, between_goals
from planner.nlp import Options
from planner.planning import Planner, ReachMapBuilder, closest_point
from planner.world import load_world

VARIANTS = {"two stages (shipped)": "staged", "first stage alone (before)": "single"}


def run(scene_name: str, n: int) -> str:
    world = load_world(scene_name)
    planners = {name: Planner(world, Options(settle=settle)) for name, settle in VARIANTS.items()}
    # each variant's own map, as the planner service builds it (the same cells: a map has no settle in it), and
    # the closest points on a planner of their own: the closest point's IPOPT solves on a variant's solvers
    # slowed that variant's next plan 2x (paper, a first run)
    maps = {name: ReachMapBuilder(p.problems, p.q_start, np.zeros(len(p.candidates))).build() for name, p in planners.items()}
    reference = Planner(world, Options())
    (x0, x1), (y0, y1) = WIDE[scene_name]
    start = reference.scene.object_start
    goals = [start + [dx, dy] for dy in np.linspace(y0, y1, n) for dx in np.linspace(x0, x1, n)]
    rows = {name: [] for name in VARIANTS}
    closest = []
    for i, goal in enumerate(goals):
        ends = [reference.q_start]
        order = list(planners.items())
        for name, variant in order if i % 2 == 0 else order[::-1]:  # neither variant always first after a goal
            between_goals(variant)
            t0 = time.perf_counter()
            plan = variant.plan_goal(goal, reach=maps[name])
            ms = (time.perf_counter() - t0) * 1e3
            rows[name].append((plan.feasible, plan.reached, plan.final_error, ms))
            ends += [w.q for w in plan.waypoints if w.solved][-1:]
        best = closest_point(reference.problems, goal, ends).error
        closest.append(min([best] + [r[-1][2] for r in rows.values()]))  # no plan may beat the reference
    closest = np.array(closest)
    lines = [
        f"### {scene_name}: {n * n} wide goals",
        "",
        "| settle | plans feasible | goals reached | median final error (mm) | gap to the closest point: median (mm) "
        "| max | goals with a gap > 5 mm | median plan time (ms) | p90 |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    stats = {}
    for name, rs in rows.items():
        feasible, reached, err, ms = (np.array(c) for c in zip(*rs))
        gap = err - closest
        stats[name] = {"gap_max": gap.max(), "ms": np.median(ms), "reached": int(reached.sum())}
        lines.append(
            f"| {name} | {int(feasible.sum())}/{len(rs)} | {int(reached.sum())}/{len(rs)} | {1e3 * np.median(err):.2f} "
            f"| {1e3 * np.median(gap):.2f} | {1e3 * gap.max():.2f} | {int((gap > 5e-3).sum())} "
            f"| {np.median(ms):.1f} | {np.percentile(ms, 90):.1f} |"
        )
    a, b = stats["two stages (shipped)"], stats["first stage alone (before)"]
    lines += [
        "",
        f"Max gap, shipped / before: {1e3 * a['gap_max']:.2f} / {1e3 * b['gap_max']:.2f} mm; median plan time "
        f"{a['ms']:.1f} / {b['ms']:.1f} ms ({a['ms'] / b['ms']:.2f}x); reached {a['reached']} / {b['reached']}.",
        "",
        "| goal (x, y) | closest point (mm) | " + " | ".join(f"{name}: error (mm), time (ms)" for name in rows) + " |",
        "|---|---|" + "---|" * len(rows),
    ]
    for i, goal in enumerate(goals):
        cells = " | ".join(f"{1e3 * rs[i][2]:.2f}, {rs[i][3]:.0f}" for rs in rows.values())
        lines.append(f"| ({goal[0]:+.3f}, {goal[1]:.3f}) | {1e3 * closest[i]:.2f} | {cells} |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--grid", type=int, default=5)
    args = ap.parse_args()
    parts = [
        f"`python -m benchmarks.settle --grid {args.grid}`, {time.strftime('%Y-%m-%d')}: each goal planned with the "
        "start's reach map as the GUI plans it, the two variants interleaved per goal, each first on every other "
        "goal. The gap is the final error less the closest point's (the best of planner.planning.closest from the "
        "start and both ends, and of the plans). Target (issue 23): a gap of at most 5 mm on every goal."
    ]
    for scene_name in ("paper", "valkyrie"):
        text = run(scene_name, args.grid)
        print(text, flush=True)
        parts.append(text)
    write_section("Settle stages (`python -m benchmarks.settle`)", "\n\n".join(parts))


if __name__ == "__main__":
    main()
