"""The engine's world: the robot, the bar and the glovebox as MuJoCo bodies, from the URDF and the scene file.

Nothing here is the planner's model of contact. What is shared is only what the files say:
the URDF (its collision shapes, masses and limits), the joints that move and where the
others are locked, the grasp frames, and the scene's geometry. From them:

- **The robot stands on its soles.** A free joint at the URDF's root (the pelvis), placed
  where the robot file stands it. Every joint that does not move is removed, its child body
  welded to its parent at the locked angle: the legs and torso are rigid, as stiff position
  servos hold them on a real Valkyrie, and the engine steps 14 joints, not 59 (the step's
  cost, measured in shared/notes/physics.md: 30-58 µs against 76-113). Valkyrie's soles are
  its feet's collision boxes; the paper's robot has no feet in its URDF, so its sole is a
  plate on the scene's support polygon (and the pelvis block, which the URDF says is for
  display, collides with nothing).
- **The arms are torque-driven**: one motor per free joint, limited to the URDF's effort.
- **The bar is a free body**: a solid cylinder of the scene's length and radius and the
  given mass, held at each grasp frame by an equality constraint, so its weight reaches the
  robot through the hands: a weld for Valkyrie, whose grasp keeps the hands' relative pose;
  a ball joint (MuJoCo's connect) for the paper's planar arms, whose grasp keeps only the
  grasp points' distance, the hands turning about the bar's ends.
- **The ports are geometry**: a round port's ring, PORT_SEGMENTS capsules of the scene's
  lip radius on a circle whose inner side is the port's radius; a 2.5D port's two edges,
  posts of that radius whose inner side is the edge; the wall, boxes around the ports,
  as thick as a lip.
- The robot collides with the floor, the ports and the wall, through its URDF collision
  geometry (MuJoCo collides a mesh as its convex hull); not with itself, as the planner has
  no self-collision either, and the hulls of neighbouring links overlap at their joints.
  The bar collides with the world, not with the hands that hold it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from bridge.engine.meshes import Readable, readable
from bridge.errors import BridgeError
from planner.model import Robot
from planner.scene import Scene

#: capsules per round port's ring: their chords leave the inner side at most R(1 − cos(π/N)) = 0.2 mm out
PORT_SEGMENTS = 48
#: m: the paper robot's sole plate (its bottom is what touches; any thickness would do)
SOLE_PLATE = 0.01
#: m: about the floor contact's own give under the robot's weight (MuJoCo's soft contact), so the start is at rest
SOLE_SINK = 1e-4
#: collision bits: the world (floor, ports, wall), the robot, the bar; each collides only with the world
WORLD, ROBOT, BAR = 1, 2, 4
#: friction's impedance over the normal's (MuJoCo's impratio): 10, as MuJoCo advises against slip, so a sole
#: or a forearm under a steady tangential load stays put instead of creeping
IMPRATIO = 10.0
#: the weld's time constant, s: two steps, MuJoCo's stiffest stable choice, so the grasp gives little
WELD_TIMECONST = 0.002


@dataclass(frozen=True)
class EngineModel:
    """The compiled engine world, and where each thing the backend measures is in it.

    Attributes:
        model: MuJoCo's model, timestep 1 ms.
        qpos0: (nq,) the start: the robot at the world's initial grasp, the bar in its hands.
        qpos: (n,) indices into qpos of the free joints, in the planner's joint order.
        dof: (n,) indices into qvel of the same joints.
        effort: (n,) N·m, the URDF's effort limits (the motors' ranges).
        base: the root body (free joint).
        bar: the bar's body.
        grasps: (2,) the hands' grasp sites (left, right).
        floor: the floor's geom.
        supports: per support candidate: (the bodies of its link, the geoms of its rim or edge).
        readable: the URDF as MuJoCo read it (bridge.engine.meshes).
    """

    model: mujoco.MjModel
    qpos0: np.ndarray
    qpos: np.ndarray
    dof: np.ndarray
    effort: np.ndarray
    base: int
    bar: int
    grasps: tuple[int, int]
    floor: int
    supports: tuple[tuple[frozenset[int], frozenset[int]], ...]
    readable: Readable


def _quat(axis: np.ndarray, angle: float) -> np.ndarray:
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    return np.concatenate([[math.cos(angle / 2)], math.sin(angle / 2) * axis])


def _mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, np.asarray(a, float), np.asarray(b, float))
    return out


def _lock(spec: mujoco.MjSpec, moving: set[str], locked: dict[str, float]) -> None:
    """Remove every joint that does not move, welding its body to its parent at the locked angle."""
    for joint in list(spec.joints):
        if joint.name in moving:
            continue
        if joint.type != mujoco.mjtJoint.mjJNT_HINGE:
            raise BridgeError(f"joint {joint.name!r} is not revolute; only revolute joints can be locked here")
        body = joint.parent
        angle = float(locked.get(joint.name, 0.0))
        turn = _quat(joint.axis, angle)
        # a rotation about the joint's own axis through its anchor (the body frame's point joint.pos)
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, turn)
        anchor = np.asarray(joint.pos, float)
        shift = anchor - R.reshape(3, 3) @ anchor
        Rb = np.zeros(9)
        mujoco.mju_quat2Mat(Rb, np.asarray(body.quat, float))
        body.pos = np.asarray(body.pos, float) + Rb.reshape(3, 3) @ shift
        body.quat = _mul(body.quat, turn)
        spec.delete(joint)


def _capsule(body, a: np.ndarray, b: np.ndarray, radius: float, name: str, friction: float) -> None:
    body.add_geom(
        name=name,
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        fromto=np.concatenate([a, b]),
        size=[radius, 0, 0],
        contype=WORLD,
        conaffinity=ROBOT | BAR,
        friction=[friction, 0.005, 0.0001],
        priority=1,  # its friction, not the larger of the two (MuJoCo's default), decides
    )


def _box(body, lo: np.ndarray, hi: np.ndarray, name: str) -> None:
    body.add_geom(
        name=name,
        type=mujoco.mjtGeom.mjGEOM_BOX,
        pos=(lo + hi) / 2,
        size=(hi - lo) / 2,
        contype=WORLD,
        conaffinity=ROBOT | BAR,
    )


def _wall(spec: mujoco.MjSpec, scene: Scene, holes: list[tuple[float, float, float, float]]) -> None:
    """The wall's panel (scene's wall_x × wall_z at wall_y, a lip's diameter thick), less the ports' holes
    (x0, x1, z0, z1): boxes between the holes' edges."""
    t = scene.port_lip
    x_cuts = sorted({*scene.wall_x.tolist(), *[h[0] for h in holes], *[h[1] for h in holes]})
    k = 0
    for x0, x1 in zip(x_cuts[:-1], x_cuts[1:]):
        xm = (x0 + x1) / 2
        z_cuts = [float(scene.wall_z[0])]
        for h in sorted((h for h in holes if h[0] <= xm <= h[1]), key=lambda h: h[2]):
            z_cuts += [h[2], h[3]]
        z_cuts.append(float(scene.wall_z[1]))
        for z0, z1 in zip(z_cuts[0::2], z_cuts[1::2]):
            if z1 - z0 > 1e-9 and x1 - x0 > 1e-9:
                lo, hi = np.array([x0, scene.wall_y - t, z0]), np.array([x1, scene.wall_y + t, z1])
                _box(spec.worldbody, lo, hi, f"wall#{k}")
                k += 1


