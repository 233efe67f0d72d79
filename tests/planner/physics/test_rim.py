"""The round rim (planner.physics.rim): φ against a direct geometric computation, and why not the crossing formula."""

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest
from scipy.optimize import minimize_scalar

from planner.physics import RimCandidate, rim, statics

R_PORT, RHO, LENGTH = 0.1016, 0.0691, 0.2871  # an 8-inch port, Valkyrie's forearm capsule
SAMPLES = 20_000


def _port(center=(0.0, 0.25, 1.15)) -> RimCandidate:
    return RimCandidate(
        name="left_arm/left_port.rim",
        arm="left",
        link="forearm",
        joint=1,
        center=np.array(center),
        port_radius=R_PORT,
        wall_normal=np.array([0.0, 1.0, 0.0]),
        e1=np.array([1.0, 0.0, 0.0]),
        e2=np.array([0.0, 0.0, 1.0]),
        radius=RHO,
        segment_local=(np.zeros(3), np.array([0.0, LENGTH, 0.0])),
        span=(0.0567, 0.2698),
    )


def direct_phi(c: RimCandidate, a: np.ndarray, u: np.ndarray) -> float:
    """min over the rim of the distance to the axis line, less ρ: 20 000 samples, then a bracketed 1-D search."""

    def dist(psi):
        w = c.rim_point(psi) - a
        return float(np.sqrt(max(w @ w - (u @ w) ** 2, 0.0)))

    ang = np.linspace(-np.pi, np.pi, SAMPLES, endpoint=False)
    best = ang[int(np.argmin([dist(x) for x in ang]))]
    step = 2 * np.pi / SAMPLES
    r = minimize_scalar(dist, bounds=(best - step, best + step), method="bounded", options={"xatol": 1e-13})
    return r.fun - c.radius


def _pose(rng, c: RimCandidate):
    """A forearm frame (R, p) whose axis crosses the wall within the port, tilted up to 40°."""
    tilt = np.radians(rng.uniform(0, 40))
    az = rng.uniform(0, 2 * np.pi)
    u = np.array([np.sin(tilt) * np.cos(az), np.cos(tilt), np.sin(tilt) * np.sin(az)])
    R = pin.exp3(np.cross([0.0, 1.0, 0.0], u) / max(np.linalg.norm(np.cross([0.0, 1.0, 0.0], u)), 1e-12) * tilt)
    crossing = c.center + rng.uniform(0, 0.06) * (np.cos(az + 1) * c.e1 + np.sin(az + 1) * c.e2)
    s = rng.uniform(0.06, 0.26)  # where along the forearm the wall is
    p = crossing - s * u
    return R, p, u


@pytest.mark.slow  # ~10 s: 20 000 rim points at each configuration
def test_phi_is_the_rim_to_axis_distance_at_random_configurations():
    c = _port()
    rng = np.random.default_rng(4)
    for _ in range(60):
        R, p, u = _pose(rng, c)
        np.testing.assert_allclose(R @ [0, 1, 0], u, atol=1e-12)
        geo = c.geometry(R, p)
        assert float(geo.phi) == pytest.approx(direct_phi(c, p, u), abs=1e-9)
        assert abs(float(geo.stationary)) < 1e-12 and float(geo.curvature) > 0  # a minimum, where the NLP's rows put ψ


@pytest.mark.slow  # ~6 s: a global search per configuration
def test_nearest_finds_the_global_minimum_far_from_the_port_too():
    c = _port()
    rng = np.random.default_rng(5)
    for _ in range(40):
        a = c.center + rng.normal(0, 0.3, 3)
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        w = c.rim_point(rim.nearest(a, u, c)) - a
        assert np.sqrt(w @ w - (u @ w) ** 2) - c.radius == pytest.approx(direct_phi(c, a, u), abs=1e-9)


def test_the_compiled_search_finds_the_rim_point_nearest_does():
    """nearest_expr (what planner.physics.balance compiles) against nearest_at, near the port and far from it."""
    c = _port()
    R, p = ca.SX.sym("R", 3, 3), ca.SX.sym("p", 3)
    found = ca.Function("nearest", [R, p], [rim.nearest_expr(c, R, p)])
    rng = np.random.default_rng(7)
    frames = [_pose(rng, c)[:2] for _ in range(40)]
    frames += [(pin.exp3(rng.normal(size=3)), c.center + rng.normal(0, 0.3, 3)) for _ in range(40)]
    for R_, p_ in frames:
        expected = rim.nearest_at(c, R_, p_)
        got = float(found(R_, p_))
        assert abs(np.angle(np.exp(1j * (got - expected)))) < 1e-9, (got, expected)


def test_numpy_and_casadi_geometry_agree():
    c = _port()
    rng = np.random.default_rng(6)
    R, p, _ = _pose(rng, c)
    fast = c.geometry(R, p)
    slow = c.geometry(ca.DM(R), ca.DM(p), None, ca.DM(fast.psi))
    for name in ("phi", "t", "axis_point", "direction", "point", "stationary", "curvature", "inside", "t_cross", "nu"):
        np.testing.assert_allclose(statics.to_numpy(getattr(fast, name)), statics.to_numpy(getattr(slow, name)), atol=1e-12)


def test_the_force_is_normal_to_the_forearm_and_pushes_it_towards_the_port_centre():
    c = _port()
    rng = np.random.default_rng(7)
    for _ in range(30):
        R, p, u = _pose(rng, c)
        geo = c.geometry(R, p)
        f = geo.force(50.0)
        assert np.linalg.norm(f) == pytest.approx(50.0)
        assert abs(f @ u) < 1e-9
        # from the rim point towards the axis: into the port, towards its centre
        assert f @ (c.center - geo.rim) > 0


def worst_clearance_where_crossing_phi_is_zero(tilt_deg: float) -> float:
    """m: the true clearance (exact φ) of a forearm the issue's crossing formula puts at φ = 0.

    φ_cross = (R − ρ) − ‖x_c − c‖ = 0 puts the axis's crossing point on a circle of R − ρ;
    the worst over where on it and which way the forearm tilts.
    """
    c = _port()
    tilt = np.radians(tilt_deg)
    worst = np.inf
    for beta in np.linspace(0, 2 * np.pi, 72, endpoint=False):
        crossing = c.center + (R_PORT - RHO) * (np.cos(beta) * c.e1 + np.sin(beta) * c.e2)
        for az in np.linspace(0, 2 * np.pi, 72, endpoint=False):
            u = np.array([np.sin(tilt) * np.cos(az), np.cos(tilt), np.sin(tilt) * np.sin(az)])
            a = crossing - 0.15 * u
            w = c.rim_point(rim.nearest(a, u, c)) - a
            worst = min(worst, np.sqrt(w @ w - (u @ w) ** 2) - RHO)
    return worst


@pytest.mark.parametrize(("tilt", "into_rim_mm"), [(0, 0.0), (10, 1.05), (20, 4.2), (30, 9.3), (40, 16.2)])
def test_the_crossing_formula_lets_a_tilted_forearm_into_the_rim(tilt, into_rim_mm):
    # a tilted cylinder cuts the wall in an ellipse of semi-axis ρ/cos α, not a circle of ρ:
    # the crossing formula misses up to ρ(1/cos α − 1), which the exact φ does not
    clearance = worst_clearance_where_crossing_phi_is_zero(tilt)
    assert -1e3 * clearance == pytest.approx(into_rim_mm, abs=0.1)
    assert -clearance <= RHO * (1 / np.cos(np.radians(tilt)) - 1) + 1e-9
