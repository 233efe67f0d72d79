"""The statics of a waypoint, recomputed from the URDF without the planner's code path (issue 19).

Nothing here imports `planner`: the robot is this module's own Pinocchio model, built from
the URDF that the scene file names (for Valkyrie, its own `pin.buildReducedModel` of rtb-data's
URDF, as assets/robots/valkyrie.toml describes the reduction); the glovebox, the bar and
gravity are read from the scene's TOML; every contact point, normal and Jacobian is derived
here. The tests compare it with the product only where they must: the plan's (q, γ) and the
torque τ it streams are the inputs under test, and joint names and masses a sanity check.

Conventions (those of the issue):
- τ = Jᵀ w, with w what the robot applies on what it touches;
- the equilibrium of a robot standing still, with frictionless supports, is

      τ = τ_g + Σ_k J_kᵀ γ_k + J_hᵀ h,      J_k = n_kᵀ J_S,k  (1 × n),

  τ_g Pinocchio's generalised gravity, n_k the unit direction the robot pushes support k in
  (from its forearm's axis towards the edge or rim point), J_S,k the translational Jacobian
  of a point of the forearm on the normal's line (nᵀJ is the same for every such point:
  nᵀ[n]× = 0), γ_k ≥ 0 its force;
- h = (h_1, h_2), the wrenches [f; m] the hands apply on the bar at their grasp points
  (world-aligned), whose resultant about the bar's centre c (midway between the grasps) is

      W h = h_o,     W = [W_1 W_2],  W_i = [[I, 0], [[p_i − c]×, I]],

  h_o = [f_drive − m_o g, 0] (what holding the bar against gravity and pushing it takes);
  so h = W⁺ h_o + N z with N an orthonormal basis of W's 6-D null space (the squeeze), z free.

Whether τ is such an equilibrium is the bounded least-squares

      min_{γ' ≥ 0, z} ‖τ − τ_g − J_nᵀ γ' − J_hᵀ (W⁺ h_o + N z)‖₂,

solved by scipy's `lsq_linear` (BVLS); its residual is what no frictionless support force
and no squeeze of the bar can balance.
"""

from __future__ import annotations

import importlib
import math
import tomllib
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
import trimesh
from scipy.linalg import null_space
from scipy.optimize import lsq_linear, minimize_scalar
from scipy.spatial import ConvexHull

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "assets" / "scenes"
ROBOTS = ROOT / "assets" / "robots"

#: m: a forearm this close to its edge or rim touches it and may carry force (the product's tolerance, 2 mm)
TOUCH = 2e-3
#: N: a support with more than this planned force needs a contact (the product's threshold)
LOADED = 1e-3
#: rim angles sampled before the nearest one is refined (as tests/planner/test_valkyrie.py's `_rim_phi`)
RIM_SAMPLES = 20_000


@dataclass(frozen=True)
class Support:
    """A support candidate: a forearm capsule against a port edge (a point) or a port rim (a circle).

    Attributes:
        name: "<arm>_arm/<port>_port.<left_edge|right_edge|rim>", in the order the scene lists them.
        joint: the joint (of this module's model) that moves the forearm.
        a_local, u_local: the forearm's axis in its joint frame: origin (the joint's) and unit direction
            (towards the child joint).
        radius: ρ, m, the capsule's: the collision cylinder's, or the collision mesh's largest distance
            from the axis.
        span: (s_lo, s_hi), m along the axis, where the capsule is: the cylinder's whole segment, or the
            mesh's extent.
        edge: (3,) m, the edge point (paper), or None.
        center, rim_radius: (3,) m and m, the rim's circle in the wall plane (Valkyrie), or None.
    """

    name: str
    joint: int
    a_local: np.ndarray
    u_local: np.ndarray
    radius: float
    span: tuple[float, float]
    edge: np.ndarray | None = None
    center: np.ndarray | None = None
    rim_radius: float | None = None