def _ports(spec: mujoco.MjSpec, scene: Scene, friction: float) -> dict[str, list[str]]:
    """The ports' rings or edge posts, and the wall around them; the geoms' names, by port edge or rim
    ("left.rim", "left.right_edge")."""
    lip, y = scene.port_lip, scene.wall_y
    names: dict[str, list[str]] = {}
    holes = []
    for port in scene.ports.values():
        if port.round:
            r = port.radius + lip  # the capsules' axis circle: its inner side is the port's radius
            c = np.array([port.center_x, y, port.center_z])
            ring = []
            for i in range(PORT_SEGMENTS):
                a0, a1 = (2 * math.pi * i / PORT_SEGMENTS, 2 * math.pi * (i + 1) / PORT_SEGMENTS)
                p0 = c + r * np.array([math.cos(a0), 0.0, math.sin(a0)])
                p1 = c + r * np.array([math.cos(a1), 0.0, math.sin(a1)])
                ring.append(f"{port.name}.rim#{i}")
                _capsule(spec.worldbody, p0, p1, lip, ring[-1], friction)
            names[f"{port.name}.rim"] = ring
            outer = port.radius + 2 * lip
            holes.append((port.center_x - outer, port.center_x + outer, port.center_z - outer, port.center_z + outer))
        else:
            for edge, x in port.edges().items():
                out = -1.0 if edge == "left_edge" else 1.0  # the post stands outside the opening
                px = x + out * lip
                a, b = np.array([px, y, scene.wall_z[0]]), np.array([px, y, scene.wall_z[1]])
                names[f"{port.name}.{edge}"] = [f"{port.name}.{edge}"]
                _capsule(spec.worldbody, a, b, lip, f"{port.name}.{edge}", friction)
            lo, hi = port.center_x - port.radius - 2 * lip, port.center_x + port.radius + 2 * lip
            holes.append((lo, hi, float(scene.wall_z[0]), float(scene.wall_z[1])))
    _wall(spec, scene, holes)
    return names


