"""Planning a path: one contact-implicit NLP per waypoint, each result checked.

A waypoint's solution is evaluated again with Pinocchio's own kinematics
(planner.check) and every constraint is checked there. Any failure marks the
waypoint failed with its reasons, and the next waypoint starts from the last solved
one: a failed result is never used as a motion.

With `--solver sqp` the answer comes from SQP over contact modes (planner.modes);
IPOPT on the full NLP is the safety net when that answer does not verify.
"""

from __future__ import annotations

import enum
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from planner import modes
from planner.check import Checker, Evaluation, violations
from planner.errors import PlanningError
from planner.nlp import ContactNLP, Options, Solution
from planner.world import World


class Status(enum.StrEnum):
    SOLVED = "solved"
    FAILED = "failed"


@dataclass(frozen=True)
class Waypoint:
    """One planned waypoint, checked.

    Attributes:
        index: its place in the path, from 0.
        status: solved, or failed (then `reason` says which constraints broke, and
            the motion never goes there).
        reason: "" when solved.
        q: (n,) rad.
        desired: (2,) m, p_o^d.
        gamma: (k,) N, the support force per candidate.
        slack: N·m, the complementarity slack.
        solve_ms: ms in the solvers (the fallback's included).
        iterations: solver iterations, summed likewise.
        solver: "sqp" or "ipopt": which answered (or failed last).
        evaluation: the check of (q, γ) with Pinocchio.
    """

    index: int
    status: Status
    reason: str
    q: np.ndarray
    desired: np.ndarray
    gamma: np.ndarray
    slack: float
    solve_ms: float
    iterations: int
    solver: str
    evaluation: Evaluation

    @property
    def solved(self) -> bool:
        return self.status == Status.SOLVED


@dataclass(frozen=True)
class Plan:
    """A planned path from a start configuration.

    Attributes:
        start: (n,) rad, the configuration planned from.
        waypoints: in path order; a failed one keeps its place.
        ms: wall time of the whole plan, in ms.
    """

    start: np.ndarray
    waypoints: tuple[Waypoint, ...]
    ms: float

    @property
    def feasible(self) -> bool:
        """Every waypoint solved (and there is at least one)."""
        return bool(self.waypoints) and all(w.solved for w in self.waypoints)

    @property
    def reason(self) -> str:
        """Why the plan is not feasible, per failed waypoint; "" when it is."""
        if not self.waypoints:
            return "no waypoint was planned"
        return "; ".join(f"waypoint {w.index}: {w.reason}" for w in self.waypoints if not w.solved)


class Planner:
    """Plans waypoints in one world; holds the NLPs so they are built once."""

    def __init__(self, world: World, options: Options = Options()):
        self.world, self.options = world, options
        self.robot, self.scene, self.candidates = world.robot, world.scene, list(world.candidates)
        self.q_start = world.q_start
        self.nlp = ContactNLP(self.robot, self.scene, self.candidates, options)
        self.checker = Checker(self.robot, self.scene, self.candidates)
        self._fallback = None

    def fallback(self) -> ContactNLP:
        if self._fallback is None:
            opts = Options(solver="ipopt", balance=self.options.balance, torque_limits=self.options.torque_limits)
            self._fallback = ContactNLP(self.robot, self.scene, self.candidates, opts)
        return self._fallback

    def solve_waypoint(
        self, index: int, theta: np.ndarray, desired: np.ndarray, warm: Solution | None
    ) -> tuple[Waypoint, Solution | None]:
        """Solve, check, and fall back to IPOPT when the first solver's answer does not hold.

        Returns the waypoint and, when it is solved, the solution that warm-starts the next.
        """
        if not np.all(np.isfinite(desired)) or desired.shape != (2,):
            raise PlanningError(f"waypoint {index}: the target must be two finite numbers (x, y), got {desired!r}")
        attempts = [self.options.solver] + (["ipopt"] if self.options.solver == "sqp" else [])
        total_ms, iters, reasons = 0.0, 0, []
        for name in attempts:
            # the fallback NLP is built on first need: building it costs ~30 SQP solves
            problem = self.nlp if name == self.options.solver else self.fallback()
            if name == "sqp":
                res = modes.solve(problem, theta, desired, warm)
            else:
                x0 = warm.x if warm is not None and name == self.options.solver else None
                res = problem.solve(theta, desired, x0)
            total_ms += res.seconds * 1e3
            iters += res.iterations
            ev = self.checker.evaluate(res.q, res.gamma, desired)
            broken = violations(self.robot, self.scene, ev)
            if res.success and not broken:
                wp = Waypoint(index, Status.SOLVED, "", res.q, desired, res.gamma, res.slack, total_ms, iters, name, ev)
                return wp, res
            why = broken if res.success else [f"{name} did not converge ({res.status})", *broken]
            reasons.append(f"{name}: " + "; ".join(why))
        wp = Waypoint(index, Status.FAILED, " | ".join(reasons), res.q, desired, res.gamma, res.slack, total_ms, iters, name, ev)
        return wp, None

    def plan(
        self, path: np.ndarray | None = None, start: np.ndarray | None = None, cancelled: Callable[[], bool] | None = None
    ) -> Plan:
        """Solve each waypoint of `path` in turn, warm-started from the last solved one.

        `path` is the object's desired (x, y) per waypoint (default: the scene's);
        `start` the configuration to plan from (default: the initial grasp).
        `cancelled()` is asked between waypoints; when it says True, planning stops
        and the waypoints so far are returned, so a newer goal never waits.
        """
        t0 = time.perf_counter()
        path = self.scene.path_xy() if path is None else np.asarray(path, float)
        theta = self.q_start.copy() if start is None else np.asarray(start, float)
        if theta.shape != (self.robot.nq,) or not np.all(np.isfinite(theta)):
            raise PlanningError(f"the start configuration must be {self.robot.nq} finite numbers, got {theta!r}")
        begin, warm, out = theta.copy(), None, []
        for k, desired in enumerate(path):
            if cancelled is not None and cancelled():
                break
            wp, res = self.solve_waypoint(k, theta, np.asarray(desired, float), warm)
            out.append(wp)
            if wp.solved:
                theta, warm = wp.q, res
        return Plan(begin, tuple(out), (time.perf_counter() - t0) * 1e3)