@dataclass(frozen=True)
class Contact:
    """Where a support's force acts at one configuration.

    Attributes:
        point: (3,) m, the forearm's axis point nearest the edge or rim point.
        env: (3,) m, the edge, or the rim point nearest the capsule.
        normal: (3,) unit, the direction the robot pushes the support: (env − point) / ‖env − point‖.
        phi: m, the gap between the capsule's surface and the edge or rim: ‖env − point‖ − ρ.
        s: m, where along the axis the contact is, from the joint.
    """

    point: np.ndarray
    env: np.ndarray
    normal: np.ndarray
    phi: float
    s: float


@dataclass
class StaticsModel:
    """A robot in its scene, as this module builds it.

    Attributes:
        name: the scene's name.
        model, data: Pinocchio's, gravity set to the scene's.
        palms: the two grasp frames' ids (left arm first, as the scene lists its arms).
        supports: every support candidate, in the scene's order.
        h_o: (6,) [N; N·m], what the hands apply on the bar about its centre.
    """

    name: str
    model: pin.Model
    data: pin.Data
    palms: tuple[int, int]
    supports: tuple[Support, ...]
    h_o: np.ndarray

    @property
    def joint_names(self) -> list[str]:
        return [self.model.names[j] for j in range(1, self.model.njoints)]

    @property
    def mass(self) -> float:
        """kg, every body of the model, the universe's merged ones included."""
        return float(sum(inertia.mass for inertia in self.model.inertias))


@dataclass(frozen=True)
class Terms:
    """The statics' ingredients at one configuration q.

    Attributes:
        tau_g: (n,) N·m, generalised gravity.
        contacts: one Contact per support candidate.
        J_n: (k, n), row k = n_kᵀ J_S,k at contact k.
        J_h: (12, n), the two grasp frames' 6-row Jacobians, stacked (LOCAL_WORLD_ALIGNED).
        h_min: (12,), W⁺ h_o: the least-norm hand wrenches.
        N: (12, 6), an orthonormal basis of W's null space: the squeeze.
    """

    tau_g: np.ndarray
    contacts: tuple[Contact, ...]
    J_n: np.ndarray
    J_h: np.ndarray
    h_min: np.ndarray
    N: np.ndarray


@dataclass(frozen=True)
class Balance:
    """The frictionless equilibrium nearest a torque.

    Attributes:
        residual: N·m, ‖r‖₂ at the optimum, r = τ − τ_g − J_nᵀ γ' − J_hᵀ h'.
        gamma: (k,) N, γ' per candidate (0 for the candidates left out).
        used: which candidates the least-squares could load.
        joint: the joint with the largest |r_j|.
        joint_residual: N·m, that |r_j| (‖r‖∞).
    """

    residual: float
    gamma: np.ndarray
    used: tuple[bool, ...]
    joint: int
    joint_residual: float


# ---------------------------------------------------------------------------------------------
# models


def scene_toml(name: str) -> dict:
    return tomllib.loads((SCENES / f"{name}.toml").read_text())


def bar_wrench(scene: dict) -> np.ndarray:
    """h_o = [f_drive − m_o g; 0]: the force and moment the hands apply on the bar about its centre."""
    gravity = np.asarray(scene["world"]["gravity"], dtype=float)
    force = np.asarray(scene["object"]["drive_force"], dtype=float) - float(scene["object"]["mass"]) * gravity
    return np.concatenate([force, np.zeros(3)])


def _with_gravity(model: pin.Model, scene: dict) -> pin.Model:
    model.gravity.linear = np.asarray(scene["world"]["gravity"], dtype=float)
    return model


def _child_joint(model: pin.Model, joint: int) -> int:
    children = [j for j in range(1, model.njoints) if model.parents[j] == joint]
    assert len(children) == 1, f"{model.names[joint]} must have one child joint, has {len(children)}"
    return children[0]


def _axis_local(model: pin.Model, joint: int) -> tuple[np.ndarray, np.ndarray, float]:
    """The forearm's axis in its joint frame: (origin, unit direction, length), joint to child joint."""
    end = np.array(model.jointPlacements[_child_joint(model, joint)].translation)
    length = float(np.linalg.norm(end))
    return np.zeros(3), end / length, length


