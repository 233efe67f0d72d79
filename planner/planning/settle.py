"""The settle phase: after the path, on toward the goal, never farther from it, never off balance.

The waypoint NLP (Eq. 6) lets the bar lag its desired point by up to r_o, and its
motion cost makes every solve use the whole lag: a path ends up to r_o short of its
goal. The settle phase goes on from the last waypoint θ_k, whose error is
e_k = ‖p_o(θ_k) − g‖, by the terminal NLP (planner.nlp, `terminal=True`):

    minimise   w_o‖g − p_o‖² + w_m‖δθ‖² + w3 s + w_f ‖γ/F‖²
    subject to every row of the waypoint NLP (grasp, φ ≥ 0, contact on the link,
               complementarity, the ZMP within r_s − margin, the wall, the torque
               and joint limits, |δθ| ≤ STEP_LIMIT), with r_o's row replaced by
               ‖g − p_o‖ ≤ e_k             never farther from the goal
               ‖p_o − p_o(θ_k)‖ ≤ d        the bar moves at most the waypoint spacing

θ_k itself (δθ = 0, with its γ) satisfies every row, ρ's with equality, so each
step has a feasible point, and a solution is never farther from the goal. A step is
kept when the check with Pinocchio passes (planner.physics.check, its bound on the goal
e_k) and it gains at least MIN_STEP_GAIN or enters the goal tolerance. In two stages:
at w_o = SETTLE_W_OBJECT until a step does neither, then at SETTLE_W_FINAL, where the
goal outweighs the bar's level (the scene's w_a) and the motion, until a step does neither
again; it stops there, at AIM, or after MAX_STEPS. The kept errors therefore decrease
strictly, and balance is never traded for them: the ZMP row is in every step, as in
every waypoint.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from planner.nlp import ContactNLP, Solution, Terminal, modes
from planner.physics import Evaluation, violations
from planner.planning import cascade
from planner.planning.problems import Problems
from planner.planning.results import Phase, Waypoint

#: w_o and w_m of a settle step: the bar's distance dominates, the motion only regularises.
#: With w_f they bias the end point by under 0.7 mm on the paper scene; on Valkyrie the bar's
#: level (the scene's w_a) trades against it too: at the goals (±0.05, 0.45) this stage stops
#: 7.75 mm short, the bar's ends 41 mm off level, where 0.86 mm needs them 53 mm off (w_a's
#: cost +1.10 against w_o's −0.59)
SETTLE_W_OBJECT = 1e4
SETTLE_W_MOTION = 1.0
#: w_o of the last stage, from where the first stops gaining: there (±0.05, 0.45) end 0.88 mm
#: short. The whole settle at 1e5 measured worse (SQP from the path's end takes another branch:
#: 11.9 mm at (−0.05, 0.45), where +0.05 got 0.92)
SETTLE_W_FINAL = 1e5
#: the stages' w_o, in order (Options.settle "single": the first alone)
STAGES = (SETTLE_W_OBJECT, SETTLE_W_FINAL)
#: the settle goes on below the goal tolerance while a step still gains MIN_STEP_GAIN, down to
#: this (m): stopping at 9 mm where 0 was possible would be a 9 mm optimality gap
AIM = 1e-3
#: m: a settle step that gains less ends the settle
MIN_STEP_GAIN = 5e-4
MAX_STEPS = 10


@dataclass(frozen=True)
class Settled:
    """The settle phase's waypoints, why it stopped, and its last solve (what binds there).

    Attributes:
        waypoints: the kept settle waypoints, in order.
        errors: m, the bar's distance to the goal before the first and after each kept one.
        why: why it stopped, in words.
        last: (solution, its NLP, its θ_k, its w_o) of the last step that verified, or None.
    """

    waypoints: list[Waypoint]
    errors: list[float]
    why: str
    last: tuple[Solution, ContactNLP, np.ndarray, float] | None


def step(
    problems: Problems,
    index: int,
    theta: np.ndarray,
    warm: Solution | None,
    goal: np.ndarray,
    error: float,
    w_object: float = SETTLE_W_OBJECT,
) -> tuple[Waypoint, Solution, ContactNLP]:
    """One settle step from θ_k at the goal's weight w_object: the solve cascade (planner.planning.cascade) on the
    terminal NLP, each answer checked.

    Returns the Waypoint, solved or failed; the solution and NLP of the last attempt.
    """
    terminal = Terminal(w_object, SETTLE_W_MOTION, error, problems.scene.waypoint_spacing)
    solver = problems.options.solver
    used: list[ContactNLP] = []

    def attempt(name: str, previous: Solution | None) -> Solution:
        nlp = problems.terminal("ipopt" if name == "ipopt" else solver)
        used.append(nlp)
        if name == "sqp":
            return modes.solve(nlp, theta, goal, warm, terminal=terminal, repeat_step=False)
        if name == modes.POLISHED:
            return modes.polish(nlp, theta, goal, previous, terminal=terminal)
        x0 = None if warm is None else np.concatenate([np.zeros(nlp.n), warm.x[nlp.n :]])
        return nlp.solve(theta, goal, x0, terminal=terminal)

    def check(res: Solution) -> tuple[Evaluation, list[str]]:
        ev = problems.checker.evaluate(res.q, res.gamma, goal)
        return ev, violations(problems.robot, problems.scene, ev, object_tolerance=error)

    outcome = cascade.run(cascade.order(solver), attempt, check)
    return Waypoint.of(index, outcome, goal, Phase.SETTLE), outcome.solution, used[-1]


def settle_phase(
    problems: Problems,
    theta: np.ndarray,
    warm: Solution | None,
    goal: np.ndarray,
    index: int,
    cancelled: Callable[[], bool] | None = None,
) -> Settled:
    """The settle loop from θ_k (the last path waypoint, or the start), its first waypoint numbered `index`."""
    tolerance = problems.scene.goal_tolerance
    error = problems.checker.evaluate(theta, np.zeros(len(problems.candidates)), goal).object_error
    kept, errors, last, why = [], [error], None, f"{MAX_STEPS} settle steps"
    stages = list(STAGES if problems.options.settle == "staged" else STAGES[:1])
    stalled = ""  # why the stage before the last stopped
    for _ in range(MAX_STEPS):
        if error <= AIM:
            why = "at the goal"
            break
        if cancelled is not None and cancelled():
            why = "cancelled"
            break
        wp, res, nlp = step(problems, index + len(kept), theta, warm, goal, error, stages[0])
        if not wp.solved:
            why = f"{stalled}a settle step failed: {wp.reason}"
            break
        last = (res, nlp, theta, stages[0])
        new = wp.evaluation.object_error
        if not ((new <= tolerance < error) or error - new >= MIN_STEP_GAIN):
            why = f"a settle step gains {1e3 * (error - new):.2f} mm, under {1e3 * MIN_STEP_GAIN:.1f} mm (w_o {stages[0]:.0e})"
            if len(stages) > 1:
                stages.pop(0)  # the last stage: the goal outweighs the bar's level
                stalled = f"{why}; then "
                continue
            break
        kept.append(wp)
        theta, warm, error = wp.q, res, new
        errors.append(error)
    return Settled(kept, errors, why, last)
