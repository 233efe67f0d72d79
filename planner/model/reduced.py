"""A robot built from a URDF by locking joints: NASA's Valkyrie standing at the glovebox.

A reduction file (assets/robots/valkyrie.toml) names the URDF (in an installed Python
package, so the repository carries none of its files), the joints that move, the
values the others are locked at, the links whose collision boxes are the soles, and
the frames to add. From it:

1. The URDF is read with a floating base (Pinocchio's FreeFlyer) and its collision
   geometry with the package's meshes.
2. Every locked joint takes its value (the standing crouch), or 0, or the end of its
   range nearest 0.
3. The base is placed so that the soles lie flat on z = 0 with the centroid of their
   hull at the origin, turned by `heading_deg` about z (Valkyrie's +x forward becomes
   the product's +y): the bottoms of the sole boxes, computed, not typed.
4. `pinocchio.buildReducedModel` locks the base and every joint but the free ones:
   their bodies merge into the universe, whose inertia `Robot.com` counts, so the
   reduced model keeps the whole robot's 135.9 kg and its CoM.
5. The support polygon is the convex hull of the soles' bottom corners; the grasp
   frames are added at the centroids the file names (planner.model.robot for the capsules).

For Valkyrie this gives 14 joints (7 per arm) and, arms at 0, the CoM at z = 1.114 m;
the shoulders at z = 1.450 m; the soles' hull 0.435 m wide and 0.270 m deep (one sole's
length: the inscribed circle has r = 0.135 m); the forearm a capsule of ρ = 0.0691 m
about the ForearmYaw axis, from its joint to the WristRoll joint 0.2871 m along it.
"""

from __future__ import annotations

import importlib
import math
import tomllib
from pathlib import Path

import numpy as np
import pinocchio as pin

from planner.errors import ModelError
from planner.model.robot import Robot, capsules, checked
from planner.scene import centroid, hull

#: m: the sole corners must lie this flat on z = 0 after the base is placed
FLAT = 1e-9


def load_reduced(path: Path) -> Robot:
    """The robot of a reduction file (module docstring)."""
    where = path.name
    try:
        spec = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ModelError(f"{where} is not valid TOML: {exc}") from exc
    urdf, dirs = _urdf(_table(spec, "urdf", where), where)
    try:
        full = pin.buildModelFromUrdf(str(urdf), pin.JointModelFreeFlyer())
        geometry = pin.buildGeomFromUrdf(full, str(urdf), pin.COLLISION, package_dirs=[str(d) for d in dirs])
    except (RuntimeError, ValueError) as exc:
        raise ModelError(f"Pinocchio could not read {urdf}: {exc}") from exc
    q = _posture(full, _table(spec, "locked", where), where)
    soles = [_sole(full, geometry, link, where) for link in _table(spec, "soles", where).get("links", [])]
    if not soles:
        raise ModelError(f"{where}: [soles] links must name the feet whose collision boxes are the soles")
    heading = math.radians(float(_table(spec, "base", where).get("heading_deg", 0.0)))
    q = _stand(full, q, soles, heading)
    free = list(_table(spec, "joints", where).get("free", []))
    unknown = [n for n in free if not full.existJointName(n)]
    if not free or unknown:
        raise ModelError(f"{where}: [joints] free must list the URDF's joints that move; unknown: {unknown or 'none given'}")
    lock = [j for j in range(1, full.njoints) if full.names[j] not in free]
    model, reduced_geometry = pin.buildReducedModel(full, geometry, lock, q)
    for name, frame in spec.get("frames", {}).items():
        _add_frame(full, model, name, frame, where)
    corners = np.vstack([_corners(full, q, *s) for s in soles])
    radii, spans = capsules(model, reduced_geometry)
    base = pin.XYZQUATToSE3(q[:7]).homogeneous
    locked = {full.names[j]: float(q[full.joints[j].idx_q]) for j in lock if j > 1 and full.joints[j].nq == 1}
    return checked(
        Robot(
            model=model,
            urdf=urdf,
            link_radius=radii,
            link_span=spans,
            support_polygon=hull(corners[:, :2]),
            package_dirs=tuple(dirs),
            base=base,
            locked=locked,
            description=path,
        )
    )


def _table(spec: dict, key: str, where: str) -> dict:
    if not isinstance(spec.get(key), dict):
        raise ModelError(f"{where}: missing table [{key}]")
    return spec[key]


