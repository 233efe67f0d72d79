"""Planning a path: one contact-implicit NLP per waypoint, each result checked.

A waypoint's solution is evaluated again with Pinocchio's own kinematics
(planner.check) and every constraint is checked there. Any failure marks the
waypoint failed with its reasons, and the next waypoint starts from the last solved
one: a failed result is never used as a motion.

With `--solver sqp` the answer comes from SQP over contact modes (planner.modes);
IPOPT on the full NLP is the safety net when that answer does not verify.

Two kinds of plan:
- `Planner.plan`: the scene's path, one waypoint NLP each, as the paper does (each
  waypoint may lag its desired point by r_o, and does);
- `Planner.plan_goal`: the supervisor's goal. A straight path to it at the scene's
  waypoint spacing, then the settle phase (planner.settle) until the bar is within
  the scene's goal_tolerance or can get no closer; a plan that ends short names the
  constraints that hold it back (planner.binding).
"""

from __future__ import annotations

import dataclasses
import enum
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from planner import modes
from planner.check import Checker, Evaluation, Gap, between, violations
from planner.contact import ACTIVE_FORCE
from planner.errors import PlanningError
from planner.modes import TOUCHING
from planner.nlp import ContactNLP, Options, Solution
from planner.trajectory import interpolate
from planner.world import World

if TYPE_CHECKING:
    from planner.reach import Map


class Status(enum.StrEnum):
    SOLVED = "solved"
    FAILED = "failed"


class Phase(enum.StrEnum):
    """A waypoint of the path to the goal, or of the settle phase after it."""

    PATH = "path"
    SETTLE = "settle"


