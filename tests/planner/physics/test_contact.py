import casadi as ca
import numpy as np
import pytest

from planner.physics import contact, statics


def _candidate(edge, side, radius=0.05):
    return contact.Candidate(
        "c", "right", "forearm", 1, np.array(edge, float), side, radius, (np.zeros(3), np.array([0, 0.4, 0.0]))
    )


def test_signed_distance_and_side_hand_case():
    # link along +y from the origin; n = z × y = -x. An edge at x = +0.2 is on the -n side.
    R, p, axis = np.eye(3), np.zeros(3), np.array([0, 0, 1.0])
    side = contact.side_of(R, p, axis, np.array([0.2, 0.1, 0]), (np.zeros(3), np.array([0, 0.4, 0])))
    assert side == -1.0
    geo = contact.geometry(_candidate([0.2, 0.1, 0], side), R, p, axis)
    assert float(geo.phi) == pytest.approx(0.2 - 0.05)
    assert float(geo.t) == pytest.approx(0.25)
    # the force pushes the link away from the edge, toward -x, normal to the link
    f = statics.to_numpy(geo.force(10.0))
    np.testing.assert_allclose(f, [-10.0, 0, 0], atol=1e-12)


def test_passing_through_the_edge_is_negative_not_positive():
    R, p, axis = np.eye(3), np.array([0.3, 0, 0]), np.array([0, 0, 1.0])  # link moved past the edge at x = 0.2
    geo = contact.geometry(_candidate([0.2, 0.1, 0], -1.0), R, p, axis)
    assert float(geo.phi) == pytest.approx(-0.1 - 0.05)


def test_numpy_and_casadi_geometry_agree():
    rng = np.random.default_rng(5)
    R = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    p, axis = rng.normal(size=3), R[:, 2]
    c = _candidate(rng.normal(size=3), 1.0)
    fast = contact.geometry(c, R, p, axis)
    slow = contact.geometry(c, ca.DM(R), ca.DM(p), ca.DM(axis))
    assert isinstance(fast.phi, float | np.floating)
    for name in ("phi", "t", "axis_point", "normal"):
        np.testing.assert_allclose(statics.to_numpy(getattr(fast, name)), statics.to_numpy(getattr(slow, name)), atol=1e-12)
