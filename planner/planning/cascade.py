"""The solve cascade: which solvers answer a waypoint, in what order, and why each one that failed did.

    sqp → ipopt → ipopt+sqp

SQP over contact modes (planner.nlp.modes) answers first. When its answer does not
verify, IPOPT solves the full NLP; an IPOPT answer that converged but does not verify
(its N_S's smooth mask, or its constraint tolerance, can put a torque a fraction of a
N·m past its limit) is polished: SQP in the contact mode it identifies, from it
(`modes.polish`). The first answer that converges and passes the check with Pinocchio
is taken. With `--solver ipopt`, IPOPT alone.

The path's waypoints and the settle phase's steps both run it; they differ only in
how each solver is called (`attempt`) and what the check asks (`check`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from planner.nlp import Solution, modes
from planner.physics import Evaluation


@dataclass(frozen=True)
class Outcome:
    """What the cascade ended with.

    Attributes:
        solution: the answer taken, or the last attempt's when none verified.
        solver: which solver gave it ("sqp", "ipopt" or "ipopt+sqp").
        evaluation: the check of `solution` with Pinocchio.
        reason: "" when solved; else each attempt's failure, "name: why | name: why".
        ms: in the solvers, all attempts summed.
        iterations: solver iterations, summed likewise.
    """

    solution: Solution
    solver: str
    evaluation: Evaluation
    reason: str
    ms: float
    iterations: int

    @property
    def solved(self) -> bool:
        return not self.reason


def order(solver: str, fallback: bool = True) -> list[str]:
    """The attempts in turn: the planner's solver, then (for SQP, with `fallback`) IPOPT and its polish."""
    return [solver] + (["ipopt", modes.POLISHED] if solver == "sqp" and fallback else [])


def run(
    attempts: list[str],
    attempt: Callable[[str, Solution | None], Solution],
    check: Callable[[Solution], tuple[Evaluation, list[str]]],
) -> Outcome:
    """Each attempt in turn until one converges and its check breaks nothing.

    `attempt(name, previous)` solves with solver `name` (`previous`: the attempt before,
    which the polish starts from); `check(solution)` gives its evaluation and the
    constraints it breaks, in words.
    """
    ms, iterations, reasons, res, ev, name = 0.0, 0, [], None, None, attempts[0]
    for name in attempts:
        if name == modes.POLISHED and not res.success:
            break  # IPOPT found no point to polish
        res = attempt(name, res)
        ms, iterations = ms + res.seconds * 1e3, iterations + max(res.iterations, 0)
        ev, broken = check(res)
        if res.success and not broken:
            return Outcome(res, name, ev, "", ms, iterations)
        why = broken if res.success else [f"{name} did not converge ({res.status})", *broken]
        reasons.append(f"{name}: " + "; ".join(why))
    return Outcome(res, name, ev, " | ".join(reasons), ms, iterations)
