"""The streamed torque holds the plan: a frictionless equilibrium, recomputed without the planner.

For every solved waypoint of the scene's path and of 10 wide goals, on the paper scene and on
Valkyrie, the torque the product streams, τ = Controller(q, γ), must be a static equilibrium
of the arms with frictionless supports and the held bar:

    min over γ' ≥ 0, z of ‖τ − τ_g − J_nᵀ γ' − J_hᵀ (W⁺ h_o + N z)‖₂ ≤ 0.01 N·m,   |γ' − γ| ≤ 0.5 N,

with every term (the model, the contacts, their normals, the Jacobians, the grasp map) rebuilt
by tests.independent_statics from the URDF and the scene's TOML, none by the planner. The
product gives only what is under test: the plan's (q, γ), and τ.

Two self-checks show the checker is neither wrong nor vacuous: an equilibrium it builds itself
at the plan's (q, γ) it balances to 1e-9 N·m with γ' = γ; a torque 1 N·m off the equilibrium,
or one that loads a support 1 N more than the plan, it refuses.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from planner.physics import Controller
from planner.planning import SEGMENT_SAMPLES, interpolate
from tests import independent_statics as statics
from tests.planners import fresh

#: N·m, what may stay unbalanced (the issue's bound)
RESIDUAL = 0.01
#: N, how far the balancing support force may be from the planned one (the issue's bound)
FORCE = 0.5
#: N: a waypoint leans on its supports when a γ exceeds this
LEANS = 1.0

#: m (x sideways, y forward) from the bar's start: goals a supervisor drags to (the issue's "wide goals")
GOALS = {
    "paper": [
        (-0.15, 0.10),
        (0.15, 0.10),
        (0.0, 0.20),
        (-0.10, 0.25),
        (0.10, 0.30),
        (0.0, 0.35),
        (-0.15, 0.40),
        (0.15, 0.45),
        (-0.05, 0.50),
        (0.05, 0.50),
    ],
    "valkyrie": [
        (-0.10, 0.05),
        (0.10, 0.05),
        (0.0, 0.10),
        (-0.05, 0.15),
        (0.05, 0.20),
        (-0.10, 0.25),
        (0.10, 0.30),
        (0.0, 0.30),
        (-0.05, 0.40),
        (0.10, 0.40),
    ],
}


@dataclass(frozen=True)
class Row:
    """One solved waypoint, checked.

    Attributes:
        plan: which plan ("path", or the goal's offset from the bar's start).
        index: the waypoint's index in it.
        gamma: (k,) N, the plan's support forces.
        tau: (n,) N·m, the torque the product streams there.
        terms: this module's statics at the waypoint's q.
        found: the frictionless equilibrium nearest tau.
    """

    plan: str
    index: int
    gamma: np.ndarray
    tau: np.ndarray
    terms: statics.Terms
    found: statics.Balance

    @property
    def used(self) -> list[bool]:
        return list(self.found.used)

    @property
    def force_error(self) -> float:
        """N, max over candidates of |γ' − γ|."""
        return float(np.max(np.abs(self.found.gamma - self.gamma)))

    def describe(self, joint_names: list[str]) -> str:
        g, f = np.round(self.gamma, 2).tolist(), np.round(self.found.gamma, 2).tolist()
        worst = f"{self.found.joint_residual:.3f} at {joint_names[self.found.joint]}"
        return f"{self.plan} wp {self.index}: residual {self.found.residual:.3f} N·m (joint {worst}), γ' {f} N, plan's γ {g} N"

    def __str__(self) -> str:
        return self.describe([str(j) for j in range(len(self.tau))])


@dataclass(frozen=True, repr=False)
class Case:
    """A scene's plans, checked: this module's model, and a Row per solved waypoint."""

    name: str
    model: statics.StaticsModel
    world: object
    rows: tuple[Row, ...]
    failed: int  # waypoints the planner did not solve (never streamed, so not checked)
    between: tuple[Row, ...] = ()  # the stream between the points of each feasible plan, as `between` samples it

    def __repr__(self) -> str:
        return f"Case({self.name!r}, {len(self.rows)} waypoints)"


