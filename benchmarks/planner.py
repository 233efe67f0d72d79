"""Planner benchmark: three solvers on the identical NLPs, side by side in one run.

    python -m benchmarks.planner [--scene paper|valkyrie] [--repeats 3] [--grid 5] [--timing 21] [--maps 5]

- "planner": `--solver sqp` as shipped: casadi sqpmethod + qpOASES over contact
  modes (planner.nlp.modes), warm-started, every answer verified with Pinocchio, with
  IPOPT as the fallback where the planner uses it;
- "ipopt": casadi IPOPT with default options (bound relaxation off);
- "slsqp": scipy SLSQP with exact casadi gradients and Jacobians.
Each solves the same waypoint NLP (Eq. 6) and the same terminal NLP (the settle).

1. The scene's path (9 waypoints), `--repeats` times: per-waypoint and plan time.
2. Wide goals: a `--grid`² grid over the scene's work plane (`WIDE`: for the paper ±15 cm
   sideways and 10 to 50 cm forward of the bar's start, for Valkyrie ±10 cm and 5 to
   40 cm), each a full plan from the start as the GUI plans it (path, then the
   settle phase; the planner with the start's reach map, whose routes it follows where
   the straight path ends short, and also without it). Per solver: plans feasible, goals reached within goal_tolerance,
   the median final error and plan time. For every goal, the closest point
   (planner.planning.closest: IPOPT from several starts, in every contact mode) gives the best
   final error any motion could reach; the planner's optimality gap is its final
   error less that.
3. The 40 cm goal, `--timing` times: the plan time, settle included, with the map and
   without, and with the map but the stream between waypoints unchecked (`Planner.bridged`
   off: the planner before its stream was checked), interleaved (for Valkyrie also the goal at its own path's end,
   which it can nearly reach). The check's own cost is timed inside the plans with the map:
   the difference of two plans' times is mostly the solver's run-to-run spread.
4. The reach map from the start, `--maps` times: its build time (measured first: the
   last one is the map the wide goals use).
Writes the tables to BENCHMARKS.md, a section per scene.

On Valkyrie the NLP is identical for the three solvers but for N_S's support mask:
SQP solves each contact mode with the mode's exact mask, IPOPT and SLSQP the full NLP
with the smooth γ/(γ + 0.01 N) (planner.nlp), as neither has a mode.
"""

from __future__ import annotations

import argparse
import time

import casadi as ca
import numpy as np
from scipy.optimize import minimize

from benchmarks.markdown import write_section
from planner.nlp import STEP_LIMIT, ContactNLP, Options, Solution
from planner.planning import Planner, ReachMapBuilder, closest_point
from planner.world import load_world

PLANNER = "planner (sqp + fallback)"
#: the wide goals' grid per scene: (sideways range, forward range) from the bar's start, m
WIDE = {"paper": ((-0.15, 0.15), (0.10, 0.50)), "valkyrie": ((-0.10, 0.10), (0.05, 0.40))}
#: the targets per scene (issue 23's): per waypoint median (ms), the 40 cm plan and the scene's own goal's (ms,
#: settle included, with the reach map), the IPOPT ratio, the gap to the closest point on every wide goal (m)
TARGETS = {
    "paper": {"far_ms": 25.0, "gap": 5e-3},
    "valkyrie": {"per_ms": 3.0, "far_ms": 60.0, "own_ms": 30.0, "ipopt_ratio": 10.0, "gap": 5e-3},
}


