"""The rows of a waypoint's NLP (Eq. 6) that the initial grasp shares: grasp, contact, wall, torque.

Each row is a casadi expression with its bounds and a name; the names are what a
failed waypoint's reason and a binding constraint are told in.

Two robots, one set of rows (`Robot.planar`):
- the paper's 2.5D arms: the palms a bar's length apart in the arm plane, each port
  seen as its two edges (planner.physics.contact), the wall rules of every joint, and the
  conservative torque row;
- spatial arms (Valkyrie): a 6-D weld of the grasp frames, the round rim
  (planner.physics.rim), the grasp points in front of the wall, and Eq. 10 exactly.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca

from planner.errors import ModelError
from planner.model import Kinematics, Robot
from planner.physics import contact, wall_rules
from planner.scene import Scene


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


def wall_rows(robot: Robot, scene: Scene, kin: Kinematics, chains, cons: Constraint) -> None:
    """The wall rules as rows: clearance ≥ 0."""
    for rule in wall_rules(robot, scene, chains):
        y = kin.joints[rule.joint].p[1] if rule.joint is not None else kin.frame(rule.frame).p[1]
        cons.add(rule.clearance(y, scene.wall_y), 0.0, ca.inf, rule.name)


def contact_rows(kin: Kinematics, candidates, cons: Constraint | None, extra=None) -> list[contact.ContactGeometry]:
    """Each candidate's rows (φ, where on the link, a rim's own); returns their geometry for the force terms.

    `extra` holds the candidates' own variables in order (a rim's ψ), as many as their `extra`.
    """
    geos, k = [], 0
    for c in candidates:
        own = None if c.extra == 0 else extra[k]
        k += c.extra
        geo = c.geometry(kin.joints[c.joint].R, kin.joints[c.joint].p, kin.joint_axis_world(c.joint), own)
        geos.append(geo)
        if cons is not None:
            c.rows(geo, cons)
    return geos


def grasp_error(kin: Kinematics, chains, length) -> ca.SX:
    """g(q) = (‖p_h2 − p_h1‖² − L²) / 2L: the palms stay the bar's length apart.

    As in the paper's 2.5D model, each hand holds its end of the bar at a point and
    may turn about the vertical there; the bar's own yaw is free.
    """
    h1, h2 = kin.frame(chains[0].palm).p, kin.frame(chains[1].palm).p
    return (ca.sumsqr(h2[:2] - h1[:2]) - length**2) / (2 * length)


def weld_error(kin: Kinematics, chains, position, rotation) -> ca.SX:
    """The 6-D weld (6 rows, = 0): the right grasp frame stays where it was, seen from the left.

        ᴸp_R = R_Lᵀ (p_R − p_L) − ᴸp_R⁰,    vee((E − Eᵀ)/2),  E = (ᴸR_R⁰)ᵀ R_Lᵀ R_R

    (ᴸp_R⁰, ᴸR_R⁰) is the relative pose at the start grasp (planner.model.Grasp), a
    parameter. vee((E − Eᵀ)/2) is sin θ times E's axis: zero iff E = I near I, with a
    full-rank Jacobian there; the nine rows of E − I would be rank-deficient (no LICQ).
    """
    left, right = kin.frame(chains[0].palm), kin.frame(chains[1].palm)
    E = rotation.T @ left.R.T @ right.R
    skew = 0.5 * ca.vertcat(E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1])
    return ca.vertcat(left.R.T @ (right.p - left.p) - position, skew)


def grasp_rows(robot: Robot, kin: Kinematics, chains, reference, cons: Constraint) -> None:
    """The hands keep their grasp (g(q) = 0 of Eq. 6): the planar hold, or the 6-D weld.

    `reference` is what the rows keep: [L] for the planar hold, [ᴸp_R⁰ (3), ᴸR_R⁰ (9,
    column-major)] for the weld (casadi parameters, so that a compiled NLP serves any start).
    """
    if robot.planar:
        cons.add(grasp_error(kin, chains, reference[0]), 0.0, 0.0, "grasp")
        return
    rows = weld_error(kin, chains, reference[0:3], ca.reshape(reference[3:12], 3, 3))
    for i in range(6):
        cons.add(rows[i], 0.0, 0.0, "grasp")


def equilibrium_symbolic(kin: Kinematics, robot: Robot, chains, candidates, geos, gamma, h_c, gravity) -> ca.SX:
    """The equilibrium of the plan on the casadi chain (planner.physics.controller): τ = τ_g + τ_S + τ_h.

    τ_S = Σ_k J_kᵀ (−f_k) with f_k = γ_k n_k, at the support point (Eq. 9), τ_h = Σ_i J_iᵀ h_Ci
    with h_C = W_C⁺ h_o (Eq. 7), τ_g the arms' weight.
    """
    tau_s = 0
    for k, (c, geo) in enumerate(zip(candidates, geos)):
        tau_s = tau_s + kin.jacobian(c.joint, geo.point)[:3, :].T @ (-geo.force(gamma[k]))
    tau_h = 0
    for i, chain in enumerate(chains):
        tau_h = tau_h + kin.jacobian(chain.palm_joint, kin.frame(chain.palm).p).T @ h_c[i]
    return kin.gravity_torque(gravity) + tau_s + tau_h


def eq10_symbolic(kin: Kinematics, robot: Robot, chains, candidates, geos, gamma, h_c, mask, gravity) -> dict:
    """Eqs. 7-11 and gravity on the casadi chain: τ = τ_g + τ_S + N_S τ_h.

    - τ_g = Σ_b J_bᵀ m_b (−g): the arms' own weight (Pinocchio's generalised gravity;
      zero for the planar arms, whose joints all turn about the vertical);
    - τ_S = Σ_k J_kᵀ (−f_k), J_k the 3×n translational Jacobian at the support point, where
      the forearm's surface meets the rim (Eq. 9). τ_S is the same at any point of the
      force's line, N_S is not: a 7-DOF arm's J_k has rank 3, and moving the point mixes
      its angular rows in (a planar arm's do not change its row space);
    - τ_h = Σ_i J_iᵀ h_Ci, J_i the 6×n hand Jacobian (Eq. 7);
    - N_S τ_h = τ_h − Σ_k m_k J_kᵀ (J_k J_kᵀ)⁻¹ J_k τ_h (Eq. 11), m_k ∈ {0, 1} the
      support's mask. The sum is the exact projector because no two candidates share a
      joint (each arm has its own, the torso is locked: checked here), so their row
      spaces are orthogonal; each J_k of a 7-DOF arm has rank 3.
    """
    seen: set[int] = set()
    for c in candidates:
        joints = set(robot.model.supports[c.joint][1:])
        if joints & seen:
            raise ModelError("two support candidates share a joint: Eq. 11's projector is then not a sum (lock the torso)")
        seen |= joints
    tau_s, jacobians = 0, []
    for k, (c, geo) in enumerate(zip(candidates, geos)):
        J = kin.jacobian(c.joint, geo.point)[:3, :]
        jacobians.append(J)
        tau_s = tau_s + J.T @ (-geo.force(gamma[k]))
    tau_h = 0
    for i, chain in enumerate(chains):
        tau_h = tau_h + kin.jacobian(chain.palm_joint, kin.frame(chain.palm).p).T @ h_c[i]
    projected = tau_h
    for k, J in enumerate(jacobians):
        projected = projected - mask[k] * (J.T @ ca.solve(J @ J.T, J @ tau_h))
    tau_g = kin.gravity_torque(gravity)
    return {"tau": tau_g + tau_s + projected, "tau_s": tau_s, "tau_h": tau_h, "tau_g": tau_g}
