"""Planning a path: one contact-implicit NLP per waypoint, each result checked.

A waypoint's solution is evaluated again with Pinocchio's own kinematics
(planner.physics.check) and every constraint is checked there. Any failure marks the
waypoint failed with its reasons, and the next waypoint starts from the last solved
one: a failed result is never used as a motion.

Each waypoint runs the solve cascade (planner.planning.cascade): SQP over contact
modes first, IPOPT on the full NLP when that answer does not verify.

Two kinds of plan:
- `Planner.plan`: the scene's path, one waypoint NLP each, as the paper does (each
  waypoint may lag its desired point by r_o, and does);
- `Planner.plan_goal`: the supervisor's goal. A straight path to it at the scene's
  waypoint spacing, then the settle phase (planner.planning.settle) until the bar is
  within the scene's goal_tolerance or can get no closer; a plan that ends short names
  the constraints that hold it back (planner.planning.binding).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable

import numpy as np

from planner.errors import PlanningError, StartUnsafe
from planner.nlp import ContactNLP, Options, Solution, modes
from planner.physics import ACTIVE_FORCE, Checker, Evaluation, violations
from planner.planning import cascade
from planner.planning.binding import what_binds
from planner.planning.problems import Problems
from planner.planning.question import Question
from planner.planning.reach import ReachMap, ReachMapBuilder
from planner.planning.results import Binding, Plan, Waypoint, WaypointStatus
from planner.planning.settle import SETTLE_W_OBJECT, settle_phase
from planner.planning.stream import Gap, between, interpolate
from planner.world import World

#: waypoints `Planner.bridged` may insert in one plan
MAX_BRIDGES = 12


def _renumbered(wps: list[Waypoint]) -> tuple[Waypoint, ...]:
    return tuple(w if w.index == i else dataclasses.replace(w, index=i) for i, w in enumerate(wps))


class Planner:
    """Plans waypoints in one world; its NLPs (`problems`) are built once."""

    def __init__(self, world: World, options: Options = Options()):
        self.problems = Problems(world, options)
        self.world, self.options = world, options
        self.robot, self.scene, self.candidates = world.robot, world.scene, self.problems.candidates
        self.q_start = world.q_start

    @property
    def nlp(self) -> ContactNLP:
        """The waypoint NLP in the planner's solver."""
        return self.problems.waypoint

    @property
    def checker(self) -> Checker:
        return self.problems.checker

    def terminal_nlp(self, solver: str) -> ContactNLP:
        """The terminal NLP in `solver` (the settle phase's, the reach map's), built on first need."""
        return self.problems.terminal(solver)

    def _check(self, desired: np.ndarray) -> Callable[[Solution], tuple[Evaluation, list[str]]]:
        def check(res: Solution) -> tuple[Evaluation, list[str]]:
            ev = self.checker.evaluate(res.q, res.gamma, desired)
            return ev, violations(self.robot, self.scene, ev)

        return check

    def solve_waypoint(
        self, index: int, theta: np.ndarray, desired: np.ndarray, warm: Solution | None, fallback: bool = True
    ) -> tuple[Waypoint, Solution | None]:
        """The solve cascade on one waypoint (its IPOPT fallback unless not `fallback`), each answer checked.

        Returns the waypoint and, when it is solved, the solution that warm-starts the next.
        """
        if not np.all(np.isfinite(desired)) or desired.shape != (2,):
            raise PlanningError(f"waypoint {index}: the target must be two finite numbers (x, y), got {desired!r}")
        solver = self.options.solver

        def attempt(name: str, previous: Solution | None) -> Solution:
            problem = self.problems.for_solver("ipopt" if name == "ipopt" else solver)
            if name == "sqp":
                return modes.solve(problem, theta, desired, warm)
            if name == modes.POLISHED:
                return modes.polish(problem, theta, desired, previous)
            # IPOPT starts from the last waypoint's x only when it is the planner's own solver
            return problem.solve(theta, desired, warm.x if warm is not None and name == solver else None)

        outcome = cascade.run(cascade.order(solver, fallback), attempt, self._check(desired))
        return Waypoint.of(index, outcome, desired), outcome.solution if outcome.solved else None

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
        self.problems.reset()  # the same question, the same answer: whatever was solved before
        self._safe_start(theta, None, path[0] if len(path) else self.scene.object_start)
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
        question = Question(self.scene, begin, None, path, self.options).digest()
        return dataclasses.replace(plan, ms=(time.perf_counter() - t0) * 1e3, question=question)

    def plan_goal(
        self,
        goal: np.ndarray,
        start: np.ndarray | None = None,
        cancelled: Callable[[], bool] | None = None,
        reach: ReachMap | ReachMapBuilder | None = None,
        start_gamma: np.ndarray | None = None,
    ) -> Plan:
        """The supervisor's goal (x, y of the bar's centre, m) from `start` (default: the initial grasp).

        A straight path from where the bar is to the goal, at the scene's waypoint
        spacing; a path waypoint SQP cannot solve ends the path there, without the
        IPOPT fallback (at the edge of reach IPOPT is slow and does not answer either),
        and the settle phase takes over from the last solved one.

        The straight path can end in a local minimum the bar cannot settle out of
        (a joint at its limit with the goal behind it). When it ends short and
        `reach` is a reach map built from this start, the map's tree of safe steps
        is the other way: its verified steps to the cell the bar got nearest the goal
        in, then the settle phase from there. The nearer of the two is the plan, so
        a cell the map shows reached is reached. A map still being built is finished
        first: a route from part of a map would make the answer depend on how far the
        map had got when the goal came. `cancelled()` is asked between waypoints.
        """
        t0 = time.perf_counter()
        goal = np.asarray(goal, float)
        if goal.shape != (2,) or not np.all(np.isfinite(goal)):
            raise PlanningError(f"the goal must be two finite numbers (x, y), got {goal!r}")
        theta = self._start(start)
        self.problems.reset()  # the same question, the same answer: whatever was solved before
        gamma0 = None if start_gamma is None else np.asarray(start_gamma, float)
        question = self.question(goal, theta, reach, gamma0)
        here = self._safe_start(theta, gamma0, goal)
        plan = self._toward(theta, goal, self._path(theta, self.scene.path_between(here, goal), cancelled), cancelled)
        if reach is not None and not plan.reached and reach.covers(theta) and not (cancelled is not None and cancelled()):
            if isinstance(reach, ReachMapBuilder):
                reach = reach.build()
            routed = self._toward(theta, goal, self._route(reach.route(goal)), cancelled)
            if routed.feasible and routed.final_error < plan.final_error - 1e-4:
                plan = routed
        plan = dataclasses.replace(plan, start_gamma=gamma0)
        return dataclasses.replace(self.bridged(plan), ms=(time.perf_counter() - t0) * 1e3, question=question)

    def question(
        self,
        goal: np.ndarray,
        start: np.ndarray | None = None,
        reach: ReachMap | ReachMapBuilder | None = None,
        start_gamma: np.ndarray | None = None,
    ) -> str:
        """The digest `plan_goal` gives the plan of these arguments (planner.planning.question), without
        planning: two calls with the same digest get the same plan, so a caller may keep plans by it."""
        theta = self._start(start)
        gamma0 = None if start_gamma is None else np.asarray(start_gamma, float)
        mapped = reach.start if reach is not None and reach.covers(theta) else None
        return Question(self.scene, theta, gamma0, np.asarray(goal, float), self.options, mapped).digest()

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
            return dataclasses.replace(plan, waypoints=kept, binding=(Binding("stream", why, math.nan, ""),), settle_reason=why)
        wps[gap.segment] = dataclasses.replace(wps[gap.segment], status=WaypointStatus.FAILED, reason=why)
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
        apart = np.array([c.phi > modes.TOUCHING for c in before.evaluation.contacts]) if before is not None else loaded
        if before is not None and (loaded & ~was & apart).any():  # the link is still to touch its support
            tries.insert(0, (before.q, before.evaluation.object[:2]))
        for theta, desired in tries:
            res = self.nlp.solve(theta, desired, mode=mode)
            ev = self.checker.evaluate(res.q, res.gamma, desired)
            if res.success and not violations(self.robot, self.scene, ev):
                phase = (after if before is None else before).phase
                outcome = cascade.Outcome(res, self.options.solver, ev, "", res.seconds * 1e3, max(res.iterations, 0))
                return Waypoint.of(0, outcome, desired, phase)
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
            out.append(Waypoint.of(k, cascade.Outcome(res, "sqp", ev, "", res.seconds * 1e3, max(res.iterations, 0)), centre))
            warm = res
        return out, warm, False

    def _toward(self, begin, goal, path, cancelled) -> Plan:
        """The plan of a path phase's waypoints and the settle phase after them."""
        out, warm, stopped = path
        if stopped:
            return Plan(begin, tuple(out), 0.0, goal, self.scene.goal_tolerance, settle_reason="cancelled")
        theta = out[-1].q if out else begin
        done = settle_phase(self.problems, theta, warm, goal, len(out), cancelled)
        plan = Plan(begin, tuple(out + done.waypoints), 0.0, goal, self.scene.goal_tolerance, settle_reason=done.why)
        last = done.last
        if last is None and warm is not None:
            # no settle step verified (at the edge of reach the terminal NLP can be degenerate):
            # what binds is read at the path's last solve instead
            nlp = self.nlp if len(warm.lam_g) == len(self.nlp.lbg) else self.problems.terminal(self.options.solver)
            last = (warm, nlp, out[-2].q if len(out) > 1 else begin, SETTLE_W_OBJECT)
        if plan.feasible and not plan.reached and last is not None:
            plan = dataclasses.replace(plan, binding=tuple(what_binds(self.problems, goal, *last)))
        return plan

    def _safe_start(self, theta: np.ndarray, gamma: np.ndarray | None, desired: np.ndarray) -> np.ndarray:
        """(2,) m, where the bar is at the start; StartUnsafe when the start's ZMP (with `gamma`, N, the
        measured supports, none when None) is outside r_s. No motion from there can be safe: the
        stream leaves the start with its ZMP. The error names the lean at the start that would hold
        it (the waypoint NLP with the bar kept where it is), or that none does.
        """
        gamma = np.zeros(len(self.candidates)) if gamma is None else gamma
        ev = self.checker.evaluate(theta, gamma, np.asarray(desired, float))
        here = ev.object[:2]
        r_s, margin = self.scene.safe_radius, float(np.linalg.norm(ev.zmp - self.scene.zmp_desired))
        if margin <= r_s:
            return here
        held = "with its supports" if np.any(gamma > ACTIVE_FORCE) else "at rest, leaning on nothing"
        said = (
            f"the start is unsafe: {held}, its ZMP is {margin:.4f} m from the centre, outside r_s = {r_s} m "
            f"(the bar {self.scene.object_mass:g} kg): the robot would tip before it moves; "
        )
        wp, _ = self.solve_waypoint(0, theta, here, None)
        lean = wp.evaluation
        if wp.solved:
            on = ", ".join(f"{c.name} {c.gamma:.1f} N" for c in lean.contacts if c.gamma > ACTIVE_FORCE)
            at = float(np.linalg.norm(lean.zmp - self.scene.zmp_desired))
            raise StartUnsafe(said + f"a lean at the start holds it ({on}: the ZMP {at:.4f} m): lean there first, then plan")
        why = wp.reason.split(" | ")[-1].split("; ")[0]  # the last solver's verdict: the rest is its failed rows
        raise StartUnsafe(said + f"no lean at the start holds it ({why}): lighten the bar (the scene's object.mass)")

    def _start(self, start: np.ndarray | None) -> np.ndarray:
        theta = self.q_start.copy() if start is None else np.asarray(start, float)
        if theta.shape != (self.robot.nq,) or not np.all(np.isfinite(theta)):
            raise PlanningError(f"the start configuration must be {self.robot.nq} finite numbers, got {theta!r}")
        return theta
