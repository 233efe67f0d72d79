"""The grasp: how the two hands hold the bar, which the NLP's grasp rows keep."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from planner.model.robot import Robot
from planner.scene import Scene


@dataclass(frozen=True)
class Grasp:
    """How the two grasp frames hold the bar: what the NLP's grasp rows keep.

    Attributes:
        length: m, the bar's length between the grasp points (the planar hold keeps it).
        position: (3,) m, the right grasp frame's origin in the left one's frame.
        rotation: (3, 3), the right grasp frame's rotation in the left one's.
    """

    length: float
    position: np.ndarray
    rotation: np.ndarray

    def reference(self, planar: bool) -> np.ndarray:
        """The grasp rows' parameters: [L] (planar) or [ᴸp_R⁰, ᴸR_R⁰ column-major] (the weld)."""
        if planar:
            return np.array([self.length])
        return np.concatenate([self.position, self.rotation.ravel(order="F")])

    def error(self, left: pin.SE3, right: pin.SE3, planar: bool) -> float:
        """How far the grasp frames at (left, right) are from this hold: m (planar), or ‖log6‖ (the weld)."""
        if planar:
            return abs(float(np.linalg.norm(right.translation[:2] - left.translation[:2])) - self.length)
        held = pin.SE3(self.rotation, self.position)
        return float(np.linalg.norm(pin.log6(held.inverse() * (left.inverse() * right)).vector))


def grasp_at(robot: Robot, scene: Scene, q: np.ndarray) -> Grasp:
    """The hold of configuration q: the grasp frames' relative pose there, and the scene's bar length."""
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, np.asarray(q, dtype=float))
    left, right = (data.oMf[robot.frame_id(arm.palm)] for arm in scene.arms)
    rel = left.inverse() * right
    return Grasp(scene.object_length, np.array(rel.translation), np.array(rel.rotation))
