"""The closest point: the best any motion could do, as a reference for the planner's plans.

    min ‖g − p_o(q)‖  over every configuration and support that passes every check

with no r_o and no trust region: the terminal NLP (planner.nlp) with its radius and
step unbounded, solved by IPOPT from several starts, on the full NLP and in each of
the 2^k contact modes (a forearm tilted far enough touches both edges of its port,
so none is left out). The best answer that passes the check is kept.

It is a static bound: no plan can end nearer, but it does not show that a safe motion
from the start gets there. It is slow (seconds a goal) and only the benchmark uses it.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from planner.nlp import Terminal
from planner.physics import violations
from planner.planning.problems import Problems

#: w_o and w_m of the reference: the distance alone, the motion only as regularisation. Ten
#: times the settle's w_o and a thousandth of its w_m (SETTLE_W_OBJECT, SETTLE_W_MOTION): a
#: settle step keeps its motion small to stay near its linearisation; a bound does not move,
#: and must not be biased by the motion it would take
CLOSEST_W_OBJECT = 1e5
CLOSEST_W_MOTION = 1e-3
UNBOUNDED = 100.0  # m: ρ and d, so that neither binds


@dataclass(frozen=True)
class Closest:
    """The closest point found.

    Attributes:
        error: m, its distance to the goal (nan when no start gave a checked answer).
        xy: (2,) m, where the bar's centre is there.
        q: (n,) rad, or None.
        tried, verified: solves run, and those whose answer passed the check.
    """

    error: float
    xy: np.ndarray
    q: np.ndarray | None
    tried: int
    verified: int


def closest_point(problems: Problems, goal: np.ndarray, starts: list[np.ndarray]) -> Closest:
    nlp = problems.terminal("ipopt")
    terminal = Terminal(CLOSEST_W_OBJECT, CLOSEST_W_MOTION, UNBOUNDED, UNBOUNDED)
    modes = [None, *itertools.product((False, True), repeat=len(problems.candidates))]
    best, tried, verified = None, 0, 0
    for theta in starts:
        for mode in modes:
            tried += 1
            res = nlp.solve(theta, goal, mode=mode, terminal=terminal, step_limit=math.inf)
            if not res.success:
                continue
            ev = problems.checker.evaluate(res.q, res.gamma, goal)
            if violations(problems.robot, problems.scene, ev, object_tolerance=UNBOUNDED):
                continue
            verified += 1
            if best is None or ev.object_error < best.error:
                best = Closest(ev.object_error, ev.object[:2], res.q, 0, 0)
    if best is None:
        return Closest(math.nan, np.full(2, math.nan), None, tried, verified)
    return Closest(best.error, best.xy, best.q, tried, verified)