class Slsqp:
    """scipy SLSQP on a ContactNLP's f and g, with casadi's exact derivatives; solves as ContactNLP.solve does."""

    def __init__(self, nlp: ContactNLP):
        self.nlp, self.layout = nlp, nlp.layout
        x, p = nlp.x, nlp.p
        self.f = ca.Function("f", [x, p], [nlp.f, ca.gradient(nlp.f, x)])
        self.g = ca.Function("g", [x, p], [nlp.g, ca.jacobian(nlp.g, x)])
        eq = nlp.lbg == nlp.ubg
        self.eq, self.lo, self.hi = eq, ~eq & np.isfinite(nlp.lbg), ~eq & np.isfinite(nlp.ubg)

    def __getattr__(self, name: str):
        return getattr(self.nlp, name)  # the rest is the NLP's own: its layout, rows, parameters

    def solve(self, theta, p_des, x0=None, multipliers=None, w_slack=None, mode=None, terminal=None, step_limit=STEP_LIMIT):
        nlp, lay = self.nlp, self.layout
        p = nlp.params(theta, p_des, w_slack, terminal)
        lbx, ubx = nlp.bounds(theta, step_limit)
        x0 = np.clip(lay.zeros() if x0 is None else x0, lbx, ubx)

        def g(x):
            return np.asarray(self.g(x, p)[0]).ravel()

        def jg(x):
            return np.asarray(self.g(x, p)[1])

        cons = [
            {"type": "eq", "fun": lambda x: g(x)[self.eq] - nlp.lbg[self.eq], "jac": lambda x: jg(x)[self.eq]},
            {"type": "ineq", "fun": lambda x: g(x)[self.lo] - nlp.lbg[self.lo], "jac": lambda x: jg(x)[self.lo]},
            {"type": "ineq", "fun": lambda x: nlp.ubg[self.hi] - g(x)[self.hi], "jac": lambda x: -jg(x)[self.hi]},
        ]
        t0 = time.perf_counter()
        r = minimize(
            lambda x: float(self.f(x, p)[0]),
            x0,
            jac=lambda x: np.asarray(self.f(x, p)[1]).ravel(),
            bounds=list(zip(lbx, np.where(np.isinf(ubx), None, ubx), strict=True)),
            constraints=cons,
            method="SLSQP",
            options={"maxiter": 200, "ftol": 1e-10},
        )
        seconds = time.perf_counter() - t0
        rows = g(r.x)
        # SLSQP gives no multipliers: what binds is then found by the reach test alone (planner.planning.binding)
        lam_x, lam_g = np.zeros(lay.size), np.zeros(len(rows))
        q, gamma = lay.q(r.x, theta), lay.forces(r.x)
        return Solution(r.x, q, gamma, lay.slack_value(r.x), rows, lam_x, lam_g, bool(r.success), str(r.message), r.nit, seconds)


def planners(world) -> dict[str, Planner]:
    """The three solvers, each as a Planner over the same world and NLPs."""
    sqp, ipopt = Planner(world, Options(solver="sqp")), Planner(world, Options(solver="ipopt"))
    slsqp = Planner(world, Options(solver="ipopt"))
    slsqp.problems.waypoint = Slsqp(slsqp.problems.waypoint)
    slsqp.problems.terminals["ipopt"] = Slsqp(ipopt.terminal_nlp("ipopt"))
    for p in (sqp, ipopt):
        p.terminal_nlp(p.options.solver)
    return {PLANNER: sqp, "casadi ipopt": ipopt, "scipy slsqp": slsqp}


def between_goals(planner: Planner) -> None:
    """What the planner service does between goals, off a goal's clock: the spare SQP solvers a plan
    starts on (and takes after a failed QP) are built (planner.planning.Problems.prepare)."""
    while planner.problems.prepare():
        pass


def paper_path(solvers: dict, repeats: int) -> dict:
    rows = {}
    for name, planner in solvers.items():
        per, plans, ok = [], [], []
        for _ in range(repeats):
            between_goals(planner)
            plan = planner.plan()
            per += [w.solve_ms for w in plan.waypoints]
            plans.append(plan.ms)
            ok += [w.solved for w in plan.waypoints]
        rows[name] = {"per": np.array(per), "plan": np.array(plans), "ok": np.mean(ok)}
    return rows