def paper_model() -> StaticsModel:
    """The paper scene: assets/robots/valkyrie_planar.urdf, fixed base; each port two edge points."""
    scene = scene_toml("paper")
    urdf = ROBOTS / f"{scene['robot']}.urdf"
    model = _with_gravity(pin.buildModelFromUrdf(str(urdf)), scene)
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    height = float(data.oMi[1].translation[2])  # the arm plane: every joint turns about z at one height
    cylinders = _cylinder_radii(urdf)
    ports = {p["name"]: p for p in scene["glovebox"]["ports"]}
    supports = []
    for arm in scene["arms"]:
        joint = model.frames[model.getFrameId(arm["support_link"])].parentJoint
        a, u, length = _axis_local(model, joint)
        port = ports[arm["port"]]
        for edge, x in (("left_edge", port["center_x"] - port["radius"]), ("right_edge", port["center_x"] + port["radius"])):
            supports.append(
                Support(
                    name=f"{arm['name']}_arm/{arm['port']}_port.{edge}",
                    joint=joint,
                    a_local=a,
                    u_local=u,
                    radius=cylinders[arm["support_link"]],
                    span=(0.0, length),
                    edge=np.array([x, scene["glovebox"]["wall_y"], height]),
                )
            )
    palms = tuple(model.getFrameId(arm["palm"]) for arm in scene["arms"])
    return StaticsModel("paper", model, data, palms, tuple(supports), bar_wrench(scene))


def _cylinder_radii(urdf: Path) -> dict[str, float]:
    """m, each link's collision cylinder radius, read from the URDF's XML."""
    out = {}
    for link in ET.parse(urdf).getroot().iter("link"):
        cylinder = link.find("collision/geometry/cylinder")
        if cylinder is not None:
            out[link.get("name")] = float(cylinder.get("radius"))
    return out


def valkyrie_model() -> StaticsModel:
    """Valkyrie: rtb-data's URDF reduced to its 14 arm joints, standing where assets/robots/valkyrie.toml says.

    The reduction, rebuilt: a FreeFlyer base; every 1-DOF joint at 0 clipped into its range, then the
    [locked] values; the base turned by heading_deg about z and placed so that the bottoms of the soles'
    collision boxes lie on z = 0 with the centroid of their hull at the origin; every joint but the free
    ones (the base included) locked by `pin.buildReducedModel`; a grasp frame on each palm at the
    centroid of the named finger joints' origins.
    """
    scene = scene_toml("valkyrie")
    spec = tomllib.loads((ROBOTS / f"{scene['robot']}.toml").read_text())
    root = Path(importlib.import_module(spec["urdf"]["package"]).__file__).parent
    urdf = root / spec["urdf"]["path"]
    full = pin.buildModelFromUrdf(str(urdf), pin.JointModelFreeFlyer())
    q = _locked_posture(full, spec["locked"])
    q = _stand(full, q, urdf, spec["soles"]["links"], math.radians(spec["base"]["heading_deg"]))
    free = spec["joints"]["free"]
    model = pin.buildReducedModel(full, [j for j in range(1, full.njoints) if full.names[j] not in free], q)
    for name, frame in spec["frames"].items():
        _add_grasp_frame(full, model, name, frame["parent"], frame["centroid_of"])
    model = _with_gravity(model, scene)
    ports = {p["name"]: p for p in scene["glovebox"]["ports"]}
    wall_y = float(scene["glovebox"]["wall_y"])
    supports = []
    for arm in scene["arms"]:
        joint = model.frames[model.getFrameId(arm["support_link"])].parentJoint
        a, u, _ = _axis_local(model, joint)
        radius, span = _mesh_capsule(urdf, [root / d for d in spec["urdf"]["package_dirs"]], arm["support_link"], u)
        port = ports[arm["port"]]
        supports.append(
            Support(
                name=f"{arm['name']}_arm/{arm['port']}_port.rim",
                joint=joint,
                a_local=a,
                u_local=u,
                radius=radius,
                span=span,
                center=np.array([port["center_x"], wall_y, port["center_z"]]),
                rim_radius=float(port["radius"]),
            )
        )
    palms = tuple(model.getFrameId(arm["palm"]) for arm in scene["arms"])
    return StaticsModel("valkyrie", model, model.createData(), palms, tuple(supports), bar_wrench(scene))


