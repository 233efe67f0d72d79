"""What a plan is: its waypoints, each solved or failed and checked, and how near its goal it ends."""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from planner.physics import Evaluation
from planner.planning.cascade import Outcome


class WaypointStatus(enum.StrEnum):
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


@dataclass(frozen=True, kw_only=True)
class Waypoint:
    """One planned waypoint, checked (built by keyword, or `Waypoint.of` a solve cascade's outcome).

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
    status: WaypointStatus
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

    @classmethod
    def of(cls, index: int, outcome: Outcome, desired: np.ndarray, phase: Phase = Phase.PATH) -> Waypoint:
        """The waypoint a solve cascade ended with: solved, or failed with its reasons."""
        res = outcome.solution
        return cls(
            index=index,
            status=WaypointStatus.SOLVED if outcome.solved else WaypointStatus.FAILED,
            reason=outcome.reason,
            q=res.q,
            desired=desired,
            gamma=res.gamma,
            slack=res.slack,
            solve_ms=outcome.ms,
            iterations=outcome.iterations,
            solver=outcome.solver,
            evaluation=outcome.evaluation,
            phase=phase,
        )

    @property
    def solved(self) -> bool:
        return self.status == WaypointStatus.SOLVED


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
        settle_reason: why the settle phase stopped, in words ("" without one).
        start_gamma: (k,) N, the support at the start, as measured (None: none).
        question: the SHA-256 of the question it answers (planner.planning.question): the same
            digest, the same plan, bit for bit.
    """

    start: np.ndarray
    waypoints: tuple[Waypoint, ...]
    ms: float
    goal: np.ndarray | None = None
    tolerance: float = 0.0
    binding: tuple[Binding, ...] = ()
    settle_reason: str = ""
    start_gamma: np.ndarray | None = None
    question: str = ""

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
