"""The torque at the control rate, at any configuration: the equilibrium of the plan, or the paper's Eq. 10.

Between two planned waypoints the stream interpolates q and γ; this gives the
torque there, from Pinocchio's kinematics and numpy, in a few hundred microseconds.
The plan's own waypoints are evaluated with the same functions (planner.physics.check).
Two laws (`CONTROLLERS`):

- "equilibrium", the product's: the torque that holds the plan, a static equilibrium
  of the arms with the planned frictionless support forces and the bar,

      τ = τ_g + J_nᵀ γ + J_hᵀ h,   W_C h = h_o,

  with J_nᵀ γ = τ_S = Σ_k J_kᵀ (−f_k), f_k = γ_k n_k (Eq. 9: a frictionless support
  pushes along its normal only), J_hᵀ h = τ_h (Eq. 7) and h = W_C⁺ h_o, the
  least-norm split of the bar's wrench between the hands (Eqs. 3-4; no internal
  squeeze). A robot standing still feels exactly these torques: its joints hold its
  own weight, the bar's and the rims' reactions, and nothing else;
- "paper", the paper's Eq. 10:

      τ = τ_g + τ_S + N_S τ_h,   N_S = I − J_Sᵀ (J_Sᵀ)⁺.

  N_S takes out of τ_h every direction the support point can move in, the tangential
  ones too, which a frictionless support cannot push back in: what it removes is not
  carried by anything, and would go into motion (README, "The torque").

τ_g is the arms' own weight (Pinocchio's generalised gravity): zero for the paper's
planar arms, whose joints all turn about the vertical; for Valkyrie's 10-11 N·m at
the shoulders and 6.8 N·m at the elbows at the start.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from planner.model import Robot, joint_axis
from planner.physics import statics, torque
from planner.physics.contact import ACTIVE_FORCE, ContactGeometry
from planner.scene import Scene


@dataclass(frozen=True)
class Support:
    """One candidate at one configuration: its geometry, force and point Jacobian.

    Attributes:
        geometry: where the link stands against its edge or rim (Eq. 5).
        force: (3,) N, on the robot (Eq. 8).
        jacobian: (3, n), translational, at the support point (the link's surface point nearest
            its edge or rim: Eq. 9's, which N_S of a 7-DOF arm depends on).
    """

    geometry: ContactGeometry
    force: np.ndarray
    jacobian: np.ndarray


def supports(robot: Robot, data: pin.Data, candidates, gamma: np.ndarray) -> list[Support]:
    """Every candidate's Support; needs forwardKinematics and computeJointJacobians on data."""
    out = []
    for c, g in zip(candidates, gamma):
        M = data.oMi[c.joint]
        geo = c.geometry(M.rotation, M.translation, M.rotation @ joint_axis(robot.model.joints[c.joint]))
        J = robot.point_jacobian(data, c.joint, geo.point)
        out.append(Support(geo, np.asarray(geo.force(float(g)), dtype=float), J))
    return out


def hand_points(robot: Robot, scene: Scene, data: pin.Data) -> list[np.ndarray]:
    """Where each arm's palm frame holds the bar; needs framesForwardKinematics on data."""
    return [np.array(data.oMf[robot.frame_id(arm.palm)].translation) for arm in scene.arms]


def hand_jacobians(robot: Robot, scene: Scene, data: pin.Data) -> list[np.ndarray]:
    return [pin.getFrameJacobian(robot.model, data, robot.frame_id(a.palm), pin.LOCAL_WORLD_ALIGNED) for a in scene.arms]


def gravity_torque(robot: Robot, scene: Scene, data: pin.Data, q: np.ndarray) -> np.ndarray:
    """τ_g (N·m): what holds the arms against the scene's gravity (Pinocchio's generalised gravity)."""
    if not np.array_equal(robot.model.gravity.linear, scene.gravity):
        robot.model.gravity.linear = np.asarray(scene.gravity, dtype=float)
    return np.array(pin.computeGeneralizedGravity(robot.model, data, np.asarray(q, dtype=float)))


#: the torque laws: the equilibrium of the plan (the product's), and the paper's Eq. 10
CONTROLLERS = ("equilibrium", "paper")


def torques(law: str, robot: Robot, scene: Scene, data: pin.Data, jacobians, forces, gamma: np.ndarray, h_c, q):
    """(τ, τ_S, τ_h, τ_g) by `law`: τ = τ_g + τ_S + τ_h ("equilibrium") or τ_g + τ_S + N_S τ_h ("paper", Eq. 10).

    N_S (Eq. 11) is over the supports γ loads above ACTIVE_FORCE, and only Eq. 10 needs it:
    the stream calls this at its rate. Needs computeJointJacobians and framesForwardKinematics on data.
    """
    tau_s = torque.support_torque(jacobians, forces, robot.nq)
    tau_h = torque.object_torque(hand_jacobians(robot, scene, data), h_c)
    tau_g = gravity_torque(robot, scene, data, q)
    if law == "equilibrium":
        return torque.equilibrium(tau_g, tau_s, tau_h), tau_s, tau_h, tau_g
    if law == "paper":
        N_S = torque.support_nullspace([J for J, g in zip(jacobians, gamma) if g > ACTIVE_FORCE], robot.nq)
        return tau_g + torque.joint_torques(tau_s, N_S, tau_h), tau_s, tau_h, tau_g
    raise ValueError(f"the torque law must be one of {CONTROLLERS}, got {law!r}")


class Controller:
    """τ(q, γ) by one law (`CONTROLLERS`) for one robot, scene and candidate set; owns its Pinocchio data."""

    def __init__(self, robot: Robot, scene: Scene, candidates, law: str = "equilibrium"):
        if law not in CONTROLLERS:
            raise ValueError(f"the torque law must be one of {CONTROLLERS}, got {law!r}")
        self.robot, self.scene, self.candidates, self.law = robot, scene, list(candidates), law
        self.data = robot.model.createData()

    def __call__(self, q: np.ndarray, gamma: np.ndarray) -> np.ndarray:
        return self._torque(q, gamma)[0]

    def with_reading(self, q: np.ndarray, gamma: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(τ, G): the law's τ at (q, γ), and the law read backwards there.

        G (k × n, N per N·m) is the change of the loaded supports' γ that a change δτ of
        the torque pushes them with at this q, with zero rows for the supports γ does not
        load. By the equilibrium, δτ = A δγ_S + B z with A = torque.push_matrix and
        B = torque.squeeze_matrix (the hands squeezing the bar, which moves no support):
        G is the γ rows of [A B]⁺. By Eq. 10, δγ_S = A⁺ δτ. Exact for τ itself, since
        τ − τ_g − τ_h = A γ_S (equilibrium) and τ − τ_g − N_S τ_h = A γ_S (Eq. 10).
        """
        tau, sup, hands = self._torque(q, gamma)
        G = np.zeros((len(sup), self.robot.nq))
        loaded = [k for k, g in enumerate(gamma) if g > ACTIVE_FORCE]
        if loaded:
            A = torque.push_matrix([sup[k].jacobian for k in loaded], [sup[k].geometry.force(1.0) for k in loaded], self.robot.nq)
            if self.law == "equilibrium":
                B = torque.squeeze_matrix(hand_jacobians(self.robot, self.scene, self.data), hands)
                G[loaded] = np.linalg.pinv(np.hstack([A, B]), rcond=1e-10)[: len(loaded)]
            else:
                G[loaded] = np.linalg.pinv(A, rcond=1e-10)
        return tau, G

    def squeeze(self, q: np.ndarray) -> np.ndarray:
        """B (n × 6) at q: the torque of an internal wrench of the hands on the bar (torque.squeeze_matrix)."""
        model, data = self.robot.model, self.data
        pin.framesForwardKinematics(model, data, q)
        pin.computeJointJacobians(model, data, q)
        return torque.squeeze_matrix(hand_jacobians(self.robot, self.scene, data), hand_points(self.robot, self.scene, data))

    def _torque(self, q: np.ndarray, gamma: np.ndarray) -> tuple[np.ndarray, list[Support], list[np.ndarray]]:
        model, data = self.robot.model, self.data
        pin.framesForwardKinematics(model, data, q)
        pin.computeJointJacobians(model, data, q)
        hands = hand_points(self.robot, self.scene, data)
        h_c = statics.hand_wrenches(hands, (hands[0] + hands[1]) / 2, self.scene.object_wrench)
        sup = supports(self.robot, data, self.candidates, gamma)
        jac, forces = [s.jacobian for s in sup], [s.force for s in sup]
        tau = torques(self.law, self.robot, self.scene, data, jac, forces, gamma, h_c, q)[0]
        return tau, sup, hands