def _locked_posture(full: pin.Model, locked: dict[str, float]) -> np.ndarray:
    q = pin.neutral(full)
    for j in range(2, full.njoints):  # joint 1 is the floating base
        i = full.joints[j].idx_q
        q[i] = np.clip(0.0, full.lowerPositionLimit[i], full.upperPositionLimit[i])
    for name, value in locked.items():
        q[full.joints[full.getJointId(name)].idx_q] = value
    return q


def _link_box(urdf: Path, link: str) -> tuple[np.ndarray, np.ndarray]:
    """(centre, half sizes) m of a link's collision <box> in the link's frame (its origin has no rotation)."""
    for element in ET.parse(urdf).getroot().iter("link"):
        if element.get("name") == link:
            collision = element.find("collision")
            rpy = np.fromstring(collision.find("origin").get("rpy", "0 0 0"), sep=" ")
            assert np.allclose(rpy, 0.0), f"{link}'s collision box is rotated; this reader assumes it is not"
            centre = np.fromstring(collision.find("origin").get("xyz"), sep=" ")
            return centre, np.fromstring(collision.find("geometry/box").get("size"), sep=" ") / 2
    raise AssertionError(f"no link {link} in {urdf}")


def _sole_corners(full: pin.Model, q: np.ndarray, urdf: Path, links: list[str]) -> np.ndarray:
    """(4·len(links), 3) m: the bottom corners of the soles' collision boxes at q."""
    data = full.createData()
    pin.framesForwardKinematics(full, data, q)
    corners = []
    for link in links:
        centre, half = _link_box(urdf, link)
        M = data.oMf[full.getFrameId(link)]
        corners += [M.act(centre + np.array([sx * half[0], sy * half[1], -half[2]])) for sx in (-1, 1) for sy in (-1, 1)]
    return np.array(corners)


def _hull_centroid(points: np.ndarray) -> np.ndarray:
    """The area centroid of the convex hull of (m, 2) points (the shoelace formula)."""
    p = points[ConvexHull(points).vertices]
    x, y = p[:, 0], p[:, 1]
    cross = x * np.roll(y, -1) - np.roll(x, -1) * y
    area = cross.sum() / 2
    return np.array([((x + np.roll(x, -1)) * cross).sum(), ((y + np.roll(y, -1)) * cross).sum()]) / (6 * area)


def _stand(full: pin.Model, q: np.ndarray, urdf: Path, soles: list[str], heading: float) -> np.ndarray:
    q = q.copy()
    q[3:7] = [0.0, 0.0, math.sin(heading / 2), math.cos(heading / 2)]  # x, y, z, w
    corners = _sole_corners(full, q, urdf, soles)
    assert np.ptp(corners[:, 2]) < 1e-9, "the soles must lie flat at the locked posture"
    q[:2] -= _hull_centroid(corners[:, :2])
    q[2] -= corners[:, 2].mean()
    return q


def _add_grasp_frame(full: pin.Model, model: pin.Model, name: str, parent: str, centroid_of: list[str]) -> None:
    """A frame on `parent`'s joint, with its rotation, at the centroid of the named joints' origins."""
    link = model.frames[model.getFrameId(parent)]
    for j in centroid_of:
        assert full.names[full.parents[full.getJointId(j)]] == model.names[link.parentJoint]
    centroid = np.mean([full.jointPlacements[full.getJointId(j)].translation for j in centroid_of], axis=0)
    placement = pin.SE3(np.asarray(link.placement.rotation), centroid)
    model.addFrame(pin.Frame(name, link.parentJoint, model.getFrameId(parent), placement, pin.FrameType.OP_FRAME))


