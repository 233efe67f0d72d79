"""A waypoint checked again with Pinocchio's own kinematics, and what it breaks, in words.

The solver saw casadi expressions (planner.model.kinematics); the check evaluates the same
equations (planner.physics.contact, planner.physics.statics, planner.physics.torque) on what Pinocchio gives
at the solution's configuration, and names every constraint the result breaks. A
waypoint that breaks any is reported failed and never used as a motion.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
import pinocchio as pin

from planner.errors import PlanningError
from planner.model import Grasp, Robot, joint_axis
from planner.physics import controller, rim, statics
from planner.physics.arms import arm_chains
from planner.physics.contact import ACTIVE_FORCE, SupportCandidate, held
from planner.physics.wall import wall_rules
from planner.scene import Scene

#: allowed violation of an equality or inequality, in its own unit (m, N·m)
TOL = 1e-6
#: complementarity allowed at each candidate, γ·φ (N·m)
COMPLEMENTARITY_TOL = 1e-4


@dataclass(frozen=True)
class ContactState:
    """One candidate at one configuration: where its link is, and the force there.

    Attributes:
        name, arm, link: the candidate, its arm and its support link.
        env_point: (3,) m, the port edge.
        link_segment: (2, 3) m, the link's axis from its joint to its child joint.
        link_radius: m, the capsule's radius.
        phi: m, Eq. 5's signed distance, ≥ 0 apart, 0 touching.
        t: where the edge's (or the rim point's) foot of perpendicular falls along the
            link, 0 at its joint, 1 at its end.
        gamma: N, the support force magnitude, ≥ 0.
        point: (3,) m, the point of the link's surface nearest the edge or rim (it when φ = 0).
        force: (3,) N, the force on the robot (Eq. 8): γ along the link's normal, away from the edge or rim.
        t_range: where along the link (as t) a contact may be: [0, 1], or a mesh's span.
        axis_point: (3,) m, the point of the link's axis the force acts through.
    """

    name: str
    arm: str
    link: str
    env_point: np.ndarray
    link_segment: np.ndarray
    link_radius: float
    phi: float
    t: float
    gamma: float
    point: np.ndarray
    force: np.ndarray
    t_range: tuple[float, float] = (0.0, 1.0)
    axis_point: np.ndarray | None = None


@dataclass(frozen=True)
class HandState:
    """Where one palm holds the bar, and the wrench it applies on the bar (h_Ci of Eqs. 3-4).

    Attributes:
        arm, frame: the arm and its palm frame.
        point: (3,) m.
        force: (3,) N, on the bar (its weight's share is +z).
        moment: (3,) N·m, on the bar, about the palm point.
    """

    arm: str
    frame: str
    point: np.ndarray
    force: np.ndarray
    moment: np.ndarray


@dataclass(frozen=True)
class Evaluation:
    """Everything about one configuration and support-force vector, from Pinocchio.

    Attributes:
        q: (n,) rad.
        com: (3,) m, the whole robot's centre of mass.
        object_desired: (3,) m, p_o^d at the working height (the arm plane's, or the scene's).
        object: (3,) m, the bar's centre (the palms' midpoint).
        zmp, fzmp: (2,) m, Eqs. 1-2 with and without the support forces.
        hands: one HandState per arm, in the scene's order.
        contacts: one ContactState per candidate.
        tau: (n,) N·m, by the Checker's law: τ = τ_g + τ_S + τ_h (the equilibrium), or τ_g + τ_S + N_S τ_h (Eq. 10).
        tau_support: (n,) N·m, Eq. 9: τ_S = J_Sᵀ f_S.
        tau_object: (n,) N·m, Eq. 7: τ_h = Jᵀ W_C⁺ h_o.
        wall: (rule, clearance in m) per wall rule of the NLP, and a rim's crossing rows
            (inside its port, on the mesh, into the glovebox), ≥ 0 when it holds.
        tau_gravity: (n,) N·m, τ_g: the arms' own weight (0 for the planar arms).
        grasp_error: how far the hands are from the grasp: m (planar), ‖log6‖ (the 6-D weld).
    """

    q: np.ndarray
    com: np.ndarray
    object_desired: np.ndarray
    object: np.ndarray
    zmp: np.ndarray
    fzmp: np.ndarray
    hands: tuple[HandState, ...]
    contacts: tuple[ContactState, ...]
    tau: np.ndarray
    tau_support: np.ndarray
    tau_object: np.ndarray
    wall: tuple[tuple[str, float], ...] = ()
    tau_gravity: np.ndarray | None = None
    grasp_error: float = 0.0

    @property
    def gamma(self) -> np.ndarray:
        """(k,) N, the support force magnitudes."""
        return np.array([c.gamma for c in self.contacts])

    @property
    def object_error(self) -> float:
        """m, ‖p_o^d − p_o‖ (in the arm plane, where the arms' height is the desired one)."""
        return float(np.linalg.norm(self.object_desired - self.object))


class Checker:
    """Eqs. 1-5 and 8-11 on numbers that come from Pinocchio.

    The contact geometry is each candidate's own (planner.physics.contact, planner.physics.rim) on
    Pinocchio's joint placements, in numpy; a round rim's contact point is found
    again from q (`rim.nearest`), not taken from the solver's ψ. The statics
    (Eqs. 1-4, the shared planner.physics.statics) run as one compiled function, so a check
    costs one call instead of dozens of small casadi operations; its inputs and
    outputs are packed in one vector each, as casadi's per-argument call overhead
    would otherwise cost more than the equations. The torque is planner.physics.controller's,
    by `law` (the equilibrium, or the paper's Eq. 10).
    The kinematics are Pinocchio's, not the casadi chain the solver saw.

    `grasp` is the world's hold (planner.model.Grasp); without it the planar hold
    checks the scene's bar length.
    """

    def __init__(
        self,
        robot: Robot,
        scene: Scene,
        candidates: list[SupportCandidate],
        grasp: Grasp | None = None,
        law: str = "equilibrium",
    ):
        self.robot, self.scene, self.candidates = robot, scene, list(candidates)
        self.grasp, self.law = grasp, law
        if grasp is None and not robot.planar:
            raise PlanningError("a spatial robot's check needs the world's grasp (planner.model.Grasp)")
        nc = len(self.candidates)
        hands = [ca.SX.sym(f"hand{i}", 3) for i in range(len(scene.arms))]
        com, points, forces = ca.SX.sym("com", 3), ca.SX.sym("points", 3, nc), ca.SX.sym("forces", 3, nc)
        center = (hands[0] + hands[1]) / 2
        h_c = statics.hand_wrenches(hands, center, scene.object_wrench)
        supports = [(points[:, k], forces[:, k], ca.DM.zeros(3)) for k in range(nc)]
        on_robot = statics.on_robot(hands, h_c)
        zmp = statics.zmp(com, robot.mass, scene.gravity, on_robot + supports)
        fzmp = statics.zmp(com, robot.mass, scene.gravity, on_robot)
        inputs = [*hands, com, ca.vec(points), ca.vec(forces)]
        self.fun = ca.Function("check", [ca.vertcat(*inputs)], [ca.vertcat(*h_c, zmp, fzmp)])
        self._held = self._held_function(hands, com, on_robot)
        self.data = robot.model.createData()
        self.palms = [(arm, robot.frame_id(arm.palm)) for arm in scene.arms]
        self._axes = [joint_axis(robot.model.joints[c.joint]) for c in self.candidates]
        self.wall_rules = wall_rules(robot, scene, arm_chains(robot, scene, self.candidates))

    def _held_function(self, hands: list[ca.SX], com: ca.SX, on_robot: list) -> ca.Function:
        """`held`'s Eqs. 1-2 and 5 as one compiled function of the joint placements.

        Input, per configuration: the palms, the CoM, each candidate's joint frame (R
        column-major, p, the joint axis; a rim's ψ from `rim.nearest_at`), then γ. Output:
        the ZMP, and per candidate 1 where its force is lost. A support is lost where
        γ > ACTIVE_FORCE is asked of a link farther than CONTACT_TOLERANCE: it carries nothing.
        """
        placements, supports, lost = [], [], []
        gamma = ca.SX.sym("gamma", len(self.candidates))
        for k, c in enumerate(self.candidates):
            R, p, axis = ca.SX.sym(f"R{k}", 3, 3), ca.SX.sym(f"p{k}", 3), ca.SX.sym(f"axis{k}", 3)
            psi = ca.SX.sym(f"psi{k}", c.extra)
            support, gone = held(c.geometry(R, p, axis, psi if c.extra else None), gamma[k])
            supports.append(support)
            lost.append(gone)
            placements += [ca.vec(R), p, axis, psi]
        zmp = statics.zmp(com, self.robot.mass, self.scene.gravity, on_robot + supports)
        return ca.Function("held", [ca.vertcat(*hands, com, *placements, gamma)], [ca.vertcat(zmp, *lost)])

    def held(self, q: np.ndarray, gamma: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Eqs. 1-4 at q with the supports that touch: (the ZMP (2,) m, which supports are lost (k,)).

        A support is lost where γ > 0 is asked of a link farther than CONTACT_TOLERANCE from its
        edge or rim: it carries nothing. The ZMP alone, without `evaluate`'s Jacobians and Eq. 10.
        """
        zmp, lost = self.held_along(np.asarray(q, float)[None], np.asarray(gamma, float)[None])
        return zmp[0], lost[0]

    def held_along(self, qs: np.ndarray, gammas: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """`held` at each row of qs (S × n) with the forces of gammas (S × k): ZMPs (S × 2) m, lost (S × k).

        One call of the compiled function for all S: Pinocchio's kinematics per row, the
        contact geometry and Eqs. 1-2 in casadi (a 40 cm path: 6x cheaper than a call per row on the
        paper's edges, 1.8x on Valkyrie's rims, whose ψ search stays in Python).
        """
        model, data, columns = self.robot.model, self.data, []
        for q, gamma in zip(qs, gammas):
            pin.framesForwardKinematics(model, data, q)
            parts = [data.oMf[fid].translation for _, fid in self.palms] + [self.robot.com(data, q)]
            for c, axis, g in zip(self.candidates, self._axes, gamma):
                M = data.oMi[c.joint]
                R, p = M.rotation, M.translation
                parts += [R.ravel(order="F"), p, R @ axis]
                if c.extra:  # an unloaded rim's ψ moves nothing: its force is 0, and it cannot be lost
                    parts.append([rim.nearest_at(c, R, p) if g > ACTIVE_FORCE else 0.0])
            columns.append(np.concatenate([*parts, gamma]))
        out = np.asarray(self._held(np.array(columns).T)).reshape(-1, len(columns)).T
        return out[:, :2], out[:, 2:] > 0.5

    def evaluate(self, q: np.ndarray, gamma: np.ndarray, desired: np.ndarray) -> Evaluation:
        """The configuration q holding support forces γ (N), with p_o^d = desired (x, y)."""
        robot, scene = self.robot, self.scene
        model, data = robot.model, self.data
        pin.framesForwardKinematics(model, data, q)
        pin.computeJointJacobians(model, data, q)
        hands = [(arm, np.array(data.oMf[fid].translation)) for arm, fid in self.palms]
        z = float(hands[0][1][2]) if scene.object_height is None else scene.object_height
        center = (hands[0][1] + hands[1][1]) / 2
        com = robot.com(data, q)
        contacts, jacobians, forces, clearances = [], [], [], []
        for k, c in enumerate(self.candidates):
            M = data.oMi[c.joint]
            geo = c.geometry(M.rotation, M.translation, M.rotation @ joint_axis(model.joints[c.joint]))
            f = np.asarray(geo.force(float(gamma[k])), dtype=float)
            jacobians.append(robot.point_jacobian(data, c.joint, geo.point))
            forces.append(f)
            clearances += c.clearances(geo)
            contacts.append(
                ContactState(
                    name=c.name,
                    arm=c.arm,
                    link=c.link,
                    env_point=np.asarray(geo.rim if hasattr(geo, "rim") else c.env_point, dtype=float),
                    link_segment=np.array(geo.segment),
                    link_radius=c.radius,
                    phi=float(geo.phi),
                    t=float(geo.t),
                    gamma=float(gamma[k]),
                    point=np.asarray(geo.point, dtype=float),
                    force=f,
                    t_range=c.t_range,
                    axis_point=np.asarray(geo.axis_point, dtype=float),
                )
            )
        packed = [h[1] for h in hands] + [com, *(c.axis_point for c in contacts), *forces]
        out = np.asarray(self.fun(np.concatenate(packed))).ravel()
        h_c = [out[6 * i : 6 * i + 6] for i in range(len(hands))]
        zmp, fzmp = out[-4:-2], out[-2:]
        tau, tau_s, tau_h, tau_g = controller.torques(self.law, robot, scene, data, jacobians, forces, gamma, h_c, q)
        wall = []
        for rule in self.wall_rules:
            y = data.oMi[rule.joint].translation[1] if rule.joint is not None else data.oMf[rule.frame].translation[1]
            wall.append((rule.name, float(rule.clearance(y, scene.wall_y))))
        left, right = (data.oMf[fid] for _, fid in self.palms)
        if self.grasp is None:
            grasp = abs(float(np.linalg.norm(right.translation[:2] - left.translation[:2])) - scene.object_length)
        else:
            grasp = self.grasp.error(left, right, robot.planar)
        return Evaluation(
            q=np.asarray(q, dtype=float),
            com=com,
            object_desired=np.array([*desired, z]),
            object=center,
            zmp=zmp,
            fzmp=fzmp,
            hands=tuple(
                HandState(arm=arm.name, frame=arm.palm, point=p, force=w[:3], moment=w[3:]) for (arm, p), w in zip(hands, h_c)
            ),
            contacts=tuple(contacts),
            tau=tau,
            tau_support=tau_s,
            tau_object=tau_h,
            wall=tuple(wall + clearances),
            tau_gravity=tau_g,
            grasp_error=grasp,
        )


def violations(robot: Robot, scene: Scene, ev: Evaluation, object_tolerance: float | None = None) -> list[str]:
    """Every constraint of the NLP the evaluated waypoint breaks, in words.

    `object_tolerance` stands for r_o where the NLP's bound is another: a settle
    waypoint's is the error of the waypoint before it (planner.planning.settle).
    """
    out = []
    q = ev.q
    if not np.all(np.isfinite(q)) or not np.all(np.isfinite(ev.gamma)):
        return ["the solver returned non-finite values"]
    q_min, q_max, effort = robot.q_min, robot.q_max, robot.effort_limit
    for j, name in enumerate(robot.joint_names):
        if q[j] < q_min[j] - 1e-9 or q[j] > q_max[j] + 1e-9:
            out.append(f"joint {name} at {q[j]:.4f} rad is outside [{q_min[j]}, {q_max[j]}]")
        if abs(ev.tau[j]) > effort[j] + TOL:
            out.append(f"torque of {name} {ev.tau[j]:.2f} N·m exceeds its limit {effort[j]}")
    if ev.grasp_error > TOL:
        out.append(f"the hands are {ev.grasp_error:.2e} off their grasp on the bar: the grasp is lost")
    for c in ev.contacts:
        if c.phi < -TOL:
            out.append(f"{c.name}: the link penetrates the edge by {-c.phi:.2e} m")
        if c.gamma < -TOL:
            out.append(f"{c.name}: the support pulls ({c.gamma:.2e} N)")
        if c.gamma > scene.max_support_force + TOL:
            limit = scene.max_support_force
            out.append(f"{c.name}: carries {c.gamma:.1f} N, over the {limit:g} N a support may (max_support_force)")
        if c.gamma * max(c.phi, 0.0) > COMPLEMENTARITY_TOL:
            out.append(f"{c.name}: force {c.gamma:.2f} N at a distance {c.phi:.2e} m (γ·φ > {COMPLEMENTARITY_TOL})")
        if c.gamma > ACTIVE_FORCE and not (c.t_range[0] - TOL <= c.t <= c.t_range[1] + TOL):
            out.append(f"{c.name}: the contact point is off the link")
    for name, clearance in ev.wall:
        if clearance < -TOL:
            out.append(f"{name}: broken by {-clearance:.2e}")
    margin = np.linalg.norm(ev.zmp - scene.zmp_desired)
    if margin > scene.safe_radius + TOL:
        out.append(f"ZMP {margin:.4f} m from the centre, outside the safe circle r_s = {scene.safe_radius}")
    elif margin > scene.planning_radius + TOL:
        out.append(f"ZMP {margin:.4f} m from the centre, in the margin: the planner keeps it within {scene.planning_radius}")
    if object_tolerance is None and ev.object_error > scene.object_tolerance + TOL:
        out.append(f"object {ev.object_error:.4f} m from its target, beyond r_o = {scene.object_tolerance}")
    elif object_tolerance is not None and ev.object_error > object_tolerance + TOL:
        out.append(f"the bar {ev.object_error:.4f} m from its goal, farther than the {object_tolerance:.4f} m it was")
    return out
