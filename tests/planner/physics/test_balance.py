"""planner.physics.balance: the compiled ZMP of (q, γ) is Checker.held's, on Pinocchio's kinematics, on both robots."""

import numpy as np
import pytest

from planner.physics import CONTACT_TOLERANCE, Balance, Checker


@pytest.fixture(scope="module", params=["world", pytest.param("valkyrie_world", marks=pytest.mark.valkyrie)])
def world(request):
    """Each robot's world: the paper's (the session's `world`), and Valkyrie's."""
    return request.getfixturevalue(request.param)


def test_the_zmp_and_the_lost_supports_are_the_checkers(world):
    """Around the start and along random leans: the ZMP to round-off, and the same supports lost
    (the random q lift some forearms off and press others in: both kinds occur)."""
    balance = Balance(world.robot, world.scene, list(world.candidates))
    checker = Checker(world.robot, world.scene, list(world.candidates), grasp=world.grasp)
    rng = np.random.default_rng(11)
    k = len(world.candidates)
    lost_seen, kept_seen = 0, 0
    for i in range(200):
        q = world.q_start + rng.normal(0.0, 0.01 if i % 2 else 0.05, world.robot.nq)
        gamma = rng.uniform(0.0, 80.0, k) * (rng.random(k) < 0.7)
        zmp, lost = balance(q, gamma)
        zmp_ref, lost_ref = checker.held(q, gamma)
        np.testing.assert_allclose(zmp, zmp_ref, atol=1e-12)
        np.testing.assert_array_equal(lost, lost_ref)
        lost_seen += int(lost.sum())
        kept_seen += int(((gamma > 0) & ~lost).sum())
    assert lost_seen > 20 and kept_seen > 20, (lost_seen, kept_seen)


def test_a_support_farther_than_the_tolerance_carries_nothing(world):
    """The same q with the support loaded and not: where its link is off its edge or rim, the ZMP is unmoved."""
    balance = Balance(world.robot, world.scene, list(world.candidates))
    checker = Checker(world.robot, world.scene, list(world.candidates), grasp=world.grasp)
    k, rng = len(world.candidates), np.random.default_rng(12)
    for _ in range(100):  # a configuration near the start with a link clear of its edge or rim (Valkyrie's rest on theirs)
        q = world.q_start + rng.normal(0.0, 0.05, world.robot.nq)
        phi = [c.phi for c in checker.evaluate(q, np.zeros(k), np.zeros(2)).contacts]
        if max(phi) > 2 * CONTACT_TOLERANCE:
            break
    far = int(np.argmax(phi))
    assert phi[far] > 2 * CONTACT_TOLERANCE
    gamma = np.zeros(k)
    gamma[far] = 50.0
    zmp, lost = balance(q, gamma)
    np.testing.assert_array_equal(zmp, balance(q, np.zeros(k))[0])
    assert lost[far] and lost.sum() == 1