@dataclass(frozen=True)
class Binding:
    """A constraint that holds the bar back at its closest point.

    Attributes:
        rule: the NLP's row or bound ("joint left_elbow", "phi left_arm/left_port.right_edge"), or "reach".
        words: what it is, in words.
        gain: m, how much closer the bar would get per `unit` of relaxing it (first order, from its multiplier).
        unit: of the relaxation, e.g. "0.1 rad", "1 cm".
    """

    rule: str
    words: str
    gain: float
    unit: str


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
        solver: "sqp", "ipopt" or "ipopt+sqp" (IPOPT's answer polished by SQP in its mode): which answered (or failed last).
        evaluation: the check of (q, γ) with Pinocchio.
        phase: of the path, or of the settle after it.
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
    phase: Phase = Phase.PATH

    @property
    def solved(self) -> bool:
        return self.status == Status.SOLVED


@dataclass(frozen=True)
class Plan:
    """A planned path from a start configuration, and how near its goal it ends.

    Attributes:
        start: (n,) rad, the configuration planned from.
        waypoints: in order; a failed one keeps its place (`feasible` is then False).
        ms: wall time of the whole plan, in ms.
        goal: (2,) m, the supervisor's target for the bar's centre; the path's last
            desired point for the scene's path.
        tolerance: m, the scene's goal_tolerance: within it the goal is reached.
        binding: what holds the bar back when it ends short (plan_goal only).
        settle: why the settle phase stopped, in words ("" without one).
        start_gamma: (k,) N, the support at the start, as measured (None: none).
    """

    start: np.ndarray
    waypoints: tuple[Waypoint, ...]
    ms: float
    goal: np.ndarray | None = None
    tolerance: float = 0.0
    binding: tuple[Binding, ...] = ()
    settle: str = ""
    start_gamma: np.ndarray | None = None

    @property
    def points(self) -> tuple[np.ndarray, np.ndarray]:
        """((P, n) rad, (P, k) N): q and γ at the points the stream interpolates between, the start
        (in the support measured there) and then each waypoint."""
        k = len(self.waypoints[0].gamma)
        g0 = np.zeros(k) if self.start_gamma is None else self.start_gamma
        return np.array([self.start, *(w.q for w in self.waypoints)]), np.array([g0, *(w.gamma for w in self.waypoints)])

    @property
    def feasible(self) -> bool:
        """Every waypoint solved (and there is at least one): safe to execute, whether it reaches its goal or not."""
        return bool(self.waypoints) and all(w.solved for w in self.waypoints)

    @property
    def closest(self) -> np.ndarray:
        """(2,) m, where the bar's centre ends: the last solved waypoint's."""
        solved = [w for w in self.waypoints if w.solved]
        return solved[-1].evaluation.object[:2] if solved else np.full(2, math.nan)

    @property
    def final_error(self) -> float:
        """m, from where the bar ends to the goal at the working height (the arm plane's, or the scene's)."""
        solved = [w for w in self.waypoints if w.solved]
        if self.goal is None or not solved:
            return math.nan
        ev = solved[-1].evaluation
        return float(np.linalg.norm(np.array([*self.goal, ev.object_desired[2]]) - ev.object))

    @property
    def reached(self) -> bool:
        """The bar ends within the goal tolerance."""
        return self.final_error <= self.tolerance

    @property
    def reason(self) -> str:
        """Why the plan is not feasible, per failed waypoint; "" when it is."""
        if not self.waypoints:
            return "no waypoint was planned"
        return "; ".join(f"waypoint {w.index}: {w.reason}" for w in self.waypoints if not w.solved)

    @property
    def shortfall(self) -> str:
        """Why a feasible plan ends short of its goal, in words; "" when it reaches it."""
        if self.goal is None or self.reached or not self.feasible:
            return ""
        # + 0.0 after rounding: a centre at -0.0001 is "0.000", not "-0.000"
        (x, y), why = np.round(self.closest, 3) + 0.0, "; ".join(b.words for b in self.binding) or "no constraint named"
        return f"the bar ends {100 * self.final_error:.1f} cm from the goal, at ({x:.3f}, {y:.3f}): {why}"


#: waypoints `Planner.bridged` may insert in one plan
MAX_BRIDGES = 12


def _renumbered(wps: list[Waypoint]) -> tuple[Waypoint, ...]:
    return tuple(w if w.index == i else dataclasses.replace(w, index=i) for i, w in enumerate(wps))


class Planner:
    """Plans waypoints in one world; holds the NLPs so they are built once."""

    def __init__(self, world: World, options: Options = Options()):
        self.world, self.options = world, options
        self.robot, self.scene, self.candidates = world.robot, world.scene, list(world.candidates)
        self.q_start = world.q_start
        self.nlp = ContactNLP(self.robot, self.scene, self.candidates, options, grasp=world.grasp)
        self.checker = Checker(self.robot, self.scene, self.candidates, grasp=world.grasp)
        self._fallback = None

    def fallback(self) -> ContactNLP:
        if self._fallback is None:
            opts = Options(solver="ipopt", balance=self.options.balance, torque_limits=self.options.torque_limits)
            self._fallback = ContactNLP(self.robot, self.scene, self.candidates, opts, grasp=self.world.grasp)
        return self._fallback

    def solve_waypoint(
        self, index: int, theta: np.ndarray, desired: np.ndarray, warm: Solution | None, fallback: bool = True
    ) -> tuple[Waypoint, Solution | None]:
        """Solve, check, and fall back to IPOPT (unless not `fallback`) when the first solver's answer does not hold.

        An IPOPT answer that converged but does not verify (its N_S's smooth mask, or its
        constraint tolerance, puts a torque a fraction of a N·m past its limit) is
        polished: SQP in the contact mode it identifies, from it (planner.modes.polish).

        Returns the waypoint and, when it is solved, the solution that warm-starts the next.
        """
        if not np.all(np.isfinite(desired)) or desired.shape != (2,):
            raise PlanningError(f"waypoint {index}: the target must be two finite numbers (x, y), got {desired!r}")
        attempts = [self.options.solver] + (["ipopt", modes.POLISHED] if self.options.solver == "sqp" and fallback else [])
        total_ms, iters, reasons = 0.0, 0, []
        for name in attempts:
            # the fallback NLP is built on first need: building it costs ~30 SQP solves
            problem = self.nlp if name != "ipopt" or self.options.solver == "ipopt" else self.fallback()
            if name == "sqp":
                res = modes.solve(problem, theta, desired, warm)
            elif name == modes.POLISHED:
                if not res.success:
                    break  # IPOPT found no point to polish
                res = modes.polish(problem, theta, desired, res)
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
        theta = self._start(start)
        begin, warm, out = theta.copy(), None, []
        for k, desired in enumerate(path):
            if cancelled is not None and cancelled():
                break
            wp, res = self.solve_waypoint(k, theta, np.asarray(desired, float), warm)
            out.append(wp)
            if wp.solved:
                theta, warm = wp.q, res
        plan = Plan(begin, tuple(out), 0.0, goal=path[-1] if len(path) else None, tolerance=self.scene.goal_tolerance)
        plan = self.bridged(plan, truncate=False)
        return dataclasses.replace(plan, ms=(time.perf_counter() - t0) * 1e3)

    def plan_goal(
        self,
        goal: np.ndarray,
        start: np.ndarray | None = None,
        cancelled: Callable[[], bool] | None = None,
        reach: Map | None = None,
        start_gamma: np.ndarray | None = None,
    ) -> Plan:
        """The supervisor's goal (x, y of the bar's centre, m) from `start` (default: the initial grasp).

        A straight path from where the bar is to the goal, at the scene's waypoint
        spacing; a path waypoint SQP cannot solve ends the path there, without the
        IPOPT fallback (at the edge of reach it took 0.1-0.6 s and never answered),
        and the settle phase takes over from the last solved one.

        The straight path can end in a local minimum the bar cannot settle out of
        (a joint at its limit with the goal behind it). When it ends short and
        `reach` is a reach map built from this start, the map's tree of safe steps
        is the other way: its verified steps to the cell the bar got nearest the goal
        in, then the settle phase from there. The nearer of the two is the plan, so
        a cell the map shows reached is reached. `cancelled()` is asked between waypoints.
        """
        t0 = time.perf_counter()
        goal = np.asarray(goal, float)
        if goal.shape != (2,) or not np.all(np.isfinite(goal)):
            raise PlanningError(f"the goal must be two finite numbers (x, y), got {goal!r}")
        theta = self._start(start)
        here = self.checker.evaluate(theta, np.zeros(len(self.candidates)), goal).object[:2]
        plan = self._toward(theta, goal, self._path(theta, self.scene.path_between(here, goal), cancelled), cancelled)
        if reach is not None and not plan.reached and reach.covers(theta) and not (cancelled is not None and cancelled()):
            routed = self._toward(theta, goal, self._route(reach.route(goal)), cancelled)
            if routed.feasible and routed.final_error < plan.final_error - 1e-4:
                plan = routed
        plan = dataclasses.replace(plan, start_gamma=None if start_gamma is None else np.asarray(start_gamma, float))
        return dataclasses.replace(self.bridged(plan), ms=(time.perf_counter() - t0) * 1e3)

    def bridged(self, plan: Plan, truncate: bool = True) -> Plan:
        """The plan with its segments' gaps bridged: nowhere between its waypoints does the ZMP leave r_s.

        The waypoints are checked; the stream between them is not, and a support carries
        nothing while its link is off its edge or rim (`between`). Each gap gets a waypoint
        (`_bridge`): where a support engages, one before it with the bar where it was and the
        arm already on the support (make contact, then move); where the supports are the same
        at both ends (a forearm that leaves its rim mid-way), one where the stream fails. A gap
        that remains ends a goal's plan before it (`truncate`: short, the gap named) or fails
        the waypoint after it.
        """
        first = 0
        for inserted_so_far in range(MAX_BRIDGES + 1):
            if not plan.feasible:
                return plan
            gap = between(self.checker, *plan.points, self.scene.safe_radius, first=first)
            if gap is None:
                return plan
            inserted = self._bridge(plan, gap) if inserted_so_far < MAX_BRIDGES else None
            if inserted is None:
                break
            wps = list(plan.waypoints)
            wps.insert(gap.segment, inserted)
            plan = dataclasses.replace(plan, waypoints=_renumbered(wps))
            first = gap.segment  # the segments before it are unchanged
        why = gap.words(self.scene.safe_radius)
        wps = list(plan.waypoints)
        if truncate and gap.segment > 0:
            kept = tuple(wps[: gap.segment])
            return dataclasses.replace(plan, waypoints=kept, binding=(Binding("stream", why, math.nan, ""),), settle=why)
        wps[gap.segment] = dataclasses.replace(wps[gap.segment], status=Status.FAILED, reason=why)
        return dataclasses.replace(plan, waypoints=tuple(wps))

    def _bridge(self, plan: Plan, gap: Gap) -> Waypoint | None:
        """The waypoint inserted before the end of `gap`'s segment (see `bridged`); None if none verifies.

        Where a support engages: first the bar where it was, the arm on the support (make
        contact, then move); else, or when that does not verify, the segment split where
        the stream fails, from the configuration it has there, every support of either end engaged.
        """
        after = plan.waypoints[gap.segment]
        before = plan.waypoints[gap.segment - 1] if gap.segment > 0 else None
        qs, gs = plan.points
        was = gs[gap.segment] > ACTIVE_FORCE
        loaded = after.gamma > ACTIVE_FORCE
        mode = tuple(bool(b) for b in loaded | was)
        if not any(mode):  # no support on either side: the gap is the motion's own
            return None
        split = interpolate(qs, gap.phase)
        tries = [(split, self.checker.evaluate(split, interpolate(gs, gap.phase), after.desired).object[:2])]
        apart = np.array([c.phi > TOUCHING for c in before.evaluation.contacts]) if before is not None else loaded
        if before is not None and (loaded & ~was & apart).any():  # the link is still to touch its support
            tries.insert(0, (before.q, before.evaluation.object[:2]))
        for theta, desired in tries:
            res = self.nlp.solve(theta, desired, mode=mode)
            ev = self.checker.evaluate(res.q, res.gamma, desired)
            if res.success and not violations(self.robot, self.scene, ev):
                ms, phase = res.seconds * 1e3, (after if before is None else before).phase
                solver = self.options.solver
                return Waypoint(0, Status.SOLVED, "", res.q, desired, res.gamma, res.slack, ms, res.iterations, solver, ev, phase)
        return None

    def _path(self, theta, path, cancelled) -> tuple[list[Waypoint], Solution | None, bool]:
        """The path phase: (its solved waypoints, the last solution, whether it was cancelled)."""
        out, warm = [], None
        for k, desired in enumerate(path):
            if cancelled is not None and cancelled():
                return out, warm, True
            wp, res = self.solve_waypoint(k, theta, desired, warm, fallback=False)
            if not wp.solved:
                break
            out.append(wp)
            theta, warm = wp.q, res
        return out, warm, False

    def _route(self, steps: list[tuple[np.ndarray, Solution]]) -> tuple[list[Waypoint], Solution | None, bool]:
        """A reach map's route as path waypoints: each step is checked again here, and the route ends at the first that fails."""
        out, warm = [], None
        for k, (centre, res) in enumerate(steps):
            ev = self.checker.evaluate(res.q, res.gamma, centre)
            if violations(self.robot, self.scene, ev):
                break
            ms = res.seconds * 1e3
            out.append(Waypoint(k, Status.SOLVED, "", res.q, centre, res.gamma, res.slack, ms, res.iterations, "sqp", ev))
            warm = res
        return out, warm, False

    def _toward(self, begin, goal, path, cancelled) -> Plan:
        """The plan of a path phase's waypoints and the settle phase after them."""
        from planner import binding, settle

        out, warm, stopped = path
        if stopped:
            return Plan(begin, tuple(out), 0.0, goal, self.scene.goal_tolerance, settle="cancelled")
        theta = out[-1].q if out else begin
        done = settle.settle(self, theta, warm, goal, len(out), cancelled)
        plan = Plan(begin, tuple(out + done.waypoints), 0.0, goal, self.scene.goal_tolerance, settle=done.why)
        last = done.last
        if last is None and warm is not None:
            # no settle step verified (at the edge of reach the terminal NLP can be degenerate):
            # what binds is read at the path's last solve instead
            nlp = self.nlp if len(warm.lam_g) == len(self.nlp.lbg) else settle.terminal_nlp(self, self.options.solver)
            last = (warm, nlp, out[-2].q if len(out) > 1 else begin)
        if plan.feasible and not plan.reached and last is not None:
            plan = dataclasses.replace(plan, binding=tuple(binding.binding(self, goal, *last)))
        return plan

    def _start(self, start: np.ndarray | None) -> np.ndarray:
        theta = self.q_start.copy() if start is None else np.asarray(start, float)
        if theta.shape != (self.robot.nq,) or not np.all(np.isfinite(theta)):
            raise PlanningError(f"the start configuration must be {self.robot.nq} finite numbers, got {theta!r}")
        return theta