def _sole_plate(body, polygon: np.ndarray, spec: mujoco.MjSpec) -> None:
    """A plate on the support polygon (a convex prism), for a robot with no feet in its URDF."""
    bottom = np.column_stack([polygon, np.zeros(len(polygon))])
    top = bottom + [0.0, 0.0, SOLE_PLATE]
    spec.add_mesh(name="sole_plate", uservert=np.vstack([bottom, top]).ravel().tolist())
    body.add_geom(name="sole", type=mujoco.mjtGeom.mjGEOM_MESH, meshname="sole_plate", contype=ROBOT, conaffinity=WORLD)


def _bar(spec: mujoco.MjSpec, scene: Scene, mass: float):
    """The bar: a free solid cylinder along its body's x, of the scene's length and radius and this mass."""
    length, radius = scene.object_length, scene.object_radius
    if radius is None:
        raise BridgeError(f"{scene.path.name}: [object] radius is needed for the bar's shape in the physics engine")
    bar = spec.worldbody.add_body(name="bar")
    bar.add_freejoint(name="bar")
    i_axis, i_perp = mass * radius**2 / 2, mass * (3 * radius**2 + length**2) / 12
    bar.explicitinertial = True
    bar.mass, bar.ipos, bar.inertia = mass, [0, 0, 0], [i_axis, i_perp, i_perp]
    bar.add_geom(
        name="bar",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[radius, length / 2, 0],
        quat=_quat([0, 1, 0], math.pi / 2),  # MuJoCo's cylinder is along z; the bar's axis is its x
        contype=BAR,
        conaffinity=WORLD,
        mass=0.0,
        density=0.0,
    )
    return bar


def build(
    robot: Robot,
    scene: Scene,
    q_start: np.ndarray,
    candidates,
    bar_mass: float,
    supports: bool = True,
    port_friction: float = 0.2,
) -> EngineModel:
    """The engine's world (module docstring), the robot at q_start with the bar in its hands.

    candidates: the support candidates, by name ("left_arm/left_port.rim"), arm and link,
    whose measured forces are summed; supports=False leaves out the ports and the wall
    (a test's world: what the robot does without anything to lean on).
    """
    if not math.isfinite(bar_mass) or bar_mass <= 0:
        raise BridgeError(f"bar mass must be a finite number > 0 kg, got {bar_mass!r}")
    source = readable(robot.urdf, robot.package_dirs)
    try:
        spec = mujoco.MjSpec.from_file(str(source.urdf))
    except ValueError as exc:
        raise BridgeError(f"MuJoCo cannot read {source.urdf} (from {robot.urdf}): {exc}") from exc
    spec.compiler.fusestatic = False  # the bodies keep their URDF names: the backend finds links by them
    spec.option.timestep = 0.001
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = IMPRATIO
    spec.option.gravity = np.asarray(scene.gravity, float)
    moving = set(robot.joint_names)
    missing = moving - {j.name for j in spec.joints}
    if missing:
        raise BridgeError(f"the URDF as MuJoCo reads it has no joints {sorted(missing)}")
    _lock(spec, moving, robot.locked)
    roots = list(spec.worldbody.bodies)
    if len(roots) != 1:
        raise BridgeError(f"the URDF must have one root link; MuJoCo reads {[b.name for b in roots]}")
    root = roots[0]
    for body in spec.bodies:
        for i, geom in enumerate(body.geoms):
            geom.name = geom.name or f"{body.name}#{i}"
            geom.contype, geom.conaffinity = ROBOT, WORLD
    if robot.support_polygon is None:  # no feet in the URDF: the sole is the scene's polygon
        for geom in root.geoms:
            geom.contype = geom.conaffinity = 0
        _sole_plate(root, scene.support_polygon, spec)
    base = np.asarray(robot.base, float)
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, base[:3, :3].ravel())
    # the soles sink SOLE_SINK into the floor: touching at the start, with their contacts in the first
    # measurement (at exactly 0 MuJoCo lists none, and the ZMP of no ground force is NaN)
    root.pos, root.quat = base[:3, 3] - [0.0, 0.0, SOLE_SINK], q
    root.add_freejoint(name="base")
    spec.worldbody.add_geom(
        name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 1], contype=WORLD, conaffinity=ROBOT | BAR
    )
    port_geoms = _ports(spec, scene, port_friction) if supports else {}
    for joint in spec.joints:
        # a joint stop as stiff as the grasp: MuJoCo's default lets a loaded joint sink 1 mrad past its
        # limit, and a plan from such a start is one the bridge refuses (outside the URDF's range)
        joint.solref_limit = [WELD_TIMECONST, 1.0]
    for name in robot.joint_names:
        k = robot.model.getJointId(name)
        effort = float(robot.model.effortLimit[robot.model.joints[k].idx_v])
        act = spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_motor()
        act.ctrlrange, act.ctrllimited = [-effort, effort], True
    sites = _grasp_sites(spec, robot, scene)
    bar = _bar(spec, scene, bar_mass)
    model = _compile(spec)
    qpos = np.array([model.jnt_qposadr[model.joint(n).id] for n in robot.joint_names])
    dof = np.array([model.jnt_dofadr[model.joint(n).id] for n in robot.joint_names])
    # where the hands are at the start, by the engine's own kinematics: the bar goes between them
    data = mujoco.MjData(model)
    data.qpos[qpos] = q_start
    mujoco.mj_kinematics(model, data)
    ends = [np.array(data.site(s).xpos) for s in sites]
    frames = [np.array(data.site(s).xmat).reshape(3, 3) for s in sites]
    centre, axis = (ends[0] + ends[1]) / 2, ends[1] - ends[0]
    if abs(np.linalg.norm(axis) - scene.object_length) > 0.01:
        raise BridgeError(
            f"the hands are {np.linalg.norm(axis):.3f} m apart at the start in the engine; the bar is {scene.object_length} m"
        )
    R = _bar_frame(axis)
    bq = np.zeros(4)
    mujoco.mju_mat2Quat(bq, R.ravel())
    bar.pos, bar.quat = centre, bq
    for end, frame, site in zip(ends, frames, sites):
        fq = np.zeros(4)
        mujoco.mju_mat2Quat(fq, (R.T @ frame).ravel())
        bar.add_site(name=f"bar.{site}", pos=R.T @ (end - centre), quat=fq)
        spec.add_equality(
            name=f"grasp.{site}",
            type=mujoco.mjtEq.mjEQ_CONNECT if robot.planar else mujoco.mjtEq.mjEQ_WELD,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            name1=site,
            name2=f"bar.{site}",
            solref=[WELD_TIMECONST, 1.0],
        )
    model = _compile(spec)
    qpos0 = model.qpos0.copy()
    qpos0[qpos] = q_start
    support_geoms = []
    for cand in candidates:
        key = cand.name.split("/")[-1].replace("_port", "")  # "left_arm/left_port.rim" → "left.rim"
        geoms = frozenset(model.geom(g).id for g in port_geoms.get(key, []))
        support_geoms.append((_link_bodies(model, robot, cand.link), geoms))
    return EngineModel(
        model=model,
        qpos0=qpos0,
        qpos=qpos,
        dof=dof,
        effort=np.array([model.actuator(n).ctrlrange[1] for n in robot.joint_names]),
        base=model.body(root.name).id,
        bar=model.body("bar").id,
        grasps=(model.site(sites[0]).id, model.site(sites[1]).id),
        floor=model.geom("floor").id,
        supports=tuple(support_geoms),
        readable=source,
    )


