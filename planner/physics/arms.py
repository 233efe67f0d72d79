"""The arms as the planner sees them: each one's palm, the joints that carry it, its support candidates."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from planner.errors import ModelError
from planner.model import Robot
from planner.physics.contact import SupportCandidate
from planner.scene import Scene


@dataclass(frozen=True)
class ArmChain:
    """One arm as the NLP sees it: its palm frame, the joint carrying it, and its candidates."""

    name: str
    palm: int  # frame id
    palm_joint: int
    q_index: np.ndarray  # indices of the arm's joints in q
    candidates: tuple[int, ...]  # indices into the candidate list


def arm_chains(robot: Robot, scene: Scene, candidates: list[SupportCandidate]) -> list[ArmChain]:
    chains = []
    for arm in scene.arms:
        palm = robot.frame_id(arm.palm)
        joint = robot.model.frames[palm].parentJoint
        q_index = np.array([robot.model.joints[j].idx_q for j in robot.model.supports[joint][1:]])
        cands = tuple(i for i, c in enumerate(candidates) if c.arm == arm.name)
        chains.append(ArmChain(arm.name, palm, joint, q_index, cands))
    return chains


def link_of(robot: Robot, joint: int) -> str:
    """The URDF link moved by `joint` (the body frame attached to it)."""
    model = robot.model
    for f in model.frames:
        if f.parentJoint == joint and f.type == pin.FrameType.BODY and f.name in robot.link_radius:
            return f.name
    raise ModelError(f"joint {model.names[joint]!r} moves no link with a collision cylinder")
