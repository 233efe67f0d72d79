import numpy as np

from planner.physics import torque


def test_nullspace_removes_support_directions():
    rng = np.random.default_rng(1)
    J = [rng.normal(size=(3, 8))]
    N = torque.support_nullspace(J, 8)
    np.testing.assert_allclose(N @ N, N, atol=1e-12)
    # a torque in the null space produces no force at the support: (J^T)^+ N τ = 0
    np.testing.assert_allclose(np.linalg.pinv(J[0].T) @ (N @ rng.normal(size=8)), 0, atol=1e-12)


def test_no_support_leaves_the_object_torque():
    tau_h = np.arange(8.0)
    assert np.allclose(torque.joint_torques(np.zeros(8), torque.support_nullspace([], 8), tau_h), tau_h)
