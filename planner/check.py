"""A waypoint checked again with Pinocchio's own kinematics, and what it breaks, in words.

The solver saw casadi expressions (planner.kinematics); the check evaluates the same
equations (planner.contact, planner.statics, planner.torque) on what Pinocchio gives
at the solution's configuration, and names every constraint the result breaks. A
waypoint that breaks any is reported failed and never used as a motion.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
import pinocchio as pin

from planner import contact, controller, statics
from planner.contact import ACTIVE_FORCE, Candidate
from planner.model import Robot
from planner.nlp.constraints import arm_chains, wall_rules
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
        t: where the edge's foot of perpendicular falls along the link, 0 at its joint, 1 at its end.
        gamma: N, the support force magnitude, ≥ 0.
        point: (3,) m, the point of the link's surface nearest the edge (the edge when φ = 0).
        force: (3,) N, the force on the robot (Eq. 8): −σ γ n, normal to the link.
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
        object_desired: (3,) m, p_o^d at the arm height.
        object: (3,) m, the bar's centre (the palms' midpoint).
        zmp, fzmp: (2,) m, Eqs. 1-2 with and without the support forces.
        hands: one HandState per arm, in the scene's order.
        contacts: one ContactState per candidate.
        tau: (n,) N·m, Eq. 10: τ = τ_S + N_S τ_h.
        tau_support: (n,) N·m, Eq. 9: τ_S = J_Sᵀ f_S.
        tau_object: (n,) N·m, Eq. 7: τ_h = Jᵀ W_C⁺ h_o.
        nullspace: (n, n), Eq. 11: N_S.
        wall: (rule, clearance in m) per wall rule of the NLP, ≥ 0 when it holds.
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
    nullspace: np.ndarray
    wall: tuple[tuple[str, float], ...] = ()

    @property
    def gamma(self) -> np.ndarray:
        """(k,) N, the support force magnitudes."""
        return np.array([c.gamma for c in self.contacts])

    @property
    def object_error(self) -> float:
        """m, ‖p_o^d − p_o‖ in the arm plane."""
        return float(np.linalg.norm(self.object_desired[:2] - self.object[:2]))


class Checker:
    """Eqs. 1-5 and 8 on numbers that come from Pinocchio, as one compiled function.

    Inputs are what Pinocchio gives at a configuration: each candidate's joint pose
    (R, p) and axis, the palm points and the CoM, plus γ. The equations are the
    shared ones of planner.contact and planner.statics (built once on symbols, so
    a check costs one call instead of hundreds of small casadi operations); the
    kinematics are Pinocchio's, not the casadi chain the solver saw. Inputs and
    outputs are packed in one vector each: casadi's per-argument call overhead
    would otherwise cost more than the equations.
    """

    #: per candidate: φ, t, axis point (3), force (3), surface point (3), segment (3 + 3)
    ROW = 2 + 5 * 3

    def __init__(self, robot: Robot, scene: Scene, candidates: list[Candidate]):
        self.robot, self.scene, self.candidates = robot, scene, list(candidates)
        nc = len(self.candidates)
        poses = [(ca.SX.sym(f"R{k}", 3, 3), ca.SX.sym(f"p{k}", 3), ca.SX.sym(f"a{k}", 3)) for k in range(nc)]
        hands = [ca.SX.sym(f"hand{i}", 3) for i in range(len(scene.arms))]
        com, gamma = ca.SX.sym("com", 3), ca.SX.sym("gamma", nc)
        center = (hands[0] + hands[1]) / 2
        h_c = statics.hand_wrenches(hands, center, scene.object_wrench)
        rows, supports = [], []
        for k, (c, (R, p, axis)) in enumerate(zip(self.candidates, poses)):
            geo = contact.geometry(c, R, p, axis)
            f = geo.force(gamma[k])
            supports.append((geo.axis_point, f, ca.DM.zeros(3)))
            rows.append(ca.vertcat(geo.phi, geo.t, geo.axis_point, f, geo.point, *geo.segment))
        on_robot = statics.on_robot(hands, h_c)
        zmp = statics.zmp(com, robot.mass, scene.gravity, on_robot + supports)
        fzmp = statics.zmp(com, robot.mass, scene.gravity, on_robot)
        inputs = [ca.vec(x) for pose in poses for x in pose] + hands + [com, gamma]
        self.fun = ca.Function("check", [ca.vertcat(*inputs)], [ca.vertcat(*rows, *h_c, zmp, fzmp)])
        self.data = robot.model.createData()
        self.palms = [(arm, robot.frame_id(arm.palm)) for arm in scene.arms]
        self.wall_rules = wall_rules(robot, scene, arm_chains(robot, scene, self.candidates))

    def evaluate(self, q: np.ndarray, gamma: np.ndarray, desired: np.ndarray) -> Evaluation:
        """The configuration q holding support forces γ (N), with p_o^d = desired (x, y)."""
        robot = self.robot
        model, data = robot.model, self.data
        pin.framesForwardKinematics(model, data, q)
        pin.computeJointJacobians(model, data, q)
        hands = [(arm, np.array(data.oMf[fid].translation)) for arm, fid in self.palms]
        z = float(hands[0][1][2])
        center = (hands[0][1] + hands[1][1]) / 2
        com = robot.com(data, q)
        z_axis = np.array([0.0, 0.0, 1.0])
        packed = []
        for c in self.candidates:
            M = data.oMi[c.joint]
            packed += [M.rotation.ravel(order="F"), M.translation, M.rotation @ z_axis]
        packed += [h[1] for h in hands] + [com, gamma]
        out = np.asarray(self.fun(np.concatenate(packed))).ravel()
        nc, row = len(self.candidates), self.ROW
        rows = out[: nc * row].reshape(nc, row)
        h_c = [out[nc * row + 6 * i : nc * row + 6 * i + 6] for i in range(len(hands))]
        zmp, fzmp = out[-4:-2], out[-2:]

        contacts, jacobians, forces = [], [], []
        for k, c in enumerate(self.candidates):
            phi, t, point, f, surface, a, b = rows[k, 0], rows[k, 1], *rows[k, 2:].reshape(5, 3)
            jacobians.append(robot.point_jacobian(data, c.joint, point))
            forces.append(f)
            contacts.append(
                ContactState(
                    name=c.name,
                    arm=c.arm,
                    link=c.link,
                    env_point=c.env_point,
                    link_segment=np.array([a, b]),
                    link_radius=c.radius,
                    phi=float(phi),
                    t=float(t),
                    gamma=float(gamma[k]),
                    point=surface,
                    force=f,
                )
            )
        tau, tau_s, tau_h, N_S = controller.eq10(robot, self.scene, data, jacobians, forces, gamma, h_c)
        wall = []
        for rule in self.wall_rules:
            y = data.oMi[rule.joint].translation[1] if rule.joint is not None else data.oMf[rule.frame].translation[1]
            wall.append((rule.name, float(rule.clearance(y, self.scene.wall_y))))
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
            nullspace=N_S,
            wall=tuple(wall),
        )


def violations(robot: Robot, scene: Scene, ev: Evaluation, object_tolerance: float | None = None) -> list[str]:
    """Every constraint of the NLP the evaluated waypoint breaks, in words.

    `object_tolerance` stands for r_o where the NLP's bound is another: a settle
    waypoint's is the error of the waypoint before it (planner.settle).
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
    hands = [h.point for h in ev.hands]
    grasp = abs(np.linalg.norm(hands[1][:2] - hands[0][:2]) - scene.object_length)
    if grasp > TOL:
        out.append(f"the hands are {grasp:.2e} m off the bar's length: the grasp is lost")
    for c in ev.contacts:
        if c.phi < -TOL:
            out.append(f"{c.name}: the link penetrates the edge by {-c.phi:.2e} m")
        if c.gamma < -TOL:
            out.append(f"{c.name}: the support pulls ({c.gamma:.2e} N)")
        if c.gamma * max(c.phi, 0.0) > COMPLEMENTARITY_TOL:
            out.append(f"{c.name}: force {c.gamma:.2f} N at a distance {c.phi:.2e} m (γ·φ > {COMPLEMENTARITY_TOL})")
        if c.gamma > ACTIVE_FORCE and not (-TOL <= c.t <= 1 + TOL):
            out.append(f"{c.name}: the contact point is off the link")
    for name, clearance in ev.wall:
        if clearance < -TOL:
            out.append(f"{name}: {-clearance:.2e} m past the wall")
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
