"""The null-space controller at the control rate: Eq. 10 at any configuration.

Between two planned waypoints the stream interpolates q and γ; this gives the
torque there, from Pinocchio's kinematics and numpy, in a few hundred microseconds.
The plan's own waypoints are evaluated with the same functions (planner.check).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from planner import contact, statics, torque
from planner.contact import ACTIVE_FORCE
from planner.model import Robot
from planner.scene import Scene

_Z = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class Support:
    """One candidate at one configuration: its geometry, force and point Jacobian.

    Attributes:
        geometry: where the link stands against its edge (Eq. 5).
        force: (3,) N, on the robot (Eq. 8).
        jacobian: (3, n), translational, at the link-axis point the force acts on.
    """

    geometry: contact.ContactGeometry
    force: np.ndarray
    jacobian: np.ndarray


def supports(robot: Robot, data: pin.Data, candidates, gamma: np.ndarray) -> list[Support]:
    """Every candidate's Support; needs forwardKinematics and computeJointJacobians on data."""
    out = []
    for c, g in zip(candidates, gamma):
        M = data.oMi[c.joint]
        geo = contact.geometry(c, M.rotation, M.translation, M.rotation @ _Z)
        J = robot.point_jacobian(data, c.joint, geo.axis_point)
        out.append(Support(geo, np.asarray(geo.force(float(g)), dtype=float), J))
    return out


def hand_points(robot: Robot, scene: Scene, data: pin.Data) -> list[np.ndarray]:
    """Where each arm's palm frame holds the bar; needs framesForwardKinematics on data."""
    return [np.array(data.oMf[robot.frame_id(arm.palm)].translation) for arm in scene.arms]


def hand_jacobians(robot: Robot, scene: Scene, data: pin.Data) -> list[np.ndarray]:
    return [pin.getFrameJacobian(robot.model, data, robot.frame_id(a.palm), pin.LOCAL_WORLD_ALIGNED) for a in scene.arms]


def eq10(robot: Robot, scene: Scene, data: pin.Data, jacobians, forces, gamma: np.ndarray, h_c: list[np.ndarray]):
    """Eqs. 7-11: (τ, τ_S, τ_h, N_S) with τ = τ_S + N_S τ_h.

    `jacobians` and `forces` are each candidate's 3×n point Jacobian and force on
    the robot; those with γ above ACTIVE_FORCE span N_S. Needs computeJointJacobians
    and framesForwardKinematics on data.
    """
    tau_s = torque.support_torque(jacobians, forces, robot.nq)
    tau_h = torque.object_torque(hand_jacobians(robot, scene, data), h_c)
    N_S = torque.support_nullspace([J for J, g in zip(jacobians, gamma) if g > ACTIVE_FORCE], robot.nq)
    return torque.joint_torques(tau_s, N_S, tau_h), tau_s, tau_h, N_S


class Controller:
    """τ(q, γ) by Eq. 10 for one robot, scene and candidate set; owns its Pinocchio data."""

    def __init__(self, robot: Robot, scene: Scene, candidates):
        self.robot, self.scene, self.candidates = robot, scene, list(candidates)
        self.data = robot.model.createData()

    def __call__(self, q: np.ndarray, gamma: np.ndarray) -> np.ndarray:
        model, data = self.robot.model, self.data
        pin.framesForwardKinematics(model, data, q)
        pin.computeJointJacobians(model, data, q)
        hands = hand_points(self.robot, self.scene, data)
        h_c = statics.hand_wrenches(hands, (hands[0] + hands[1]) / 2, self.scene.object_wrench)
        sup = supports(self.robot, data, self.candidates, gamma)
        return eq10(self.robot, self.scene, data, [s.jacobian for s in sup], [s.force for s in sup], gamma, h_c)[0]
