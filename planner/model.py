"""The robot model: the URDF loaded by Pinocchio, plus what the planner needs from it.

Everything geometric or inertial comes from the URDF: link lengths are Pinocchio's
joint placements, masses its inertias, limits its joint limits, and link radii the
radii of the links' collision cylinders.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
import pinocchio as pin

from planner.errors import ModelError

_AXES = {"JointModelRX": (1.0, 0.0, 0.0), "JointModelRY": (0.0, 1.0, 0.0), "JointModelRZ": (0.0, 0.0, 1.0)}
_REVOLUTE = {*_AXES, "JointModelRevoluteUnaligned"}


def joint_axis(joint: pin.JointModel) -> np.ndarray:
    """A revolute joint's axis in its own frame."""
    kind = joint.shortname()
    if kind in _AXES:
        return np.array(_AXES[kind])
    return np.asarray(joint.extract().axis, dtype=float)


@dataclass(frozen=True)
class Robot:
    """A fixed-base robot with revolute joints, read from a URDF.

    Attributes:
        model: Pinocchio's model.
        urdf: absolute path of the URDF.
        link_radius: radius of each link's collision cylinder, by link name.
    """

    model: pin.Model
    urdf: Path
    link_radius: dict[str, float]

    @property
    def nq(self) -> int:
        return self.model.nq

    @property
    def joint_names(self) -> list[str]:
        """Joint names in the order of q and tau."""
        return [self.model.names[i] for i in range(1, self.model.njoints)]

    @cached_property
    def mass(self) -> float:
        """Total mass, the fixed base included (see `com`)."""
        return float(sum(inertia.mass for inertia in self.model.inertias))

    @property
    def q_min(self) -> np.ndarray:
        return np.array(self.model.lowerPositionLimit)

    @property
    def q_max(self) -> np.ndarray:
        return np.array(self.model.upperPositionLimit)

    @property
    def effort_limit(self) -> np.ndarray:
        return np.array(self.model.effortLimit)

    def frame_id(self, name: str) -> int:
        if not self.model.existFrame(name):
            raise ModelError(f"frame {name!r} is not in {self.urdf.name}; frames are named after URDF links")
        return self.model.getFrameId(name)

    def link_joint(self, link: str) -> int:
        """The joint that moves `link`."""
        return self.model.frames[self.frame_id(link)].parentJoint

    def child_joint(self, joint: int) -> int:
        """The one joint whose parent is `joint`: it marks the far end of that link."""
        children = [j for j in range(1, self.model.njoints) if self.model.parents[j] == joint]
        if len(children) != 1:
            raise ModelError(
                f"joint {self.model.names[joint]!r} has {len(children)} child joints; a support "
                "link must be a segment between exactly two joints"
            )
        return children[0]

    def link_segment_local(self, link: str) -> tuple[np.ndarray, np.ndarray]:
        """The link's axis segment in its joint frame: from the joint origin to the child joint."""
        joint = self.link_joint(link)
        end = np.array(self.model.jointPlacements[self.child_joint(joint)].translation)
        return np.zeros(3), end

    def radius(self, link: str) -> float:
        try:
            return self.link_radius[link]
        except KeyError:
            raise ModelError(
                f"link {link!r} has no <collision><cylinder> in {self.urdf.name}; the planner needs "
                "its radius for signed distances"
            ) from None

    @cached_property
    def arm_height(self) -> float:
        """The arm plane's height: every joint's origin at q = 0, each turning about +z (checked)."""
        data = self.model.createData()
        pin.forwardKinematics(self.model, data, np.zeros(self.nq))
        joints = range(1, self.model.njoints)
        heights = [float(data.oMi[j].translation[2]) for j in joints]
        axes = [data.oMi[j].rotation @ joint_axis(self.model.joints[j]) for j in joints]
        if max(heights) - min(heights) > 1e-9 or any(abs(a[2] - 1.0) > 1e-9 for a in axes):
            raise ModelError(f"{self.urdf.name}: every arm joint must turn about +z in one horizontal plane")
        return heights[0]

    def point_jacobian(self, data: pin.Data, joint: int, point: np.ndarray) -> np.ndarray:
        """3×n world-aligned Jacobian of a world point carried by `joint`: J_v − [p − o_j]× J_ω.

        Needs computeJointJacobians (and so the joint placements) on data.
        """
        J6 = pin.getJointJacobian(self.model, data, joint, pin.LOCAL_WORLD_ALIGNED)
        return J6[:3] - pin.skew(np.asarray(point) - data.oMi[joint].translation) @ J6[3:]

    def com(self, data: pin.Data, q: np.ndarray) -> np.ndarray:
        """Whole-robot centre of mass, fixed base included.

        Pinocchio folds a fixed base's inertia into the universe body, which
        `pin.centerOfMass` leaves out; the base is most of this robot's mass.
        """
        pin.centerOfMass(self.model, data, q)
        base = self.model.inertias[0]
        moving = float(data.mass[0])
        return (base.mass * np.array(base.lever) + moving * np.array(data.com[0])) / (base.mass + moving)


def load_robot(urdf: str | Path) -> Robot:
    """Load a URDF and check that it is the kind of robot the planner handles."""
    path = Path(urdf)
    if not path.is_file():
        raise ModelError(f"URDF {path} does not exist")
    try:
        model = pin.buildModelFromUrdf(str(path))
        geometry = pin.buildGeomFromUrdf(model, str(path), pin.COLLISION)
    except (RuntimeError, ValueError) as exc:
        raise ModelError(f"Pinocchio could not read {path}: {exc}") from exc
    for j in range(1, model.njoints):
        kind = model.joints[j].shortname()
        if kind not in _REVOLUTE:
            raise ModelError(f"joint {model.names[j]!r} is {kind}; the planner handles revolute joints only")
    radii: dict[str, float] = {}
    for obj in geometry.geometryObjects:
        link = model.frames[obj.parentFrame].name
        if hasattr(obj.geometry, "radius"):
            radii[link] = float(obj.geometry.radius)
    robot = Robot(model=model, urdf=path, link_radius=radii)
    if not np.all(np.isfinite(robot.effort_limit)) or np.any(robot.effort_limit <= 0):
        raise ModelError(f"every joint of {path.name} needs a positive <limit effort=...>")
    return robot
