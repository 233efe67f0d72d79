"""Contact modes: which candidates may carry force, found by SQP on mode-fixed NLPs.

The complementarity of Eq. 5 makes each waypoint's NLP (Eq. 6) combinatorial: a
candidate either touches (φ = 0, γ ≥ 0) or carries nothing (γ = 0, φ ≥ 0). Fixing
that choice, a *mode*, leaves a smooth NLP with regular constraints
(`ContactNLP.solve(mode=...)`), which SQP solves in a few iterations.

A mode's solution also solves the complementarity problem (it is strongly
stationary) when no candidate at γ = φ = 0 would lower the cost by switching
branch. With casadi's signs (λ > 0: the upper bound holds):
- active, unloaded, and λ_φ > 0 on its φ = 0 row: the link wants to leave, so the
  candidate is released;
- inactive, touching, and λ_γ > 0 on its γ = 0 bound: force would help, so the
  candidate is engaged.
The search starts from the candidates loaded at the last waypoint plus those
touching now, and follows these switches. Three rules, for Valkyrie's round rims,
where a forearm drifts off its rim between waypoints (so "touching" is empty) and
the first contact must be found from nothing:
1. The queue covers every mode: the first guesses, then every candidate active (the
   switch rule releases those that want to leave), then the rest, fewest active
   first. With only the first guesses, a waypoint whose no-contact mode is
   infeasible has nothing left to try, and falls to IPOPT, far slower.
2. All-active goes first when a row that a support force relaxes (the ZMP circle, a
   torque limit) was active at the last waypoint and nothing was loaded: contact is
   then likely needed now, and the modes without it would fail first.
3. A solved mode whose switch leads back to a mode already tried is kept (flagged
   `stationary=False`): it is a feasible, locally optimal solution of its mode, only
   not strongly stationary; a both-active solution whose release fails would
   otherwise be thrown away, and the waypoint fail.
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np

from planner.nlp.problem import TOL_DUAL, ContactMode, ContactNLP, Solution, Terminal
from planner.physics import ACTIVE_FORCE

#: a candidate this close to its edge (m) counts as touching
TOUCHING = 1e-6
#: mode-fixed solves per waypoint before giving up to the fallback
MAX_MODES = 4
#: the solver name of an IPOPT answer polished by SQP in its mode (`polish`)
POLISHED = "ipopt+sqp"


def first_modes(phi: np.ndarray, gamma_prev: np.ndarray) -> list[ContactMode]:
    """Loaded-or-touching first (contact is kept when it may be needed), then loaded only.

    `phi` and `gamma_prev` are φ(θ_k) and the forces of the last solved waypoint.
    """
    loaded = gamma_prev > ACTIVE_FORCE
    return [tuple(bool(b) for b in loaded | (phi < TOUCHING)), tuple(bool(b) for b in loaded)]


def order(nlp: ContactNLP, phi: np.ndarray, gamma_prev: np.ndarray, warm: Solution | None) -> list[ContactMode]:
    """The modes to try, in order (rules 1 and 2 of the module docstring)."""
    k = len(gamma_prev)
    everything = (True,) * k
    queue = first_modes(phi, gamma_prev)
    if warm is not None and not np.any(gamma_prev > ACTIVE_FORCE) and _relaxable_active(nlp, warm):
        queue = [everything, *queue]
    rest = sorted(itertools.product((False, True), repeat=k), key=sum)
    return [*queue, everything, *(m for m in rest if m != everything)]


def _relaxable_active(nlp: ContactNLP, warm: Solution) -> bool:
    """Whether the ZMP row or a torque row held at the warm start (a nonzero multiplier).

    The rows before the bar's are the same in the waypoint and the terminal NLP
    (planner.nlp), so a warm start from either names them by the same index.
    """
    rows = nlp.relaxable_rows
    return bool(rows.size) and len(warm.lam_g) > rows.max() and bool(np.any(np.abs(warm.lam_g[rows]) > TOL_DUAL))


def switched(nlp: ContactNLP, mode: ContactMode, res: Solution) -> ContactMode | None:
    """The mode the multiplier signs ask for, or None when `res` is strongly stationary."""
    phi = res.g[nlp.phi_rows]
    lam_phi = res.lam_g[nlp.phi_rows]
    lam_gamma = res.lam_x[nlp.layout.gamma]
    new = list(mode)
    for k, active in enumerate(mode):
        if active and res.gamma[k] <= ACTIVE_FORCE and lam_phi[k] > TOL_DUAL:
            new[k] = False
        elif not active and phi[k] < TOUCHING and lam_gamma[k] > TOL_DUAL:
            new[k] = True
    return None if tuple(new) == mode else tuple(new)


def solve(
    nlp: ContactNLP,
    theta: np.ndarray,
    p_des: np.ndarray,
    warm: Solution | None,
    terminal: Terminal | None = None,
    repeat_step: bool = True,
) -> Solution:
    """SQP over contact modes, warm-started from the last solved waypoint.

    `warm` is that waypoint's solution, with θ_k its q. The start repeats the last
    step δθ (the path's waypoints are evenly spaced), or stays where the robot is
    (`repeat_step=False`: a settle step), with the last forces. Returns the first
    strongly stationary mode solution, or the last attempt (success False, mode
    None) when none is found within MAX_MODES solves; iterations and seconds are
    summed over every solve. A terminal NLP takes its `terminal` parameters.
    """
    lay = nlp.layout
    if warm is None:
        x0 = nlp.start_x(theta)
        phi = nlp.phi(x0, theta)
    else:
        x0 = lay.without_slack(warm.x)
        if not repeat_step:
            x0[lay.dtheta] = 0.0
        phi = warm.g[nlp.phi_rows]  # the last solution's q is θ_k, so its rows hold φ(θ_k)
    queue, tried = order(nlp, phi, lay.forces(x0), warm), set()
    seconds, iterations, res, kept = 0.0, 0, None, None
    while queue and len(tried) < MAX_MODES:
        mode = queue.pop(0)
        if mode in tried:
            continue
        tried.add(mode)
        res = nlp.solve(theta, p_des, x0, mode=mode, terminal=terminal)
        seconds += res.seconds
        iterations += max(res.iterations, 0)
        if not res.success:
            continue
        nxt = switched(nlp, mode, res)
        if nxt is None:
            return dataclasses.replace(res, seconds=seconds, iterations=iterations)
        kept = kept or res
        if nxt in tried:  # rule 3: the switch leads back; the feasible solution stands
            break
        queue.insert(0, nxt)
    if kept is not None:
        return dataclasses.replace(kept, seconds=seconds, iterations=iterations, stationary=False)
    return dataclasses.replace(res, success=False, seconds=seconds, iterations=iterations, mode=None)


def polish(nlp: ContactNLP, theta: np.ndarray, p_des: np.ndarray, res: Solution, terminal: Terminal | None = None) -> Solution:
    """SQP in the contact mode a full-NLP answer (IPOPT's) identifies, started from that answer.

    IPOPT solves the MPCC without a mode, to its own tolerances and, for spatial arms,
    with the smooth support mask in N_S; at a torque limit its answer can fail the
    check by a fraction of a N·m. The mode (γ > ACTIVE_FORCE: active) and the point it
    found are what SQP needs to land on the mode's exact solution in a few iterations.
    """
    mode = tuple(bool(g > ACTIVE_FORCE) for g in res.gamma)
    out = nlp.solve(theta, p_des, nlp.layout.without_slack(res.x), mode=mode, terminal=terminal)
    stationary = out.success and switched(nlp, mode, out) is None
    return dataclasses.replace(
        out, seconds=res.seconds + out.seconds, iterations=res.iterations + out.iterations, stationary=stationary
    )
