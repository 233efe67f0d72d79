"""Planner benchmark: three solvers on the identical NLP, side by side in one run.

    python -m benchmarks.planner [--repeats 5] [--goals 200]

- "planner": `--solver sqp` as shipped: casadi sqpmethod + qpOASES over contact
  modes (planner.modes), warm-started, its answer verified with Pinocchio, falling
  back to IPOPT when that fails. Its per-waypoint time is the whole of
  `solve_waypoint` (verification included); "solver" is its casadi calls alone;
- "ipopt": casadi IPOPT with default options (bound relaxation off);
- "slsqp": scipy SLSQP with exact casadi gradients and Jacobians.
Success means the answer passes every check of `planner.check.violations`.
Writes the table to BENCHMARKS.md.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy.optimize import minimize

from benchmarks.markdown import write_section
from planner.check import violations
from planner.nlp import ContactNLP, Options
from planner.plan import Planner
from planner.world import load_world


@dataclass(frozen=True)
class Attempt:
    """One SLSQP solve: its x (the NLP's layout), verdict and time (s)."""

    x: np.ndarray
    success: bool
    seconds: float


class Slsqp:
    """scipy SLSQP on ContactNLP's f and g, with casadi's exact derivatives."""

    def __init__(self, nlp: ContactNLP):
        self.nlp = nlp
        x, p = nlp.x, nlp.p
        self.f = ca.Function("f", [x, p], [nlp.f, ca.gradient(nlp.f, x)])
        self.g = ca.Function("g", [x, p], [nlp.g, ca.jacobian(nlp.g, x)])
        eq = nlp.lbg == nlp.ubg
        self.eq, self.lo, self.hi = eq, ~eq & np.isfinite(nlp.lbg), ~eq & np.isfinite(nlp.ubg)

    def solve(self, theta, desired, warm=None):
        nlp = self.nlp
        p = nlp.params(theta, desired)
        lbx, ubx = nlp.bounds(theta)
        x0 = np.zeros(nlp.x.numel()) if warm is None else warm.x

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
        return Attempt(r.x, bool(r.success), time.perf_counter() - t0)


def _check(planner, x, theta, desired) -> bool:
    lay = planner.nlp.layout
    ev = planner.checker.evaluate(lay.q(x, theta), lay.forces(x), desired)
    return not violations(planner.robot, planner.scene, ev)


def run_path(planner, solve, path):
    times, solver, ok, theta, warm = [], [], [], planner.q_start.copy(), None
    t_plan = time.perf_counter()
    for desired in path:
        res, seconds, in_solver = solve(theta, desired, warm)
        good = res is not None and _check(planner, res.x, theta, desired)
        times.append(seconds)
        solver.append(in_solver)
        ok.append(good)
        if good:
            theta, warm = planner.nlp.layout.q(res.x, theta), res
    return times, solver, ok, time.perf_counter() - t_plan


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--goals", type=int, default=200)
    args = ap.parse_args()
    world = load_world("paper")
    scene = world.scene
    planner = Planner(world, Options(solver="sqp"))
    ipopt = ContactNLP(world.robot, scene, planner.candidates, Options(solver="ipopt"))
    slsqp = Slsqp(planner.nlp)

    answered_by = []  # the planner's solver per solved waypoint: "sqp", or "ipopt" for the fallback

    def s_planner(theta, desired, warm):
        t0 = time.perf_counter()
        wp, res = planner.solve_waypoint(0, theta, desired, warm)
        if wp.solved:
            answered_by.append(wp.solver)
        return (res if wp.solved else None), time.perf_counter() - t0, wp.solve_ms * 1e-3

    def s_ipopt(theta, desired, warm):
        res = ipopt.solve(theta, desired)
        return (res if res.success else None), res.seconds, res.seconds

    def s_slsqp(theta, desired, warm):
        res = slsqp.solve(theta, desired, warm)
        return (res if res.success else None), res.seconds, res.seconds

    solvers = {"planner (sqp + fallback)": s_planner, "casadi ipopt": s_ipopt, "scipy slsqp": s_slsqp}
    path = scene.path_xy()
    rows, by_sqp = {}, {}
    for name, solve in solvers.items():
        per, in_solver, plans, succ = [], [], [], []
        for _ in range(args.repeats):
            t, s, ok, total = run_path(planner, solve, path)
            per += t
            in_solver += s
            plans.append(total)
            succ += ok
        rows[name] = {
            "per": np.array(per) * 1e3,
            "solver": np.array(in_solver) * 1e3,
            "plan": np.array(plans) * 1e3,
            "path_ok": np.mean(succ),
        }

    by_sqp["path"] = (answered_by.count("sqp"), len(answered_by))
    answered_by.clear()
    rng = np.random.default_rng(0)
    start = scene.object_start
    goals = start + np.column_stack([rng.uniform(-0.08, 0.08, args.goals), rng.uniform(0.0, 0.09, args.goals)])
    solved = {name: [] for name in solvers}
    for desired in goals:
        for name, solve in solvers.items():
            res, _, _ = solve(planner.q_start, desired, None)
            solved[name].append(res is not None and _check(planner, res.x, planner.q_start, desired))
    feasible = np.any(np.array(list(solved.values())), axis=0)
    by_sqp["random goals"] = (answered_by.count("sqp"), len(answered_by))

    lines = [
        f"`python -m benchmarks.planner --repeats {args.repeats} --goals {args.goals}`, {time.strftime('%Y-%m-%d')}.",
        "",
        f"Paper path (9 waypoints) x {args.repeats}, then {args.goals} random goals from the start "
        f"(within 8 cm sideways, 0-9 cm forward); {int(feasible.sum())} of them solved by at least one solver.",
        "",
        "| solver | per waypoint median (ms) | p95 | max | of which solver, median (ms) | whole plan median (ms) "
        "| paper-path success | random-goal success (of feasible) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name in solvers:
        r = rows[name]
        rg = np.array(solved[name])[feasible].mean() if feasible.any() else float("nan")
        lines.append(
            f"| {name} | {np.median(r['per']):.2f} | {np.percentile(r['per'], 95):.2f} | {r['per'].max():.2f} | "
            f"{np.median(r['solver']):.2f} | {np.median(r['plan']):.1f} | {100 * r['path_ok']:.0f}% | {100 * rg:.1f}% |"
        )
    base = np.median(rows["planner (sqp + fallback)"]["per"])
    ratios = ", ".join(f"{n} {np.median(rows[n]['per']) / base:.1f}x" for n in solvers)
    answers = ", ".join(f"{k} {a} of {b}" for k, (a, b) in by_sqp.items())
    lines += ["", "Median ratio to the planner: " + ratios, ""]
    lines += ["Planner waypoints answered by SQP itself (not the IPOPT fallback): " + answers, ""]
    text = "\n".join(lines)
    print(text)
    write_section("Planner (`python -m benchmarks.planner`)", text)


if __name__ == "__main__":
    main()
