"""The wall between the robot and the glovebox: which points of each arm stay behind it, which in front."""

from __future__ import annotations

from dataclasses import dataclass

from planner.model import Robot
from planner.physics.arms import link_of
from planner.scene import Scene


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
    """The wall is crossed only by the support link: joints before it behind, after it in front.

    For spatial arms the rim rows keep the forearm's own crossing on its mesh (so the
    elbow is behind the wall and the wrist in front, planner.physics.rim); what is left is each
    grasp point, the bar's radius in front of the wall.
    """
    model = robot.model
    out = []
    if not robot.planar:
        for arm, chain in zip(scene.arms, chains):
            out.append(WallRule(f"{arm.palm} in front of the wall", None, chain.palm, -1.0, scene.object_radius))
        return out
    for arm, chain in zip(scene.arms, chains):
        support = robot.link_joint(arm.support_link)
        joints = list(model.supports[chain.palm_joint][1:])
        for j in joints[1:]:  # the shoulder is fixed to the pelvis
            link = model.frames[model.getFrameId(model.names[j])].name
            if j <= support:  # the link ending at joint j is behind the wall
                out.append(WallRule(f"{link} behind the wall", j, None, 1.0, robot.radius(link_of(robot, model.parents[j]))))
            else:  # the one starting there, in front
                out.append(WallRule(f"{link} in front of the wall", j, None, -1.0, robot.radius(link_of(robot, j))))
        radius = robot.radius(link_of(robot, chain.palm_joint))
        out.append(WallRule(f"{arm.palm} in front of the wall", None, chain.palm, -1.0, radius))
    return out
