"""Forward kinematics as casadi expressions, built by walking Pinocchio's model.

Pinocchio's wheel has no casadi bindings, so the chain is rebuilt here from the
model's own joint placements, joint axes and inertias; no length or mass is
written twice. The expressions work on `casadi.SX`, `MX` or `DM` joint vectors.

For joint i with parent λ(i), placement ˡMᵢ and axis aᵢ:
    ⁰Mᵢ = ⁰M_λ(i) · ˡMᵢ · exp(aᵢ qᵢ)
and a world point p carried by joint i has the geometric Jacobian (world-aligned)
    J_p = [ ω_j × (p − o_j) ; ω_j ]  for every joint j supporting i, ω_j = ⁰R_j a_j.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
import pinocchio as pin

from planner.model.robot import Robot, joint_axis


def _rotation(axis: np.ndarray, angle) -> ca.SX:
    """Rodrigues: R = I + sin θ K + (1 − cos θ) K², K = [a]×."""
    k = ca.DM(pin.skew(axis))
    return ca.DM.eye(3) + ca.sin(angle) * k + (1 - ca.cos(angle)) * (k @ k)


@dataclass(frozen=True)
class Placement:
    """A rigid placement in the world: rotation R (3×3) and origin p (3)."""

    R: ca.SX
    p: ca.SX

    def act(self, point) -> ca.SX:
        return self.p + self.R @ ca.DM(point) if isinstance(point, np.ndarray) else self.p + self.R @ point


class Kinematics:
    """Symbolic kinematics of a `Robot` at joint vector `q`."""

    def __init__(self, robot: Robot, q):
        self.robot = robot
        self.q = q
        model = robot.model
        self.axes = [None] + [joint_axis(model.joints[i]) for i in range(1, model.njoints)]
        self.joints: list[Placement] = [Placement(ca.DM.eye(3), ca.DM.zeros(3))]
        for i in range(1, model.njoints):
            parent = self.joints[model.parents[i]]
            local = model.jointPlacements[i]
            idx = model.joints[i].idx_q
            R = parent.R @ ca.DM(local.rotation) @ _rotation(self.axes[i], q[idx])
            p = parent.p + parent.R @ ca.DM(local.translation)
            self.joints.append(Placement(R, p))

    def frame(self, frame_id: int) -> Placement:
        """⁰M_f = ⁰M_parent · (frame placement)."""
        f = self.robot.model.frames[frame_id]
        parent = self.joints[f.parentJoint]
        return Placement(parent.R @ ca.DM(f.placement.rotation), parent.p + parent.R @ ca.DM(f.placement.translation))

    def joint_axis_world(self, joint: int) -> ca.SX:
        return self.joints[joint].R @ ca.DM(self.axes[joint])

    def jacobian(self, joint: int, point) -> ca.SX:
        """6×nq world-aligned Jacobian [linear; angular] of a world point carried by `joint`."""
        model = self.robot.model
        cols = [ca.SX.zeros(6, 1) if isinstance(point, ca.SX) else ca.DM.zeros(6, 1)] * model.nv
        for j in model.supports[joint][1:]:
            w = self.joint_axis_world(j)
            cols[model.joints[j].idx_v] = ca.vertcat(ca.cross(w, point - self.joints[j].p), w)
        return ca.horzcat(*cols)

    def gravity_torque(self, gravity) -> ca.SX:
        """τ_g = Σ_b J_bᵀ m_b (−g): the torque that holds the moving bodies against gravity.

        J_b is the translational Jacobian at body b's CoM; this is Pinocchio's
        generalised gravity g(q) (`computeGeneralizedGravity`) for a fixed base.
        """
        model = self.robot.model
        weight = -ca.DM(np.asarray(gravity, dtype=float))
        tau = ca.DM.zeros(model.nv)
        for i in range(1, model.njoints):
            inertia = model.inertias[i]
            if inertia.mass > 0:
                c = self.joints[i].act(np.array(inertia.lever))
                tau = tau + self.jacobian(i, c)[:3, :].T @ (inertia.mass * weight)
        return tau

    def com(self) -> ca.SX:
        """Whole-robot CoM: Σ mᵢ (⁰pᵢ + ⁰Rᵢ cᵢ) / Σ mᵢ, the fixed base (body 0) included."""
        model = self.robot.model
        total = 0
        for i in range(model.njoints):
            inertia = model.inertias[i]
            if inertia.mass > 0:
                total = total + inertia.mass * self.joints[i].act(np.array(inertia.lever))
        return total / self.robot.mass
