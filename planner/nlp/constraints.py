"""The rows of a waypoint's NLP (Eq. 6) that the initial grasp shares: grasp, contact, wall.

Each row is a casadi expression with its bounds and a name; the names are what a
failed waypoint's reason and a binding constraint are told in.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import pinocchio as pin

from planner import contact
from planner.errors import ModelError
from planner.kinematics import Kinematics
from planner.model import Robot
from planner.scene import Scene


@dataclass(frozen=True)
class ArmChain:
    """One arm as the NLP sees it: its palm frame, the joint carrying it, and its candidates."""

    name: str
    palm: int  # frame id
    palm_joint: int
    q_index: np.ndarray  # indices of the arm's joints in q
    candidates: tuple[int, ...]  # indices into the candidate list


def arm_chains(robot: Robot, scene: Scene, candidates: list[contact.Candidate]) -> list[ArmChain]:
    chains = []
    for arm in scene.arms:
        palm = robot.frame_id(arm.palm)
        joint = robot.model.frames[palm].parentJoint
        q_index = np.array([robot.model.joints[j].idx_q for j in robot.model.supports[joint][1:]])
        cands = tuple(i for i, c in enumerate(candidates) if c.arm == arm.name)
        chains.append(ArmChain(arm.name, palm, joint, q_index, cands))
    return chains


@dataclass
class Constraint:
    """Rows of g with their bounds, and a name per row for failure reasons."""

    rows: list = field(default_factory=list)
    lb: list = field(default_factory=list)
    ub: list = field(default_factory=list)
    names: list = field(default_factory=list)

    def add(self, expr, lb: float, ub: float, name: str):
        self.rows.append(expr)
        self.lb.append(lb)
        self.ub.append(ub)
        self.names.append(name)


@dataclass(frozen=True)
class WallRule:
    """One point of an arm against the wall plane y = wall_y: the clearance σ (wall_y − y) − ρ ≥ 0.

    Attributes:
        name: in words, e.g. "left_elbow behind the wall".
        joint: the joint whose origin it is, or None for a frame.
        frame: the frame whose origin it is (the palm), or None.
        side: +1 behind the wall (y ≤ wall_y − ρ), −1 in front (y ≥ wall_y + ρ).
        radius: ρ (m), of the link there.
    """

    name: str
    joint: int | None
    frame: int | None
    side: float
    radius: float

    def clearance(self, y, wall_y: float):
        """m, ≥ 0 when the rule holds: y is the point's y (casadi or a number)."""
        return self.side * (wall_y - y) - self.radius


def wall_rules(robot: Robot, scene: Scene, chains) -> list[WallRule]:
    """The wall is crossed only by the support link: joints before it behind, after it in front."""
    model = robot.model
    out = []
    for arm, chain in zip(scene.arms, chains):
        support = robot.link_joint(arm.support_link)
        joints = list(model.supports[chain.palm_joint][1:])
        for j in joints[1:]:  # the shoulder is fixed to the pelvis
            link = model.frames[model.getFrameId(model.names[j])].name
            if j <= support:  # the link ending at joint j is behind the wall
                out.append(WallRule(f"{link} behind the wall", j, None, 1.0, robot.radius(_link_of(robot, model.parents[j]))))
            else:  # the one starting there, in front
                out.append(WallRule(f"{link} in front of the wall", j, None, -1.0, robot.radius(_link_of(robot, j))))
        radius = robot.radius(_link_of(robot, chain.palm_joint))
        out.append(WallRule(f"{arm.palm} in front of the wall", None, chain.palm, -1.0, radius))
    return out


def wall_rows(robot: Robot, scene: Scene, kin: Kinematics, chains, cons: Constraint) -> None:
    """The wall rules as rows: clearance ≥ 0."""
    for rule in wall_rules(robot, scene, chains):
        y = kin.joints[rule.joint].p[1] if rule.joint is not None else kin.frame(rule.frame).p[1]
        cons.add(rule.clearance(y, scene.wall_y), 0.0, ca.inf, rule.name)


def _link_of(robot: Robot, joint: int) -> str:
    """The URDF link moved by `joint` (the body frame attached to it)."""
    model = robot.model
    for f in model.frames:
        if f.parentJoint == joint and f.type == pin.FrameType.BODY and f.name in robot.link_radius:
            return f.name
    raise ModelError(f"joint {model.names[joint]!r} moves no link with a collision cylinder")


def contact_rows(kin: Kinematics, candidates, cons: Constraint | None) -> list[contact.ContactGeometry]:
    """φ and t rows per candidate; returns their geometry for the force terms."""
    geos = []
    for c in candidates:
        geo = contact.geometry(c, kin.joints[c.joint].R, kin.joints[c.joint].p, kin.joint_axis_world(c.joint))
        geos.append(geo)
        if cons is not None:
            cons.add(geo.phi, 0.0, ca.inf, f"phi {c.name}")
            cons.add(geo.t, 0.0, 1.0, f"contact on link {c.name}")
    return geos


def grasp_error(kin: Kinematics, chains, length) -> ca.SX:
    """g(q) = (‖p_h2 − p_h1‖² − L²) / 2L: the palms stay the bar's length apart.

    As in the paper's 2.5D model, each hand holds its end of the bar at a point and
    may turn about the vertical there; the bar's own yaw is free.
    """
    h1, h2 = kin.frame(chains[0].palm).p, kin.frame(chains[1].palm).p
    return (ca.sumsqr(h2[:2] - h1[:2]) - length**2) / (2 * length)
