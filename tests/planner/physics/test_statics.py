import casadi as ca
import numpy as np
import pytest

from planner.physics import statics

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


def test_zmp_3d_hand_case_a_slanted_force_off_the_centre_line():
    # 100 kg robot, CoM (0.02, −0.01, 1.0); a force f = (5, −30, 20) N on it at p = (0.1, 0.4, 1.2).
    # F_z = −981 + 20 = −961. M = c × W + p × f with W = (0, 0, −981):
    #   c × W = (c_y W_z, −c_x W_z, 0) = (9.81, 19.62, 0)
    #   p × f = (0.4·20 − 1.2·(−30), 1.2·5 − 0.1·20, 0.1·(−30) − 0.4·5) = (44, 4, −5)
    # x = −M_y / F_z = 23.62 / 961, y = M_x / F_z = −53.81 / 961
    push = (np.array([0.1, 0.4, 1.2]), np.array([5.0, -30.0, 20.0]), np.zeros(3))
    z = statics.zmp([0.02, -0.01, 1.0], 100.0, G, [push])
    np.testing.assert_allclose(z, [23.62 / 961, -53.81 / 961], atol=1e-12)


def test_a_support_force_counts_the_same_anywhere_on_its_line():
    # a rim force acts through the forearm's axis point and its surface point alike (planner.physics.rim): same ZMP
    f = np.array([0.0, -40.0, 25.0])
    axis_point = np.array([0.2, 0.3, 1.15])
    surface = axis_point - 0.0691 * f / np.linalg.norm(f)
    a = statics.zmp([0.0, 0.0, 1.0], 136.0, G, [(axis_point, f, np.zeros(3))])
    b = statics.zmp([0.0, 0.0, 1.0], 136.0, G, [(surface, f, np.zeros(3))])
    np.testing.assert_allclose(a, b, atol=1e-12)


def test_hand_wrenches_of_a_tilted_bar_split_the_load_evenly_without_moments():
    # a 30 kg bar held at its ends, tilted 20° up and yawed 10°: by symmetry the least-norm
    # split (W_C⁺ h_o) gives each hand half the force and no moment, and reproduces h_o
    h_o = np.array([0.0, 10.0, 30 * 9.81, 0.0, 0.0, 0.0])
    center = np.array([0.0, 0.5, 1.17])
    t, y = np.radians(20), np.radians(10)
    half = 0.24 * np.array([np.cos(t) * np.cos(y), np.cos(t) * np.sin(y), np.sin(t)])
    hands = [center - half, center + half]
    h_c = statics.hand_wrenches(hands, center, h_o)
    for h in h_c:
        np.testing.assert_allclose(h, [0.0, 5.0, 15 * 9.81, 0.0, 0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(statics.grasp_matrix(hands, center) @ np.concatenate(h_c), h_o, atol=1e-9)
    # on the robot the bar hangs at its centre: the ZMP equals that of h_o applied there
    split = statics.zmp([0, 0, 1], 136.0, G, statics.on_robot(hands, h_c))
    whole = statics.zmp([0, 0, 1], 136.0, G, [(center, -h_o[:3], np.zeros(3))])
    np.testing.assert_allclose(split, whole, atol=1e-12)