def _urdf(table: dict, where: str) -> tuple[Path, list[Path]]:
    """The URDF and its package directories, inside the installed package that ships them."""
    package = table.get("package")
    try:
        module = importlib.import_module(package)
    except ImportError:
        raise ModelError(
            f"{where} needs the Python package {package!r}, which ships the robot's URDF and meshes: "
            "pip install '.[valkyrie]' (rtb-data 1.1.0, 116 MB)"
        ) from None
    root = Path(module.__file__).parent
    urdf = root / table["path"]
    if not urdf.is_file():
        raise ModelError(f"{where}: {package} has no {table['path']}; the extra pins rtb-data==1.1.0")
    return urdf, [root / d for d in table.get("package_dirs", [])]


def _posture(full: pin.Model, values: dict, where: str) -> np.ndarray:
    """The locked posture: the named values, every other joint at 0 or the end of its range nearest 0."""
    q = pin.neutral(full)
    for j in range(2, full.njoints):  # 1 is the floating base
        joint = full.joints[j]
        if joint.nq == 1:
            q[joint.idx_q] = np.clip(0.0, full.lowerPositionLimit[joint.idx_q], full.upperPositionLimit[joint.idx_q])
    for name, value in values.items():
        if not full.existJointName(name):
            raise ModelError(f"{where}: [locked] names {name!r}, which is not a joint of the URDF")
        q[full.joints[full.getJointId(name)].idx_q] = float(value)
    return q


def _sole(full: pin.Model, geometry: pin.GeometryModel, link: str, where: str) -> tuple[int, pin.SE3, np.ndarray]:
    """(frame id, box placement in its joint frame, half sizes) of a foot's collision box."""
    if not full.existFrame(link):
        raise ModelError(f"{where}: [soles] names {link!r}, which is not a link of the URDF")
    frame = full.getFrameId(link)
    for obj in geometry.geometryObjects:
        if obj.parentFrame == frame and hasattr(obj.geometry, "halfSide"):
            return frame, obj.placement, np.asarray(obj.geometry.halfSide, dtype=float)
    raise ModelError(f"{where}: link {link!r} has no collision <box> for a sole")


def _corners(full: pin.Model, q: np.ndarray, frame: int, box: pin.SE3, half: np.ndarray) -> np.ndarray:
    """(4, 3) m: the bottom corners of a sole box in the world at q."""
    data = full.createData()
    pin.framesForwardKinematics(full, data, q)
    joint = full.frames[frame].parentJoint
    M = data.oMi[joint] * box  # the box's placement is in its joint's frame
    return np.array([M.act(np.array([sx * half[0], sy * half[1], -half[2]])) for sx in (-1, 1) for sy in (-1, 1)])


def _stand(full: pin.Model, q: np.ndarray, soles, heading: float) -> np.ndarray:
    """q with the floating base placed: soles flat on z = 0, their hull centred on the origin, turned by heading."""
    q = q.copy()
    q[3:7] = [0.0, 0.0, math.sin(heading / 2), math.cos(heading / 2)]
    corners = np.vstack([_corners(full, q, *s) for s in soles])
    if np.ptp(corners[:, 2]) > FLAT:
        raise ModelError("the soles are not level at the locked posture: lock the legs so the sole boxes are parallel")
    q[:2] -= centroid(hull(corners[:, :2]))
    q[2] -= corners[:, 2].mean()
    return q


def _add_frame(full: pin.Model, model: pin.Model, name: str, spec: dict, where: str) -> None:
    """A frame on `parent`'s joint, with its rotation, at the centroid of the named joints' origins."""
    parent = spec.get("parent", "")
    if not model.existFrame(parent):
        raise ModelError(f"{where}: frame {name!r}: its parent {parent!r} is not a link of the reduced robot")
    pid = model.getFrameId(parent)
    link = model.frames[pid]
    joint_name = model.names[link.parentJoint]
    points = []
    for j in spec.get("centroid_of", []):
        if not full.existJointName(j) or full.names[full.parents[full.getJointId(j)]] != joint_name:
            raise ModelError(f"{where}: frame {name!r}: {j!r} must be a joint whose parent joint is {joint_name!r}")
        points.append(np.array(full.jointPlacements[full.getJointId(j)].translation))
    if not points:
        raise ModelError(f"{where}: frame {name!r} needs centroid_of, the joints whose origins it is centred on")
    placement = pin.SE3(np.asarray(link.placement.rotation), np.mean(points, axis=0))  # both in the joint's frame
    model.addFrame(pin.Frame(name, link.parentJoint, pid, placement, pin.FrameType.OP_FRAME))