def _bar_frame(axis: np.ndarray) -> np.ndarray:
    """The bar's rotation: x along its axis (left grasp to right), z as near the world's up as it can be."""
    x = axis / np.linalg.norm(axis)
    z = np.array([0.0, 0.0, 1.0]) - x[2] * x
    z /= np.linalg.norm(z)
    return np.column_stack([x, np.cross(z, x), z])


def _grasp_sites(spec: mujoco.MjSpec, robot: Robot, scene: Scene) -> list[str]:
    """A site at each arm's grasp frame (the robot file's, e.g. Valkyrie's leftGrasp), on the body its joint moves."""
    sites = []
    for arm in scene.arms:
        frame = robot.model.frames[robot.frame_id(arm.palm)]
        joint = robot.model.names[frame.parentJoint]
        body = next(j.parent for j in spec.joints if j.name == joint)
        M = frame.placement  # in the joint's frame, which is the body's
        q = np.zeros(4)
        mujoco.mju_mat2Quat(q, np.asarray(M.rotation).ravel())
        body.add_site(name=arm.palm, pos=np.asarray(M.translation), quat=q)
        sites.append(arm.palm)
    return sites


def _link_bodies(model: mujoco.MjModel, robot: Robot, link: str) -> frozenset[int]:
    """The engine's body of a link, and the bodies welded to it (its jointless children)."""
    frame = robot.model.frames[robot.frame_id(link)]
    top = model.jnt_bodyid[model.joint(robot.model.names[frame.parentJoint]).id]
    bodies = {int(top)}
    for b in range(model.nbody):
        if model.body_jntnum[b] == 0 and model.body_parentid[b] in bodies:
            bodies.add(b)
    return frozenset(bodies)


def _compile(spec: mujoco.MjSpec) -> mujoco.MjModel:
    try:
        return spec.compile()
    except ValueError as exc:
        raise BridgeError(f"MuJoCo cannot compile the glovebox world: {exc}") from exc
