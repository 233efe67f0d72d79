"""The simulated robot: a quasi-static model of the scene's robot (the paper's 2.5D arms, or Valkyrie's), on Pinocchio.

Each step is a static equilibrium:
- the stiff joint servos put the arms at the commanded q;
- the bar hangs in the hands with its true mass, which may differ from the planned
  one, split between the hands by W_C⁺ (Eqs. 3-4);
- the support forces are what the commanded torques push the touching links onto
  their edges (or rims) with, by the arms' statics: whatever the joints do not spend
  on the arms' weight and the bar is carried by frictionless normal forces at the
  touching supports, or squeezes the bar between the hands,

      τ − τ_g − τ_h = Σ_k J_kᵀ (−n_k) γ_k + B z,   γ ≥ 0, z free,

  solved by NNLS over the candidates within CONTACT_TOLERANCE of their edge or rim
  (z as z⁺ − z⁻), B the torque of an internal wrench of the hands on the bar
  (torque.squeeze_matrix); a torque that is exactly τ_g + τ_h loads no support.
  τ_g, the arms' own weight, is zero for the planar arms; a rim's contact point is
  found from q (planner.physics.rim.nearest).

This is the statics of a robot standing still, with no term of the planner's
controller in it (no N_S): a torque the planner streams is read as what it would
press on the rims, whatever law made it. Rigid quasi-static contact is statically
indeterminate where supports are redundant; the smallest set of touching supports
that explains τ exactly is taken. The measured ZMP and FZMP then follow from Eqs. 1-2
with those forces. Noise is added to what is reported, never to the physics.
"""

from __future__ import annotations

import itertools

import numpy as np
import pinocchio as pin
from scipy.optimize import nnls

from bridge.backend import FailAfter, Measurement
from bridge.errors import BridgeError
from planner.model import Robot
from planner.physics import ACTIVE_FORCE, CONTACT_TOLERANCE, controller, statics, torque
from planner.scene import Scene

#: relative residual under which a torque is read exactly (float64 round-off)
EXACT = 1e-9


class SimRobot:
    """The default Backend (bridge.backend)."""

    #: its state is each command's statics, which the guard's predictor checked before sending: a check
    #: after each command would measure the same again
    lockstep = False

    def __init__(
        self,
        robot: Robot,
        scene: Scene,
        candidates,
        q0: np.ndarray,
        bar_mass: float | None = None,
        q_noise: float = 0.0,
        force_noise: float = 0.0,
        seed: int | None = None,
        fail_after: int | None = None,
    ):
        self.robot, self.scene, self.candidates = robot, scene, list(candidates)
        self.joint_names = robot.joint_names
        self.q = np.array(q0, dtype=float)
        self.tau = np.zeros(robot.nq)
        mass = scene.object_mass if bar_mass is None else float(bar_mass)
        if not np.isfinite(mass) or mass < 0:
            raise BridgeError(f"bar mass must be a finite number >= 0 kg, got {bar_mass!r}")
        self.object_wrench = scene.wrench_for(mass)
        self.q_noise, self.force_noise = float(q_noise), float(force_noise)
        self.rng = np.random.default_rng(seed)
        self.data = robot.model.createData()
        self.interface = FailAfter(fail_after)

    def command(self, q_des: np.ndarray, tau: np.ndarray, t: float | None = None) -> None:
        self.interface.command()
        self.q = np.array(q_des, dtype=float)
        self.tau = np.array(tau, dtype=float)

    def hold(self, tau: np.ndarray) -> None:
        """The servos keep q; the arms push with the bridge's holding torque."""
        self.interface.check()
        self.tau = np.array(tau, dtype=float)

    def support_forces(self) -> tuple[np.ndarray, list, list[np.ndarray], np.ndarray]:
        """(γ, supports, hand points, h_C): the quasi-static solution at the current q and τ."""
        model, data = self.robot.model, self.data
        pin.framesForwardKinematics(model, data, self.q)
        pin.computeJointJacobians(model, data, self.q)
        points = controller.hand_points(self.robot, self.scene, data)
        h_c = statics.hand_wrenches(points, (points[0] + points[1]) / 2, self.object_wrench)
        hand_jacobians = controller.hand_jacobians(self.robot, self.scene, data)
        tau_h = torque.object_torque(hand_jacobians, h_c)
        unit = controller.supports(self.robot, data, self.candidates, np.ones(len(self.candidates)))
        gamma = np.zeros(len(self.candidates))
        # what the servos hold the arms' own weight with is no push on a support
        pushed = self.tau - controller.gravity_torque(self.robot, self.scene, data, self.q)
        scale = EXACT * (1.0 + np.linalg.norm(self.tau))
        if np.linalg.norm(pushed - tau_h) <= scale:
            # τ = τ_g + τ_h: the arms hold the bar alone, as before the first contact; a touching link carries nothing
            return gamma, unit, points, h_c
        touching = [k for k, s in enumerate(unit) if s.geometry.phi <= CONTACT_TOLERANCE]
        B = torque.squeeze_matrix(hand_jacobians, points)
        # the smallest set of touching supports that explains τ exactly: where supports are
        # redundant (a forearm on both edges of its port), the one the torque does not push carries nothing
        for size in range(1, len(touching) + 1):
            for subset in itertools.combinations(touching, size):
                g, residual = self._read(unit, list(subset), B, pushed - tau_h)
                if residual <= scale and np.all(g > ACTIVE_FORCE):
                    gamma[list(subset)] = g
                    return gamma, unit, points, h_c
        if touching:  # no exact reading (a torque off the plan, a heavier bar): the best over every touching support
            gamma[touching] = self._read(unit, touching, B, pushed - tau_h)[0]
        return gamma, unit, points, h_c

    def _read(self, unit, subset: list[int], B: np.ndarray, rest: np.ndarray) -> tuple[np.ndarray, float]:
        """γ ≥ 0 of the supports in `subset` that, with a free squeeze z of the bar, best explain
        `rest` = τ − τ_g − τ_h; and the residual (N·m)."""
        J = [unit[k].jacobian for k in subset]
        A = torque.push_matrix(J, [unit[k].force for k in subset], self.robot.nq)  # unit: built at γ = 1
        x, residual = nnls(np.hstack([A, B, -B]), rest)
        return x[: len(subset)], residual

    def measure(self) -> Measurement:
        self.interface.check()
        gamma, unit, points, h_c = self.support_forces()
        if self.force_noise > 0:
            gamma = np.maximum(gamma + self.rng.normal(0.0, self.force_noise, gamma.shape) * (gamma > 0), 0.0)
        forces = np.array([g * s.force for g, s in zip(gamma, unit)])
        axis_points = [s.geometry.axis_point for s in unit]
        on_hands = statics.on_robot(points, h_c)
        on_links = [(p, f, np.zeros(3)) for p, f in zip(axis_points, forces)]
        com = self.robot.com(self.data, self.q)
        zmp = statics.zmp(com, self.robot.mass, self.scene.gravity, on_hands + on_links)
        fzmp = statics.zmp(com, self.robot.mass, self.scene.gravity, on_hands)
        q = self.q + (self.rng.normal(0.0, self.q_noise, self.q.shape) if self.q_noise > 0 else 0.0)
        return Measurement(
            q=q,
            tau=self.tau.copy(),
            gamma=gamma,
            contact_forces=forces,
            contact_points=np.array([s.geometry.point for s in unit]),
            zmp=zmp,
            fzmp=fzmp,
            object=(points[0] + points[1]) / 2,
            hands=np.array(points),
        )

    def close(self) -> None:
        pass
