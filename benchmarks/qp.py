"""The QP solver under SQP, side by side: time, reach, the gap to the closest point, and one answer per question.

    python -m benchmarks.qp --scene paper
    python -m benchmarks.qp --scene valkyrie

Each QP solver that casadi 3.8's wheels ship (planner.nlp.QP_SOLVERS) plans the wide goals
of benchmarks.planner twice, the second time in the reverse order, each in a process of
its own (a solver that aborts takes only its own row). Beside them, the product's qpOASES
as it was before issue 23, hot-started across plans (`Problems.reset` made a no-op): the
row that shows what determinism costs. The closest point of each goal (IPOPT from several
starts, planner.planning.closest_point) is the reference of the gap, computed once.

A row's "same answer" counts the goals whose two plans have the same bytes.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import subprocess
import sys
import time

import numpy as np

from benchmarks.markdown import write_section
from benchmarks.planner import WIDE
from planner.nlp import QP_SOLVERS, Options
from planner.planning import Planner, Problems, closest_point
from planner.world import load_world

BEFORE = "qpoases, hot-started across plans (before)"


def goals(scene_name: str, n: int) -> np.ndarray:
    scene = load_world(scene_name).scene
    (x0, x1), (y0, y1) = WIDE[scene_name]
    return np.array([scene.object_start + [dx, dy] for dy in np.linspace(y0, y1, n) for dx in np.linspace(x0, x1, n)])


def _answer(plan) -> str:
    h = hashlib.sha256()
    for w in plan.waypoints:
        h.update(np.ascontiguousarray(w.q).tobytes() + np.ascontiguousarray(w.gamma).tobytes())
    return h.hexdigest()


def run(scene_name: str, qp: str, n: int) -> dict:
    """One solver's row, in this process: per goal its plan time, end, reach and answers."""
    if qp == BEFORE:
        Problems.reset = lambda self: None  # the old behaviour, for its row only
    planner = Planner(load_world(scene_name), Options(qp="qpoases" if qp == BEFORE else qp))
    gs = goals(scene_name, n)
    planner.plan_goal(gs[0])  # builds the terminal NLP: not a plan's cost
    rows = [dict() for _ in gs]
    for rnd, order in enumerate((range(len(gs)), reversed(range(len(gs))))):
        for i in order:
            while planner.problems.prepare():  # the spare solvers, built between goals as the service does
                pass
            t0 = time.perf_counter()
            plan = planner.plan_goal(gs[i])
            ms = (time.perf_counter() - t0) * 1e3
            rows[i].setdefault("answers", []).append(_answer(plan))
            if rnd == 0:
                solved = [w for w in plan.waypoints if w.solved]
                rows[i].update(
                    ms=ms,
                    waypoint_ms=[w.solve_ms for w in plan.waypoints],
                    reached=bool(plan.reached),
                    feasible=bool(plan.feasible),
                    error=float(plan.final_error) if plan.feasible else None,
                    end=list(solved[-1].q) if solved else None,
                )
    return {"rows": rows}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scene", default="paper", choices=sorted(WIDE))
    ap.add_argument("--grid", type=int, default=4)
    ap.add_argument("--child-timeout", type=float, default=600.0, help="s a solver's process may take")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        print(json.dumps(run(args.scene, args.child, args.grid)))
        return
    results = {}
    for qp in ["qpoases", BEFORE, *(q for q in QP_SOLVERS if q != "qpoases")]:
        t0 = time.perf_counter()
        cmd = [sys.executable, "-m", "benchmarks.qp", "--scene", args.scene, "--grid", str(args.grid), "--child", qp]
        try:
            out = subprocess.run(cmd, capture_output=True, text=True, timeout=args.child_timeout)
        except subprocess.TimeoutExpired:  # proxqp spins at 100 % CPU in its first solve here
            results[qp] = {"failed": f"no answer in {args.child_timeout:.0f} s (killed)"}
            print(f"{qp}: killed after {args.child_timeout:.0f} s", flush=True)
            continue
        lines = [ln for ln in out.stdout.splitlines() if ln.startswith("{")]
        if out.returncode != 0 or not lines:
            why = (out.stderr.strip().splitlines() or [f"exit {out.returncode}"])[-1]
            results[qp] = {"failed": f"exit {out.returncode}: {why[:120]}"}
        else:
            results[qp] = json.loads(lines[-1])
        print(f"{qp}: {time.perf_counter() - t0:.0f} s", results[qp].get("failed", ""), flush=True)
    write(args, results)


def write(args, results: dict) -> None:
    world = load_world(args.scene)
    planner = Planner(world)
    gs = goals(args.scene, args.grid)
    rng = np.random.default_rng(0)
    closest = []
    for i, g in enumerate(gs):
        ends = [np.array(r["rows"][i]["end"]) for r in results.values() if "rows" in r and r["rows"][i]["end"] is not None]
        q0, lo, hi = world.q_start, world.robot.q_min, world.robot.q_max
        starts = [q0, *ends, *(np.clip(q0 + rng.normal(0.0, 0.25, q0.shape), lo, hi) for _ in range(2))]
        best = closest_point(planner.problems, g, starts).error
        ours = [r["rows"][i]["error"] for r in results.values() if "rows" in r and r["rows"][i]["error"] is not None]
        closest.append(min([best, *ours]) if np.isfinite(best) else min(ours, default=np.nan))
    closest = np.array(closest)
    lines = [
        f"`python -m benchmarks.qp --scene {args.scene} --grid {args.grid}`: {len(gs)} wide goals (benchmarks.planner's grid), "
        "each planned twice (the second pass in reverse order), without the reach map; one process per solver.",
        "",
        "| QP solver | per waypoint, median (ms) | plan, median (ms) | plan, max (ms) | reached "
        "| gap to the closest point, median / max (mm) | same answer |",
        "|---|---|---|---|---|---|---|",
    ]
    base = None
    for qp, r in results.items():
        if "rows" not in r:
            lines.append(f"| {qp} | {r['failed']} | | | | | |")
            continue
        rows = r["rows"]
        per = np.median([m for row in rows for m in row["waypoint_ms"]] or [np.nan])
        ms = np.array([row["ms"] for row in rows])
        gap = np.array([(row["error"] if row["error"] is not None else np.nan) for row in rows]) - closest
        same = sum(len(set(row["answers"])) == 1 for row in rows)
        reached = sum(row["reached"] for row in rows)
        base = np.median(ms) if qp == "qpoases" else base
        ratio = f" ({np.median(ms) / base:.2f}x)" if base else ""
        lines.append(
            f"| {qp} | {per:.2f} | {np.median(ms):.1f}{ratio} | {ms.max():.0f} | {reached}/{len(rows)} | "
            f"{np.nanmedian(gap) * 1e3:.1f} / {np.nanmax(gap) * 1e3:.1f} | {same}/{len(rows)} |"
        )
    lines += ["", "Ratios are each plan-time median over the product's (qpoases, fresh per plan), in the same run."]
    body = "\n".join(lines)
    print(body)
    write_section(f"QP solvers ({args.scene})", body)


if __name__ == "__main__":
    main()
