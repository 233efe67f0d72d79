"""The waypoint NLP's variable and parameter vectors, and the result of one solve.

The flat vectors are sliced here and nowhere else (`Layout` for x, `Params` for p); a
solve comes back as a `Solution`, with the physical values already unscaled.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.errors import PlanningError

#: s = SLACK_SCALE · s̃: the slack in N·m, O(1) for the solver at the paper's w3 = 1e6
SLACK_SCALE = 1e-3

#: one bool per candidate: True pins it touching (φ = 0), False unloaded (γ = 0)
ContactMode = tuple[bool, ...]


@dataclass(frozen=True)
class Layout:
    """x = [δθ (n, rad), γ̃ (k), ψ (extra, rad), s̃ (1)], scaled so that each is O(1).

    γ = force_scale · γ̃ in N, with force_scale = m_o g (the bar's weight), and
    s = SLACK_SCALE · s̃ in N·m. ψ are the candidates' own variables: a round port's
    rim angle per forearm (planner.physics.rim); the paper's edges have none.
    """

    n: int  # joints
    k: int  # contact candidates
    force_scale: float  # N
    extra: int = 0  # the candidates' own variables

    @property
    def size(self) -> int:
        return self.n + self.k + self.extra + 1

    @property
    def own(self) -> slice:
        """The candidates' own variables (ψ)."""
        return slice(self.n + self.k, self.n + self.k + self.extra)

    @property
    def dtheta(self) -> slice:
        return slice(0, self.n)

    @property
    def gamma(self) -> slice:
        return slice(self.n, self.n + self.k)

    @property
    def slack(self) -> int:
        return self.n + self.k + self.extra

    def zeros(self) -> np.ndarray:
        return np.zeros(self.size)

    def q(self, x: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """q = θ_k + δθ (rad)."""
        return np.asarray(theta, dtype=float) + x[self.dtheta]

    def forces(self, x: np.ndarray) -> np.ndarray:
        """γ in N, one per candidate."""
        return self.force_scale * x[self.gamma]

    def slack_value(self, x: np.ndarray) -> float:
        """s in N·m."""
        return SLACK_SCALE * float(x[self.slack])

    def without_slack(self, x: np.ndarray) -> np.ndarray:
        """x with s̃ = 0: a warm start for a mode-fixed solve, where s is pinned at 0."""
        out = np.array(x, dtype=float)
        out[self.slack] = 0.0
        return out


@dataclass(frozen=True)
class Params:
    """p = [θ_k (n, rad), p_o^d (2, m), w3, m (k), μ, the grasp's reference (r)] (+ [w_o, w_m, ρ, d], terminal).

    m is the contact mode's mask (1: active) and μ = 1 when a mode is given; without one
    (the full NLP) μ = 0 and N_S takes the smooth mask. The reference is the hold the grasp
    rows keep (planner.model.Grasp.reference). The terminal NLP's tail: its weights w_o
    (m⁻²) and w_m (rad⁻²), the radius ρ (m) it stays within and the bar's step d (m).
    """

    n: int  # joints
    k: int  # contact candidates
    reference: int  # the grasp reference's length
    terminal: bool = False

    @property
    def size(self) -> int:
        return self.n + 2 + 1 + self.k + 1 + self.reference + (4 if self.terminal else 0)

    @property
    def theta(self) -> slice:
        return slice(0, self.n)

    @property
    def desired(self) -> slice:
        return slice(self.n, self.n + 2)

    @property
    def w_slack(self) -> int:
        return self.n + 2

    @property
    def mask(self) -> slice:
        return slice(self.n + 3, self.n + 3 + self.k)

    @property
    def fixed(self) -> int:
        return self.n + 3 + self.k

    @property
    def grasp(self) -> slice:
        return slice(self.n + 4 + self.k, self.n + 4 + self.k + self.reference)

    @property
    def tail(self) -> slice:
        """[w_o, w_m, ρ, d]: the terminal NLP's own (empty for a waypoint NLP)."""
        start = self.n + 4 + self.k + self.reference
        return slice(start, start + (4 if self.terminal else 0))

    def pack(self, theta, desired, w_slack: float, mask, fixed: float, reference, tail=()) -> np.ndarray:
        """The flat p, in the order above."""
        out = np.concatenate([theta, desired, [w_slack], mask, [fixed], reference, tail]).astype(float)
        if len(out) != self.size:
            raise PlanningError(f"p has {len(out)} entries where its layout has {self.size}: a parameter of the wrong length")
        return out


@dataclass(frozen=True)
class Solution:
    """One solve of a waypoint's NLP, as qpsolvers' Solution: the primal, the duals and the verdict.

    Attributes:
        x: the flat variable vector (see Layout).
        q: (n,) rad, the configuration θ_k + δθ.
        gamma: (k,) N, the support force magnitude per candidate, ≥ 0; it pushes the
            link away from its edge (Eq. 8).
        slack: N·m, the complementarity slack s ≥ γᵀφ.
        g: the constraint rows' values at x.
        lam_x, lam_g: casadi's multipliers of the variable bounds and of the rows
            (λ > 0: the upper bound holds, λ < 0: the lower one).
        success: the solver's own verdict (the planner re-checks it with Pinocchio).
        status: the solver's return status, in its words.
        iterations: solver iterations, summed over the solves that made this one.
        seconds: solver time, summed likewise.
        mode: the contact mode it was solved in; None for the full NLP.
        stationary: False for a mode's solution kept though the switch rule asked for a
            mode already tried (planner.nlp.modes): feasible and locally optimal for its
            mode, not strongly stationary for the complementarity problem.
    """

    x: np.ndarray
    q: np.ndarray
    gamma: np.ndarray
    slack: float
    g: np.ndarray
    lam_x: np.ndarray
    lam_g: np.ndarray
    success: bool
    status: str
    iterations: int
    seconds: float
    mode: ContactMode | None = None
    stationary: bool = True