@dataclass(frozen=True)
class _Point:
    """A point of the stream between two waypoints: the segment it is in, and its interpolated q and γ."""

    index: int
    q: np.ndarray
    gamma: np.ndarray


def _check(model: statics.StaticsModel, controller: Controller, plan: str, waypoint) -> Row:
    t = statics.terms(model, waypoint.q)
    tau = np.asarray(controller(waypoint.q, waypoint.gamma), dtype=float)
    return Row(
        plan,
        waypoint.index,
        np.asarray(waypoint.gamma, dtype=float),
        tau,
        t,
        statics.balance(t, tau, statics.candidates_used(t, waypoint.gamma)),
    )


def _summary(case: Case) -> str:
    """The worst waypoint of each plan, by residual and by force error."""
    names = case.model.joint_names
    lines = [f"{case.name}: {len(case.rows)} waypoints checked, {case.failed} unsolved"]
    for plan in dict.fromkeys(r.plan for r in case.rows):
        rows = [r for r in case.rows if r.plan == plan]
        worst, off = max(rows, key=lambda r: r.found.residual), max(rows, key=lambda r: r.force_error)
        lines.append(f"  {plan}: worst residual {worst.describe(names)}")
        lines.append(f"  {plan}: worst |γ' − γ| {off.force_error:.2f} N, {off.describe(names)}")
    return "\n".join(lines)


@pytest.fixture(
    scope="module",
    params=[pytest.param("paper"), pytest.param("valkyrie", marks=[pytest.mark.slow, pytest.mark.valkyrie])],
)
def case(request) -> Case:
    """A scene's path and its 10 wide goals, planned once, each solved waypoint checked."""
    if request.param == "valkyrie":
        pytest.importorskip("rtbdata", reason="Valkyrie's URDF comes with the optional extra: pip install '.[valkyrie]'")
        planner, model = fresh(request.getfixturevalue("valkyrie_planner")), statics.valkyrie_model()
    else:
        planner, model = fresh(request.getfixturevalue("paper_planner")), statics.paper_model()
    world = planner.world
    start = np.asarray(world.scene.object_start, dtype=float)
    plans = [("path", planner.plan())]
    plans += [(f"goal {dx:+.2f} {dy:+.2f}", planner.plan_goal(start + np.array([dx, dy]))) for dx, dy in GOALS[request.param]]
    controller = Controller(world.robot, world.scene, list(world.candidates))
    rows = tuple(_check(model, controller, name, w) for name, plan in plans for w in plan.waypoints if w.solved)
    failed = sum(not w.solved for _, plan in plans for w in plan.waypoints)
    streams = []
    for name, plan in plans:
        if not plan.feasible:
            continue
        qs, gs = plan.points
        for i in range(len(qs) - 1):
            for s in np.arange(1, SEGMENT_SAMPLES + 1) / (SEGMENT_SAMPLES + 1):
                point = _Point(index=i, q=interpolate(qs, i + s), gamma=interpolate(gs, i + s))
                streams.append(_check(model, controller, f"{name} between", point))
    case = Case(request.param, model, world, rows, failed, tuple(streams))
    print("\n" + _summary(case))
    return case


def test_the_independent_model_is_the_robot_planned_with(case):
    """Sanity only: the same joints in the same order, the same mass, the same candidates and h_o."""
    robot, scene = case.world.robot, case.world.scene
    assert case.model.joint_names == robot.joint_names
    assert case.model.mass == pytest.approx(robot.mass, rel=1e-12)
    assert [s.name for s in case.model.supports] == [c.name for c in case.world.candidates]
    np.testing.assert_allclose(case.model.h_o, scene.object_wrench, atol=1e-12)


