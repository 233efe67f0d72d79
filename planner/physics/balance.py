"""The ZMP that a configuration and a support give, as one compiled function of the joint vector.

    (q, γ) → the ZMP (Eqs. 1-2, with the bar's weight on the hands by Eqs. 3-4), and the
             supports lost: γ_k > ACTIVE_FORCE asked of a link farther than
             CONTACT_TOLERANCE from its edge or rim carries nothing.

These are `planner.physics.check.Checker.held`'s equations, on the casadi chain of
planner.model.kinematics instead of Pinocchio's, with a round rim's contact point found
inside the function (planner.physics.rim.nearest_expr): no Python runs per configuration, so
a call costs casadi's call overhead (tens of µs) instead of Pinocchio's kinematics and
the numpy that feeds the compiled statics. It is what the bridge evaluates on every
command before the robot gets it (bridge.verify.Predictor); tests/planner/test_balance.py
holds it to `Checker.held` on both robots.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from planner.model import Kinematics, Robot
from planner.physics import rim, statics
from planner.physics.contact import SupportCandidate, held
from planner.scene import Scene


class Balance:
    """`balance(q, gamma)` → (the ZMP (2,) m, lost (k,) bool), for one robot, scene and candidate set."""

    def __init__(self, robot: Robot, scene: Scene, candidates: list[SupportCandidate]):
        self.k = len(candidates)
        q, gamma = ca.SX.sym("q", robot.nq), ca.SX.sym("gamma", self.k)
        kin = Kinematics(robot, q)
        hands = [kin.frame(robot.frame_id(arm.palm)).p for arm in scene.arms]
        h_c = statics.hand_wrenches(hands, (hands[0] + hands[1]) / 2, scene.object_wrench)
        supports, lost = [], []
        for k, c in enumerate(candidates):
            joint = kin.joints[c.joint]
            psi = rim.nearest_expr(c, joint.R, joint.p) if c.extra else None
            support, gone = held(c.geometry(joint.R, joint.p, kin.joint_axis_world(c.joint), psi), gamma[k])
            supports.append(support)
            lost.append(gone)
        zmp = statics.zmp(kin.com(), robot.mass, scene.gravity, statics.on_robot(hands, h_c) + supports)
        self.fun = ca.Function("balance", [ca.vertcat(q, gamma)], [ca.vertcat(zmp, *lost)])
        # casadi's buffer call reads and writes these arrays in place: 9 µs a call on Valkyrie
        # where converting to and from DM costs 26 µs. One instance per thread, then.
        self.n = robot.nq
        self._in, self._out = np.zeros(robot.nq + self.k), np.zeros(2 + self.k)
        buffer, self._eval = self.fun.buffer()
        buffer.set_arg(0, memoryview(self._in))
        buffer.set_res(0, memoryview(self._out))
        self._buffer = buffer  # the views live as long as it does

    def __call__(self, q: np.ndarray, gamma: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        self._in[: self.n], self._in[self.n :] = q, gamma
        self._eval()
        return self._out[:2].copy(), self._out[2:] > 0.5
