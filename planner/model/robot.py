"""The robot model: the URDF loaded by Pinocchio, plus what the planner needs from it.

Two kinds of robot file, one `Robot`:
- a `.urdf` whose every joint moves (the paper's planar robot, assets/robots/valkyrie_planar.urdf);
- a `.toml` that builds a robot from a URDF by locking joints (NASA's Valkyrie,
  assets/robots/valkyrie.toml; planner/reduced.py).

Everything geometric or inertial comes from the URDF: link lengths are Pinocchio's
joint placements, masses its inertias, limits its joint limits. A link is a capsule
about its axis segment, from its joint's origin to its child joint's: its radius is
its collision cylinder's, or for a collision mesh the largest distance of a vertex from
that axis, and the mesh's extent along the axis is where a port's rim can touch it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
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
        model: Pinocchio's model (for a reduced robot, the reduced one: its locked
            bodies are merged into the universe, which `com` and `mass` count).
        urdf: absolute path of the URDF.
        link_radius: m, each link's capsule radius about its axis segment, by link name.
        link_span: m, (s_lo, s_hi): where along that axis, from the link's joint, its
            collision geometry lies (a cylinder's: the whole segment).
        support_polygon: (m, 2) m, counter-clockwise: the hull of the soles, for a
            robot that has feet in its URDF (None: the scene gives the polygon).
        package_dirs: where the URDF's package:// meshes resolve (for a viewer).
        base: (4, 4), where the URDF's root link stands in the world (identity for a fixed base).
        locked: rad, the URDF joints the reduction locked, at their values (a viewer
            poses the full URDF with them and q).
        description: the robot file (.urdf, or the .toml that reduced it).
    """

    model: pin.Model
    urdf: Path
    link_radius: dict[str, float]
    link_span: dict[str, tuple[float, float]] = field(default_factory=dict)
    support_polygon: np.ndarray | None = None
    package_dirs: tuple[Path, ...] = ()
    base: np.ndarray = field(default_factory=lambda: np.eye(4))
    locked: dict[str, float] = field(default_factory=dict)
    description: Path | None = None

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

    def span(self, link: str) -> tuple[float, float]:
        """(s_lo, s_hi) m along the link's axis from its joint: where its collision geometry is."""
        try:
            return self.link_span[link]
        except KeyError:
            raise ModelError(f"link {link!r} has no collision geometry about its axis in {self.urdf.name}") from None

    @cached_property
    def planar(self) -> bool:
        """Every joint turns about +z in one horizontal plane: the paper's 2.5D robot.

        It decides the contact model (planner.physics.contact: a port's two edges in the arm
        plane; otherwise planner.physics.rim: its round rim) and the grasp (the palms a bar's
        length apart in the plane; otherwise a 6-D weld).
        """
        try:
            return self.arm_height is not None
        except ModelError:
            return False

    def full_configuration(self, q: np.ndarray) -> dict[str, float]:
        """rad by URDF joint name: q for the joints that move, the locked ones' values for the rest."""
        return {**self.locked, **dict(zip(self.joint_names, np.asarray(q, dtype=float).tolist()))}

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


def checked(robot: Robot) -> Robot:
    """The robot, if every joint is revolute with a positive effort limit."""
    model = robot.model
    for j in range(1, model.njoints):
        kind = model.joints[j].shortname()
        if kind not in _REVOLUTE:
            raise ModelError(f"joint {model.names[j]!r} is {kind}; the planner handles revolute joints only")
    if not np.all(np.isfinite(robot.effort_limit)) or np.any(robot.effort_limit <= 0):
        raise ModelError(f"every joint of {robot.urdf.name} needs a positive <limit effort=...>")
    return robot


def capsules(model: pin.Model, geometry: pin.GeometryModel) -> tuple[dict[str, float], dict[str, tuple[float, float]]]:
    """Each link's capsule about its axis segment [joint origin, child joint origin] (in its joint frame).

    A collision cylinder gives its radius, and the whole segment as its span. A
    collision mesh gives the largest distance ρ of a vertex from the axis line, and
    the vertices' extent [s_lo, s_hi] along it: for Valkyrie's forearm ρ = 0.0691 m
    and [0.0567, 0.2698] m of its 0.2871 m axis. A link whose joint has no single
    child joint has no axis segment, and a mesh there is skipped (a cylinder keeps its radius).
    """
    radii: dict[str, float] = {}
    spans: dict[str, tuple[float, float]] = {}
    children: dict[int, list[int]] = {}
    for j in range(1, model.njoints):
        children.setdefault(model.parents[j], []).append(j)
    for obj in geometry.geometryObjects:
        frame = model.frames[obj.parentFrame]
        joint = frame.parentJoint
        kids = children.get(joint, [])
        end = np.array(model.jointPlacements[kids[0]].translation) if len(kids) == 1 else None
        if hasattr(obj.geometry, "radius") and not hasattr(obj.geometry, "vertices"):
            radii[frame.name] = float(obj.geometry.radius)
            if end is not None:
                spans[frame.name] = (0.0, float(np.linalg.norm(end)))
        elif hasattr(obj.geometry, "vertices") and end is not None and np.linalg.norm(end) > 0 and joint > 0:
            u = end / np.linalg.norm(end)
            M = obj.placement  # the mesh in its joint's frame
            v = np.asarray(obj.geometry.vertices()) @ np.asarray(M.rotation).T + np.asarray(M.translation)
            s = v @ u
            radii[frame.name] = float(np.linalg.norm(v - np.outer(s, u), axis=1).max())
            spans[frame.name] = (float(s.min()), float(s.max()))
    return radii, spans