def wide_goals(solvers: dict, n: int, reach, wide) -> tuple[np.ndarray, dict, np.ndarray]:
    """Every goal of the grid by every solver, and the closest point of each.

    The planner plans as the GUI does, with the reach map of the start (its routes
    where the straight path ends short); it is also run without it, as are the others
    (a reach map by IPOPT would take ~30 s). The closest points are solved on a planner of their own:
    on the timed planner's solvers they slowed its next plan ~2x (benchmarks.settle, BENCHMARKS.md).
    """
    sqp = next(iter(solvers.values()))
    reference = Planner(sqp.world, sqp.options)
    start = sqp.scene.object_start
    (x0, x1), (y0, y1) = wide
    goals = np.array([start + [dx, dy] for dy in np.linspace(y0, y1, n) for dx in np.linspace(x0, x1, n)])
    variants = [(PLANNER, sqp, reach), ("planner, no reach map", sqp, None)]
    variants += [(name, p, None) for name, p in solvers.items() if p is not sqp]
    results = {name: [] for name, _, _ in variants}
    closest = []
    rng = np.random.default_rng(0)
    for goal in goals:
        ends = []
        for name, planner, rmap in variants:
            between_goals(planner)
            t0 = time.perf_counter()
            plan = planner.plan_goal(goal, reach=rmap)
            ms = (time.perf_counter() - t0) * 1e3
            results[name].append({"feasible": plan.feasible, "reached": plan.reached, "error": plan.final_error, "ms": ms})
            solved = [w for w in plan.waypoints if w.solved]
            if solved:
                ends.append(solved[-1].q)
        q0, lo, hi = sqp.q_start, sqp.robot.q_min, sqp.robot.q_max
        starts = [q0, *ends, *(np.clip(q0 + rng.normal(0.0, 0.25, q0.shape), lo, hi) for _ in range(2))]
        best = closest_point(reference.problems, goal, starts)
        ours = min(r["error"] for rs in results.values() for r in rs[-1:])  # no plan may beat the reference
        closest.append(min(best.error, ours) if np.isfinite(best.error) else ours)
    return goals, results, np.array(closest)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scene", default="paper", choices=sorted(WIDE))
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--grid", type=int, default=5)
    ap.add_argument("--timing", type=int, default=21)
    ap.add_argument("--maps", type=int, default=5)
    args = ap.parse_args()
    world = load_world(args.scene)
    scene = world.scene
    solvers = planners(world)
    sqp = solvers[PLANNER]

    path = paper_path(solvers, args.repeats)
    maps = []
    for _ in range(args.maps):
        t0 = time.perf_counter()
        m = ReachMapBuilder(sqp.problems, sqp.q_start, np.zeros(len(sqp.candidates))).build()
        maps.append(time.perf_counter() - t0)
    goals, wide, closest = wide_goals(solvers, args.grid, m, WIDE[args.scene])
    far = scene.object_start + [0.0, 0.40]
    own = scene.object_start + scene.path_displacement  # the scene's own path's end
    timed = {"40 cm": far} if np.allclose(own, far) else {"40 cm": far, "the scene's path end": own}
    timing = {k: ([], [], [], []) for k in timed}
    last = {}
    checking = []  # ms inside Planner.bridged (the stream check and its bridges), per call
    bridged = sqp.bridged

    def timed_bridged(plan, truncate=True):
        t0 = time.perf_counter()
        try:
            return bridged(plan, truncate)
        finally:
            checking.append((time.perf_counter() - t0) * 1e3)

    for _ in range(args.timing):  # interleaved: with the map, as the GUI plans; without; with, its stream unchecked
        for name, goal in timed.items():
            for rmap, out in zip((m, None), timing[name]):
                checking.clear()
                sqp.bridged = timed_bridged
                try:
                    between_goals(sqp)
                    t0 = time.perf_counter()
                    last[name] = sqp.plan_goal(goal, reach=rmap)
                    out.append((time.perf_counter() - t0) * 1e3)
                finally:
                    del sqp.bridged
                if rmap is not None:
                    timing[name][3].append(sum(checking))
            sqp.bridged = lambda plan, truncate=True: plan  # the planner before its stream was checked
            try:
                between_goals(sqp)
                t0 = time.perf_counter()
                sqp.plan_goal(goal, reach=m)
                timing[name][2].append((time.perf_counter() - t0) * 1e3)
            finally:
                del sqp.bridged
    ipopt_times = []
    for _ in range(max(1, args.timing // 7)):  # IPOPT on the same goal, for the ratio (no reach map: it would take minutes)
        t0 = time.perf_counter()
        solvers["casadi ipopt"].plan_goal(own)
        ipopt_times.append((time.perf_counter() - t0) * 1e3)

    tol = scene.goal_tolerance
    reachable = closest <= tol
    ours = wide[PLANNER]
    gap = np.array([r["error"] for r in ours]) - closest
    reached_of_reachable = np.mean([r["reached"] for r, ok in zip(ours, reachable) if ok]) if reachable.any() else np.nan
    (sx0, sx1), (fy0, fy1) = WIDE[args.scene]
    command = "python -m benchmarks.planner" + (f" --scene {args.scene}" if args.scene != "paper" else "")
    lines = [
        f"`{command} --repeats {args.repeats} --grid {args.grid} --timing {args.timing} --maps {args.maps}`, "
        f"{time.strftime('%Y-%m-%d')}.",
        "",
        f"{'Paper' if args.scene == 'paper' else 'The scene' + chr(39) + 's'} path ({scene.waypoints} waypoints, "
        f"{100 * np.linalg.norm(scene.path_displacement):.0f} cm, the paper's r_o lag, no settle) x {args.repeats}:",
        "",
        "| solver | per waypoint median (ms) | p95 | max | whole plan median (ms) | waypoints solved |",
        "|---|---|---|---|---|---|",
    ]
    for name, r in path.items():
        lines.append(
            f"| {name} | {np.median(r['per']):.2f} | {np.percentile(r['per'], 95):.2f} | {r['per'].max():.2f} | "
            f"{np.median(r['plan']):.1f} | {100 * r['ok']:.0f}% |"
        )
    base = np.median(path[PLANNER]["per"])
    ratios = ", ".join(f"{n} {np.median(r['per']) / base:.1f}x" for n, r in path.items())
    lines += ["", "Median ratio to the planner, per waypoint: " + ratios]
    lines += [
        "",
        f"Wide goals: {len(goals)} targets on a {args.grid} x {args.grid} grid, {100 * sx0:+.0f} to {100 * sx1:+.0f} cm "
        f"sideways and {100 * fy0:.0f} to {100 * fy1:.0f} cm forward",
        f"of the bar's start, each a full plan from the start (path, then the settle phase). The closest point shows "
        f"{int(reachable.sum())} of them reachable within the goal tolerance ({1e3 * tol:.0f} mm).",
        "",
        "| solver | plans feasible | goals reached | reached, of the reachable | median final error (mm) "
        "| median plan time (ms) |",
        "|---|---|---|---|---|---|",
    ]
    for name, rs in wide.items():
        reached = [r["reached"] for r in rs]
        of = np.mean([r for r, ok in zip(reached, reachable) if ok]) if reachable.any() else np.nan
        lines.append(
            f"| {name} | {sum(r['feasible'] for r in rs)}/{len(rs)} | {sum(reached)}/{len(rs)} | {100 * of:.0f}% | "
            f"{1e3 * np.median([r['error'] for r in rs]):.2f} | {np.median([r['ms'] for r in rs]):.1f} |"
        )
    ipopt_ms = np.median([r["ms"] for r in wide["casadi ipopt"]])
    wide_ratio = ipopt_ms / np.median([r["ms"] for r in ours])
    lines += [
        "",
        f"Median plan time, ipopt / planner: {wide_ratio:.1f}x.",
        f"Planner's optimality gap (its final error less the closest point's): median {1e3 * np.median(gap):.2f} mm, "
        f"max {1e3 * gap.max():.2f} mm.",
        "",
        "| goal (x, y) | planner final error (mm) | closest point (mm) | gap (mm) |",
        "|---|---|---|---|",
    ]
    for goal, r, c in zip(goals, ours, closest):
        lines.append(
            f"| ({goal[0]:+.3f}, {goal[1]:.3f}) | {1e3 * r['error']:.2f} | {1e3 * c:.2f} | {1e3 * (r['error'] - c):.2f} |"
        )
    counts = m.counts()
    lines.append("")
    for name, goal in timed.items():
        with_map, bare, unchecked, check = timing[name]
        plan = last[name]
        share = np.median(np.array(check) / np.array(with_map))
        lines.append(
            f"{name[0].upper() + name[1:]} goal ({goal[0]:.2f}, {goal[1]:.2f}), settle included, x {args.timing}: median "
            f"{np.median(with_map):.1f} ms (p90 {np.percentile(with_map, 90):.1f}) with the reach map, "
            f"{np.median(bare):.1f} ms without, {np.median(unchecked):.1f} ms with the map and its stream between "
            f"waypoints unchecked; the stream check and its bridges themselves (`Planner.bridged`, timed inside the "
            f"plans with the map): median {np.median(check):.1f} ms, {100 * share:.0f}% of the plan; "
            f"it ends {1e3 * plan.final_error:.1f} mm from the goal "
            f"({'reached' if plan.reached else 'short: ' + plan.shortfall})."
        )
    n_ipopt, ipopt_median = len(ipopt_times), np.median(ipopt_times)
    lines.append(f"IPOPT's plan to ({own[0]:.2f}, {own[1]:.2f}), no reach map, x {n_ipopt}: median {ipopt_median:.1f} ms.")
    lines.append(
        f"Reach map from the start, x {args.maps}: median {np.median(maps):.2f} s (max {max(maps):.2f}); {len(m.xs)} x "
        f"{len(m.ys)} cells at 5 cm: {counts['reached']} reached, {counts['short']} short, {counts['none']} no safe plan."
    )
    lines += ["", _targets(args.scene, path, wide, reachable, reached_of_reachable, gap, timing, maps, wide_ratio)]
    text = "\n".join(lines)
    print(text)
    heading = "Planner (`python -m benchmarks.planner`)" if args.scene == "paper" else f"Planner on Valkyrie (`{command}`)"
    write_section(heading, text)


def _targets(scene, path, wide, reachable, reached_of_reachable, gap, timing, maps, wide_ratio) -> str:
    """The issue's targets for the scene, each met or not, with its number."""

    def said(ok: bool) -> str:
        return "met" if ok else "**not met**"

    t = TARGETS[scene]
    far_ms = np.median(timing["40 cm"][0])
    share, map_s = reached_of_reachable, np.median(maps)
    gap_said = f"gap <= {1e3 * t['gap']:g} mm on every goal: {said(gap.max() <= t['gap'])} (max {1e3 * gap.max():.2f} mm)"
    far_said = f"40 cm plan <= {t['far_ms']:g} ms: {said(far_ms <= t['far_ms'])} ({far_ms:.1f} ms)"
    if scene == "paper":
        return (
            f"Targets: reached >= 95% of the reachable: {said(share >= 0.95)} ({100 * share:.0f}%); {gap_said}; "
            f"{far_said}; reach map <= 2 s: {said(map_s <= 2.0)} ({map_s:.2f} s)."
        )
    plan_ms = np.median(timing["the scene's path end"][0])
    per = np.median(path[PLANNER]["per"])
    per_ratio = np.median(path["casadi ipopt"]["per"]) / per
    success = {name: sum(r["reached"] for r in rs) for name, rs in wide.items()}
    solved = {name: r["ok"] for name, r in path.items()}
    equal = success[PLANNER] >= success["casadi ipopt"] and solved[PLANNER] >= solved["casadi ipopt"]
    return (
        f"Targets: median <= {t['per_ms']:g} ms per waypoint: {said(per <= t['per_ms'])} ({per:.2f} ms); {far_said}; "
        f"<= {t['own_ms']:g} ms for the scene's own goal: {said(plan_ms <= t['own_ms'])} ({plan_ms:.1f} ms); "
        f"{gap_said}; >= {t['ipopt_ratio']:g}x faster than IPOPT at equal or better success: "
        f"{said(min(per_ratio, wide_ratio) >= t['ipopt_ratio'] and equal)} ({per_ratio:.0f}x per waypoint, {wide_ratio:.0f}x "
        f"per wide-goal plan; goals reached {success[PLANNER]} against {success['casadi ipopt']}, path waypoints "
        f"{100 * solved[PLANNER]:.0f}% against {100 * solved['casadi ipopt']:.0f}%); reach map: {np.median(maps):.2f} s."
    )


if __name__ == "__main__":
    main()
