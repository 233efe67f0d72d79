import casadi as ca
import numpy as np
import pytest

from planner import statics

G = np.array([0.0, 0.0, -9.81])


def test_zmp_of_gravity_alone_is_the_com_projection():
    z = statics.to_numpy(statics.zmp([0.1, -0.2, 0.9], 50.0, G, []))
    np.testing.assert_allclose(z, [0.1, -0.2], atol=1e-12)


def test_zmp_hand_case_vertical_load_in_front():
    # 50 kg at the origin, 10 kg-equivalent load pressing down at y = 0.5:
    # the ZMP is the weighted mean, y = 98.1*0.5 / (490.5 + 98.1).
    load = (np.array([0.0, 0.5, 1.0]), np.array([0.0, 0.0, -98.1]), np.zeros(3))
    z = statics.to_numpy(statics.zmp([0.0, 0.0, 1.0], 50.0, G, [load]))
    assert z[1] == pytest.approx(98.1 * 0.5 / (490.5 + 98.1))
    assert z[0] == pytest.approx(0.0)


def test_zmp_hand_case_horizontal_push_at_height():
    # A 100 N push toward -y at h = 1 m on a 50 kg robot moves the ZMP by h f / W.
    push = (np.array([0.3, 0.2, 1.0]), np.array([0.0, -100.0, 0.0]), np.zeros(3))
    z = statics.to_numpy(statics.zmp([0.0, 0.0, 0.8], 50.0, G, [push]))
    assert z[1] == pytest.approx(-100.0 * 1.0 / 490.5)
    assert z[0] == pytest.approx(0.0)


def test_zmp_counts_pure_moments():
    # A moment of +10 N·m about x tips the robot back: ZMP y = M_x / F_z.
    z = statics.to_numpy(statics.zmp([0.0, 0.0, 1.0], 10.0, G, [(np.zeros(3), np.zeros(3), np.array([10.0, 0, 0]))]))
    assert z[1] == pytest.approx(10.0 / -98.1)


def test_wrench_transform_moves_the_moment():
    W = np.asarray(statics.wrench_transform([0.5, 0.0, 0.0]))
    h = W @ np.array([0, 0, 10.0, 0, 0, 0])
    # a 10 N upward force 0.5 m to the -x side of the centre: m = -r × f = (0, 5, 0)
    np.testing.assert_allclose(h, [0, 0, 10, 0, 5, 0], atol=1e-12)


def test_hand_wrenches_split_the_load_and_reproduce_h_o():
    h_o = np.array([0.0, 10.0, 117.72, 0.0, 0.0, 0.0])
    hands = [np.array([-0.34, 0.7, 1.1]), np.array([0.34, 0.7, 1.1])]
    center = (hands[0] + hands[1]) / 2
    h_c = [statics.to_numpy(h) for h in statics.hand_wrenches(hands, center, h_o)]
    np.testing.assert_allclose(h_c[0][:3], [0, 5, 58.86], atol=1e-9)
    np.testing.assert_allclose(h_c[1][:3], [0, 5, 58.86], atol=1e-9)
    W = np.asarray(statics.grasp_matrix(hands, center))
    np.testing.assert_allclose(W @ np.concatenate(h_c), h_o, atol=1e-9)


def test_zmp_depends_on_the_bar_only_through_its_centre():
    h_o = np.array([0.0, 10.0, 117.72, 0.0, 0.0, 0.0])
    center = np.array([0.05, 0.7, 1.1])
    results = []
    for half in ([0.34, 0.0, 0.0], [0.2, 0.2, 0.0]):
        hands = [center - half, center + np.array(half)]
        h_c = statics.hand_wrenches(hands, center, h_o)
        terms = [(hands[i], -h_c[i][:3], -h_c[i][3:]) for i in range(2)]
        results.append(statics.to_numpy(statics.zmp([0, 0, 0.9], 54.0, G, terms)))
    np.testing.assert_allclose(results[0], results[1], atol=1e-12)


def test_numpy_and_casadi_paths_agree():
    rng = np.random.default_rng(3)
    hands = [rng.normal(size=3), rng.normal(size=3)]
    center, h_o = (hands[0] + hands[1]) / 2, rng.normal(size=6)
    as_dm = [ca.DM(h) for h in hands]
    for fast, slow in zip(statics.hand_wrenches(hands, center, h_o), statics.hand_wrenches(as_dm, ca.DM(center), ca.DM(h_o))):
        assert isinstance(fast, np.ndarray)
        np.testing.assert_allclose(fast, statics.to_numpy(slow), atol=1e-12)
    wrenches = [(rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)) for _ in range(3)]
    com, g = rng.normal(size=3), np.array([0.0, 0.0, -9.81])
    fast = statics.zmp(com, 54.0, g, wrenches)
    slow = statics.zmp(ca.DM(com), 54.0, g, [tuple(ca.DM(x) for x in w) for w in wrenches])
    np.testing.assert_allclose(fast, statics.to_numpy(slow), atol=1e-12)
