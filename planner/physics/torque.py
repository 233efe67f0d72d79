"""The torques of Eqs. 7-11 (the paper's null-space controller) and of the equilibrium, on Pinocchio's Jacobians.

Convention: τ = Jᵀ w, with w the wrench the robot applies on what it touches (the
bar at the hands, the port edges at the supports). Eq. 7's J_i is taken as the
6×n world-aligned frame Jacobian of hand i, so that it matches the 6-vector that
W_C⁺ h_o gives per hand; the paper calls J_i translational, which would drop the
hands' moments. For the planar arms only the yaw moment produces torque.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from planner.physics import statics


def object_torque(hand_jacobians: Sequence[np.ndarray], hand_wrenches: Sequence[np.ndarray]) -> np.ndarray:
    """Eq. 7: τ_h = Jᵀ W_C⁺ h_o = Σ_i J_iᵀ h_Ci, with h_Ci what hand i applies on the bar."""
    return sum(J.T @ h for J, h in zip(hand_jacobians, hand_wrenches))


def support_torque(support_jacobians: Sequence[np.ndarray], forces_on_robot: Sequence[np.ndarray], n: int) -> np.ndarray:
    """Eq. 9: τ_S = J_Sᵀ f_S, f_S = −(force on the robot): what the arm pushes on the edge with."""
    tau = np.zeros(n)
    for J, f in zip(support_jacobians, forces_on_robot):
        tau += J.T @ (-np.asarray(f))
    return tau


def push_matrix(support_jacobians: Sequence[np.ndarray], unit_forces_on_robot: Sequence[np.ndarray], n: int) -> np.ndarray:
    """Eq. 9 per unit force: A (n × |S|), column k = J_kᵀ(−f̂_k), so that τ_S = A γ_S.

    f̂_k is support k's force on the robot at γ = 1 N (Eq. 8); Eq. 10 read backwards, the
    supports a torque pushes are γ_S = A⁺ (τ − τ_g − N_S τ_h).
    """
    if len(support_jacobians) == 0:
        return np.zeros((n, 0))
    return np.column_stack([J.T @ (-np.asarray(f)) for J, f in zip(support_jacobians, unit_forces_on_robot)])


def support_nullspace(support_jacobians: Sequence[np.ndarray], n: int) -> np.ndarray:
    """Eq. 11: N_S = I − J_Sᵀ (J_Sᵀ)⁺, with J_S the stacked translational Jacobians of the active supports."""
    if len(support_jacobians) == 0:
        return np.eye(n)
    JT = np.vstack(support_jacobians).T
    return np.eye(n) - JT @ np.linalg.pinv(JT, rcond=1e-10)


def joint_torques(tau_support: np.ndarray, nullspace: np.ndarray, tau_object: np.ndarray) -> np.ndarray:
    """Eq. 10: τ = τ_S + N_S τ_h."""
    return tau_support + nullspace @ tau_object


def equilibrium(tau_gravity: np.ndarray, tau_support: np.ndarray, tau_object: np.ndarray) -> np.ndarray:
    """The arms at rest: τ = τ_g + J_nᵀ γ + J_hᵀ W_C⁺ h_o = τ_g + τ_S + τ_h (planner.physics.controller).

    Every support's force is along its normal (Eq. 8), so τ_S = J_nᵀ γ; nothing is projected away.
    """
    return tau_gravity + tau_support + tau_object


def squeeze_matrix(hand_jacobians: Sequence[np.ndarray], hands: Sequence[np.ndarray]) -> np.ndarray:
    """B (n × 6): the torque of an internal wrench z between two hands, J_hᵀ N_C z, which leaves h_o unchanged.

    W_C = [W_1 W_2] (Eq. 3) maps the hands' wrenches to the bar's; its null space is
    h_1 = −W_1⁻¹ W_2 z, h_2 = z: the hands squeezing or twisting the bar, a pair that
    cancels on it (and on the robot's balance: no net force, no net moment).
    """
    (J1, J2), (p1, p2) = hand_jacobians, hands
    center = (np.asarray(p1, float) + np.asarray(p2, float)) / 2
    W1 = np.asarray(statics.wrench_transform(center - np.asarray(p1, float)))
    W2 = np.asarray(statics.wrench_transform(center - np.asarray(p2, float)))
    return J2.T - J1.T @ np.linalg.solve(W1, W2)