def _mesh_capsule(urdf: Path, package_dirs: list[Path], link: str, u: np.ndarray) -> tuple[float, tuple[float, float]]:
    """(ρ, (s_lo, s_hi)): a link's collision mesh about its axis through the joint's origin along u.

    The mesh is read with trimesh (not Pinocchio's geometry); the link's collision origin must be
    the identity and the link's frame its joint's, which is what this reader checks.
    """
    for element in ET.parse(urdf).getroot().iter("link"):
        if element.get("name") == link:
            collision = element.find("collision")
            origin = collision.find("origin")
            assert origin is None or (
                np.allclose(np.fromstring(origin.get("xyz", "0 0 0"), sep=" "), 0)
                and np.allclose(np.fromstring(origin.get("rpy", "0 0 0"), sep=" "), 0)
            )
            mesh = collision.find("geometry/mesh")
            assert mesh.get("scale") is None
            filename = mesh.get("filename").replace("package://", "")
            break
    else:
        raise AssertionError(f"no link {link} in {urdf}")
    path = next(d / filename for d in package_dirs if (d / filename).is_file())  # package://<name>/… under a package dir
    v = np.asarray(trimesh.load(str(path), force="mesh").vertices, dtype=float)
    s = v @ u
    return float(np.linalg.norm(v - np.outer(s, u), axis=1).max()), (float(s.min()), float(s.max()))


# ---------------------------------------------------------------------------------------------
# contacts


def edge_contact(a: np.ndarray, u: np.ndarray, span: tuple[float, float], radius: float, edge: np.ndarray) -> Contact:
    """A capsule (axis a + s u, s ∈ span, radius ρ) against a point e: the nearest axis point
    p = a + clip(u·(e − a)) u, the normal (e − p)/‖e − p‖, φ = ‖e − p‖ − ρ."""
    s = float(np.clip(u @ (edge - a), *span))
    point = a + s * u
    d = edge - point
    dist = float(np.linalg.norm(d))
    return Contact(point, np.asarray(edge, dtype=float), d / dist, dist - radius, s)


def rim_contact(
    a: np.ndarray, u: np.ndarray, span: tuple[float, float], radius: float, center: np.ndarray, rim_radius: float
) -> Contact:
    """A capsule (axis a + s u, s ∈ span, radius ρ) against the circle e(ψ) = c + R (cos ψ x̂ + sin ψ ẑ).

    Brute force: the distance d(ψ) from e(ψ) to the axis segment at RIM_SAMPLES angles, the smallest
    refined by Brent's method within a sample spacing either side; the contact is that rim point and
    its nearest axis point, the normal from the axis to the rim.
    """
    x, z = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])

    def rim(psi):
        return center + rim_radius * (np.multiply.outer(np.cos(psi), x) + np.multiply.outer(np.sin(psi), z))

    def distance(e: np.ndarray) -> np.ndarray:
        s = np.clip((e - a) @ u, *span)
        return np.linalg.norm(e - a - np.multiply.outer(s, u), axis=-1)

    psi = np.linspace(-np.pi, np.pi, RIM_SAMPLES, endpoint=False)
    best = float(psi[np.argmin(distance(rim(psi)))])
    step = 2 * np.pi / RIM_SAMPLES
    refined = minimize_scalar(
        lambda p: float(distance(rim(p))), bounds=(best - step, best + step), method="bounded", options={"xatol": 1e-13}
    )
    e = rim(float(refined.x))
    s = float(np.clip((e - a) @ u, *span))
    point = a + s * u
    d = e - point
    dist = float(np.linalg.norm(d))
    return Contact(point, e, d / dist, dist - radius, s)


def contact(sm: StaticsModel, support: Support) -> Contact:
    """Support's contact at the configuration of sm.data (needs forwardKinematics on it)."""
    M = sm.data.oMi[support.joint]
    a, u = M.act(support.a_local), M.rotation @ support.u_local
    if support.edge is not None:
        return edge_contact(a, u, support.span, support.radius, support.edge)
    return rim_contact(a, u, support.span, support.radius, support.center, support.rim_radius)


# ---------------------------------------------------------------------------------------------
# statics


def point_jacobian(model: pin.Model, data: pin.Data, joint: int, point: np.ndarray) -> np.ndarray:
    """(3, n): the velocity of the world point `point` carried by `joint`, v_p = v_O + ω × p
    (Pinocchio's WORLD Jacobian gives v_O, the velocity of the body point at the world's origin)."""
    J = pin.getJointJacobian(model, data, joint, pin.WORLD)
    return J[:3] - pin.skew(np.asarray(point)) @ J[3:]


