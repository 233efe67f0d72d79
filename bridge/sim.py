"""The simulated robot: a quasi-static model of the scene's robot (the paper's 2.5D arms, or Valkyrie's), on Pinocchio.

Each step is a static equilibrium:
- the stiff joint servos put the arms at the commanded q;
- the bar hangs in the hands with its true mass, which may differ from the planned
  one, split between the hands by W_C⁺ (Eqs. 3-4);
- the support forces are what the commanded torques push the touching links onto
  their edges (or rims) with, read through Eq. 10 backwards:

      τ − τ_g − N_S τ_h = J_Sᵀ f_S,  f_S ≥ 0 along each contact's normal,

  solved by NNLS over the candidates within CONTACT_TOLERANCE of their edge or rim,
  with N_S taken over those that end up loaded; a torque that is exactly τ_g + τ_h
  (S = ∅) loads no support, touched or not. τ_g, the arms' own weight, is zero for
  the planar arms; a rim's contact point is found from q (planner.physics.rim.nearest).

Rigid quasi-static contact is statically indeterminate; this closure is the paper's
own controller model, so a nominal run reproduces the plan and any divergence comes
from the perturbations (the bar's mass, sensor noise). The measured ZMP and FZMP then
follow from Eqs. 1-2 with those forces. Noise is added to what is reported, never to
the physics.
"""

from __future__ import annotations

import itertools

import numpy as np
import pinocchio as pin
from scipy.optimize import nnls

from bridge.backend import Measurement
from bridge.errors import BridgeError
from planner.model import Robot
from planner.physics import ACTIVE_FORCE, CONTACT_TOLERANCE, controller, statics, torque
from planner.scene import Scene

#: relative residual under which a torque is read as Eq. 10 exactly (float64 round-off)
EXACT = 1e-9


class SimRobot:
    """The default Backend (bridge.backend)."""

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
        # a simulated fault of the robot's interface: from this command on, every call raises
        self.fail_after, self.commands = fail_after, 0

    def _alive(self) -> None:
        if self.fail_after is not None and self.commands >= self.fail_after:
            raise ConnectionError(f"simulated: the robot's interface stopped answering after {self.fail_after} commands")

    def command(self, q_des: np.ndarray, tau: np.ndarray) -> None:
        self.commands += 1
        self._alive()
        self.q = np.array(q_des, dtype=float)
        self.tau = np.array(tau, dtype=float)

    def hold(self, tau: np.ndarray) -> None:
        """The servos keep q; the arms push with the bridge's holding torque."""
        self._alive()
        self.tau = np.array(tau, dtype=float)

    def support_forces(self) -> tuple[np.ndarray, list, list[np.ndarray], np.ndarray]:
        """(γ, supports, hand points, h_C): the quasi-static solution at the current q and τ."""
        model, data = self.robot.model, self.data
        pin.framesForwardKinematics(model, data, self.q)
        pin.computeJointJacobians(model, data, self.q)
        points = controller.hand_points(self.robot, self.scene, data)
        h_c = statics.hand_wrenches(points, (points[0] + points[1]) / 2, self.object_wrench)
        tau_h = torque.object_torque(controller.hand_jacobians(self.robot, self.scene, data), h_c)
        unit = controller.supports(self.robot, data, self.candidates, np.ones(len(self.candidates)))
        gamma = np.zeros(len(self.candidates))
        # what the servos hold the arms' own weight with is no push on a support
        pushed = self.tau - controller.gravity_torque(self.robot, self.scene, data, self.q)
        scale = EXACT * (1.0 + np.linalg.norm(self.tau))
        if np.linalg.norm(pushed - tau_h) <= scale:
            # τ = τ_g + τ_h: Eq. 10 with no support at all, as the controller commands before
            # the first contact. A touching link then carries nothing; N_S over it would have
            # its edge take the part of the bar's load along its normal, (J_Sᵀ)⁺τ_h
            return gamma, unit, points, h_c
        touching = [k for k, s in enumerate(unit) if s.geometry.phi <= CONTACT_TOLERANCE]
        # the smallest set of touching supports that reads τ as Eq. 10 exactly: a link that
        # touches but that the torque does not push carries nothing (N_S over it would hand it
        # part of the bar's load: 206 N on Valkyrie's left rim where the plan has 0)
        for size in range(1, len(touching) + 1):
            for subset in itertools.combinations(touching, size):
                g, residual = self._read(unit, list(subset), pushed, tau_h)
                if residual <= scale and np.all(g > ACTIVE_FORCE):
                    gamma[list(subset)] = g
                    return gamma, unit, points, h_c
        loaded = touching
        for _ in range(len(self.candidates) + 1):  # no exact reading: drop unloaded supports from N_S until the set settles
            if not loaded:
                break
            gamma[:] = 0.0
            gamma[loaded] = self._read(unit, loaded, pushed, tau_h)[0]
            still = [k for k in loaded if gamma[k] > ACTIVE_FORCE]
            if still == loaded:
                break
            loaded = still
        return gamma, unit, points, h_c

    def _read(self, unit, subset: list[int], pushed: np.ndarray, tau_h: np.ndarray) -> tuple[np.ndarray, float]:
        """γ ≥ 0 of the supports in `subset` that best explain τ by Eq. 10, and the residual (N·m)."""
        J = [unit[k].jacobian for k in subset]
        N_S = torque.support_nullspace(J, self.robot.nq)
        A = torque.push_matrix(J, [unit[k].force for k in subset], self.robot.nq)  # unit: built at γ = 1
        return nnls(A, pushed - N_S @ tau_h)

    def measure(self) -> Measurement:
        self._alive()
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