def test_the_plans_lean_on_the_supports(case):
    """The check is not only of waypoints that carry nothing: goals, and the path's end, lean."""
    leaning = {r.plan for r in case.rows if r.gamma.max() > LEANS}
    assert "path" in leaning and len(leaning - {"path"}) >= 3, sorted(leaning)


def test_a_loaded_support_touches_in_the_independent_geometry(case):
    """Every γ > 1e-3 N is asked of a forearm that touches its edge or rim (|φ| ≤ 2 mm), within its capsule."""
    for r in case.rows:
        for s, c, g in zip(case.model.supports, r.terms.contacts, r.gamma):
            if g > statics.LOADED:
                assert abs(c.phi) <= statics.TOUCH, f"{r}: {s.name} carries {g:.2f} N at φ = {c.phi * 1e3:.2f} mm"
                inside = s.span[0] - 1e-9 <= c.s <= s.span[1] + 1e-9
                assert inside, f"{r}: {s.name}'s contact at s = {c.s:.4f} m, off its capsule {s.span}"


def test_the_checker_balances_an_equilibrium_it_builds(case):
    """τ = τ_g + J_nᵀ γ + J_hᵀ W⁺ h_o from this module's model at the plan's (q, γ): residual ≤ 1e-9 N·m, γ' = γ."""
    loaded = [r for r in case.rows if r.gamma.max() > LEANS]
    assert loaded
    for r in case.rows:
        found = statics.balance(r.terms, statics.equilibrium(r.terms, r.gamma), r.used)
        assert found.residual <= 1e-9, f"{r}: {found.residual:.2e} N·m"
        np.testing.assert_allclose(found.gamma, r.gamma, atol=1e-6, err_msg=str(r))


def test_the_checker_refuses_a_torque_off_the_equilibrium(case):
    """1 N·m more on the joint least reachable by supports and squeeze leaves > 0.5 N·m; 1 N more on a
    loaded support balances, but with γ' 1 N off the plan's (both checks can fail)."""
    for r in [r for r in case.rows if r.gamma.max() > LEANS]:
        A = statics.design(r.terms, r.used)
        basis = np.linalg.svd(A, full_matrices=False)[0]
        outside = 1.0 - np.sum(basis**2, axis=1)  # ‖(I − P_A) e_j‖² per joint j
        j = int(np.argmax(outside))
        tau = statics.equilibrium(r.terms, r.gamma)
        tau[j] += 1.0
        assert statics.balance(r.terms, tau, r.used).residual > 0.5, f"{r}: joint {j}"
        k = int(np.argmax(r.gamma))
        more = r.gamma.copy()
        more[k] += 1.0
        found = statics.balance(r.terms, statics.equilibrium(r.terms, more), r.used)
        assert found.residual <= 1e-9 and abs(found.gamma[k] - r.gamma[k] - 1.0) <= 1e-6, str(r)


def test_the_streamed_torque_is_a_frictionless_equilibrium(case):
    """No frictionless support force and no squeeze of the bar leaves more than 0.01 N·m of τ unbalanced."""
    worst = max(case.rows, key=lambda r: r.found.residual)
    assert worst.found.residual <= RESIDUAL, _summary(case)


def test_between_waypoints_the_stream_is_the_equilibrium_of_the_interpolated_forces(case):
    """At the 9 points inside each segment that `between` checks: the torque streamed there, Controller at the
    interpolated (q, γ), is a frictionless equilibrium that carries the interpolated γ (the same bounds)."""
    assert len(case.between) >= 9 * 11
    worst = max(case.between, key=lambda r: r.found.residual)
    assert worst.found.residual <= RESIDUAL, worst.describe(case.model.joint_names)
    off = max(case.between, key=lambda r: r.force_error)
    assert off.force_error <= FORCE, off.describe(case.model.joint_names)


def test_the_supports_carry_the_planned_forces(case):
    """The support forces that balance the streamed τ are the plan's, within 0.5 N."""
    worst = max(case.rows, key=lambda r: r.force_error)
    assert worst.force_error <= FORCE, _summary(case)