def grasp_map(points: list[np.ndarray], centre: np.ndarray) -> np.ndarray:
    """(6, 12) W: hand wrenches [f_i; m_i] at p_i to their resultant about c, [Σ f_i; Σ m_i + (p_i − c) × f_i]."""
    blocks = []
    for p in points:
        W = np.eye(6)
        W[3:, :3] = pin.skew(np.asarray(p) - centre)
        blocks.append(W)
    return np.hstack(blocks)


def terms(sm: StaticsModel, q: np.ndarray) -> Terms:
    """τ_g, the contacts, J_n, J_h, W⁺ h_o and W's null space at q."""
    model, data = sm.model, sm.data
    q = np.asarray(q, dtype=float)
    pin.computeJointJacobians(model, data, q)  # and the joint placements
    pin.updateFramePlacements(model, data)
    tau_g = np.array(pin.computeGeneralizedGravity(model, data, q))
    contacts = tuple(contact(sm, s) for s in sm.supports)
    J_n = np.array([c.normal @ point_jacobian(model, data, s.joint, c.point) for s, c in zip(sm.supports, contacts)])
    J_h = np.vstack([pin.getFrameJacobian(model, data, f, pin.LOCAL_WORLD_ALIGNED) for f in sm.palms])
    points = [np.array(data.oMf[f].translation) for f in sm.palms]
    W = grasp_map(points, (points[0] + points[1]) / 2)
    return Terms(tau_g, contacts, J_n, J_h, np.linalg.pinv(W) @ sm.h_o, null_space(W))


def equilibrium(t: Terms, gamma: np.ndarray) -> np.ndarray:
    """τ = τ_g + J_nᵀ γ + J_hᵀ W⁺ h_o: an equilibrium with γ on the supports and the least-norm grip."""
    return t.tau_g + t.J_n.T @ np.asarray(gamma, dtype=float) + t.J_h.T @ t.h_min


def squeeze_basis(t: Terms) -> np.ndarray:
    """(n, m) an orthonormal basis of range(J_hᵀ N): the joint torques the bar's squeeze can take up.

    For the planar arms only 3 of the 6 squeeze directions reach a joint; keeping their basis keeps the
    least-squares' columns independent, with the same residual."""
    U, sv, _ = np.linalg.svd(t.J_h.T @ t.N, full_matrices=False)
    return U[:, sv > 1e-10 * max(sv.max(), 1.0)]


def design(t: Terms, used: list[bool]) -> np.ndarray:
    """(n, k_used + m): [J_nᵀ of the used candidates | squeeze_basis]."""
    return np.hstack([t.J_n[np.asarray(used, dtype=bool)].T, squeeze_basis(t)])


def balance(t: Terms, tau: np.ndarray, used: list[bool]) -> Balance:
    """min over γ' ≥ 0 (the used candidates') and z of ‖τ − τ_g − J_nᵀ γ' − J_hᵀ (W⁺ h_o + N z)‖₂ (module docstring).

    J_hᵀ N z ranges over range(J_hᵀ N), so z enters as the coordinates y of its orthonormal basis
    (`squeeze_basis`): the same minimum, with independent columns. BVLS: γ' ≥ 0, y free.
    """
    A = design(t, used)
    k = int(sum(used))
    b = np.asarray(tau, dtype=float) - t.tau_g - t.J_h.T @ t.h_min
    lower = np.r_[np.zeros(k), np.full(A.shape[1] - k, -np.inf)]
    fit = lsq_linear(A, b, bounds=(lower, np.full(A.shape[1], np.inf)), method="bvls", tol=1e-14)
    gamma = np.zeros(len(used))
    gamma[np.asarray(used, dtype=bool)] = fit.x[:k]
    r = b - A @ fit.x
    j = int(np.argmax(np.abs(r)))
    return Balance(float(np.linalg.norm(r)), gamma, tuple(bool(x) for x in used), j, float(abs(r[j])))


def candidates_used(t: Terms, gamma: np.ndarray) -> list[bool]:
    """The candidates that may carry force: loaded by the plan (γ > LOADED), or touching (φ ≤ TOUCH)."""
    return [bool(g > LOADED or c.phi <= TOUCH) for g, c in zip(gamma, t.contacts)]
