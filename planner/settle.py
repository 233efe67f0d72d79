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
kept when the check with Pinocchio passes (planner.check, its bound on the goal
e_k) and it gains at least MIN_GAIN or enters the goal tolerance; the settle stops
at AIM, at the first step that does neither, or after MAX_STEPS. The kept errors
therefore decrease strictly, and balance is never traded for them: the ZMP row is
in every step, as in every waypoint.

Measured on 25 goals over the work plane (benchmarks.planner): every goal the
closest-point reference shows reachable is reached, 2-3 settle waypoints each.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner import modes
from planner.check import violations
from planner.nlp import ContactNLP, Options, Solution, Terminal

#: w_o and w_m of a settle step: the bar's distance dominates, the motion only regularises
#: (together with w_f they bias the end point by under 0.7 mm)
W_OBJECT = 1e4
W_MOTION = 1.0
#: the settle goes on below the goal tolerance while a step still gains MIN_GAIN, down to
#: this (m): stopping at 9 mm where 0 was possible would be a 9 mm optimality gap
AIM = 1e-3
#: m: a settle step that gains less ends the settle
MIN_GAIN = 5e-4
MAX_STEPS = 10


@dataclass(frozen=True)
class Settled:
    """The settle phase's waypoints, why it stopped, and its last solve (what binds there).

    Attributes:
        waypoints: the kept settle waypoints, in order.
        errors: m, the bar's distance to the goal before the first and after each kept one.
        why: why it stopped, in words.
        last: (solution, its NLP, its θ_k) of the last step that verified, or None.
    """

    waypoints: list
    errors: list[float]
    why: str
    last: tuple[Solution, ContactNLP, np.ndarray] | None


def terminal_nlp(planner, solver: str) -> ContactNLP:
    """The planner's terminal NLP for a solver, built on first need (and its C derivatives cached)."""
    cache = planner.__dict__.setdefault("_terminal", {})
    if solver not in cache:
        o = planner.options
        options = Options(solver, o.balance, o.torque_limits)
        cache[solver] = ContactNLP(
            planner.robot, planner.scene, planner.candidates, options, terminal=True, grasp=planner.world.grasp
        )
    return cache[solver]


def step(planner, index: int, theta: np.ndarray, warm: Solution | None, goal: np.ndarray, error: float):
    """One settle step from θ_k: SQP over contact modes, then IPOPT, then IPOPT's answer polished; each checked.

    Returns (the Waypoint, solved or failed; the solution and NLP of the last attempt).
    """
    from planner.plan import Phase, Status, Waypoint

    terminal = Terminal(W_OBJECT, W_MOTION, error, planner.scene.waypoint_spacing)
    attempts = [planner.options.solver] + (["ipopt", modes.POLISHED] if planner.options.solver == "sqp" else [])
    total_ms, iters, reasons = 0.0, 0, []
    for name in attempts:
        nlp = terminal_nlp(planner, "ipopt" if name == "ipopt" else planner.options.solver)
        if name == "sqp":
            res = modes.solve(nlp, theta, goal, warm, terminal=terminal, repeat_step=False)
        elif name == modes.POLISHED:
            if not res.success:
                break  # IPOPT found no point to polish
            res = modes.polish(nlp, theta, goal, res, terminal=terminal)
        else:
            x0 = None if warm is None else np.concatenate([np.zeros(nlp.n), warm.x[nlp.n :]])
            res = nlp.solve(theta, goal, x0, terminal=terminal)
        total_ms, iters = total_ms + res.seconds * 1e3, iters + max(res.iterations, 0)
        ev = planner.checker.evaluate(res.q, res.gamma, goal)
        broken = violations(planner.robot, planner.scene, ev, object_tolerance=error)
        if res.success and not broken:
            wp = Waypoint(index, Status.SOLVED, "", res.q, goal, res.gamma, res.slack, total_ms, iters, name, ev, Phase.SETTLE)
            return wp, res, nlp
        why = broken if res.success else [f"{name} did not converge ({res.status})", *broken]
        reasons.append(f"{name}: " + "; ".join(why))
    why = " | ".join(reasons)
    wp = Waypoint(index, Status.FAILED, why, res.q, goal, res.gamma, res.slack, total_ms, iters, name, ev, Phase.SETTLE)
    return wp, res, nlp


def settle(planner, theta, warm: Solution | None, goal: np.ndarray, index: int, cancelled=None) -> Settled:
    """The settle loop from θ_k (the last path waypoint, or the start), its first waypoint numbered `index`."""
    tolerance = planner.scene.goal_tolerance
    error = planner.checker.evaluate(theta, np.zeros(len(planner.candidates)), goal).object_error
    kept, errors, last, why = [], [error], None, f"{MAX_STEPS} settle steps"
    for _ in range(MAX_STEPS):
        if error <= AIM:
            why = "at the goal"
            break
        if cancelled is not None and cancelled():
            why = "cancelled"
            break
        wp, res, nlp = step(planner, index + len(kept), theta, warm, goal, error)
        if not wp.solved:
            why = f"a settle step failed: {wp.reason}"
            break
        last = (res, nlp, theta)
        new = wp.evaluation.object_error
        if not ((new <= tolerance < error) or error - new >= MIN_GAIN):
            why = f"a settle step gains {1e3 * (error - new):.2f} mm, under {1e3 * MIN_GAIN:.1f} mm"
            break
        kept.append(wp)
        theta, warm, error = wp.q, res, new
        errors.append(error)
    return Settled(kept, errors, why, last)
