"""Quasi-static balance of the robot: the ZMP and FZMP (Eqs. 1-2) and the grasp (Eqs. 3-4).

Sign conventions, used by every module of the planner:
- `h_o` is the wrench the hands apply on the object, [f; m] about its centre. For a
  bar carried against gravity its vertical force is +m_o·g. The paper's
  h_o = [0, 10, −117.72, 0, 0, 0] mixes conventions: its −117.72 N is that load as
  the robot feels it, and its +10 N the forward push on the bar.
- A wrench "on the robot" is what the environment or the object applies to it; the
  hands therefore feel −h_Ci.

These functions take casadi SX/MX/DM and return casadi values for the NLP, or take
numpy arrays and return numpy arrays at the control rate: the same equations.
"""

from __future__ import annotations

from collections.abc import Sequence

import casadi as ca
import numpy as np

Vector = "ca.SX | ca.DM | np.ndarray"


def as_casadi(x):
    """Numpy arrays become casadi DM; casadi values pass through."""
    if isinstance(x, (ca.SX, ca.MX, ca.DM)):
        return x
    return ca.DM(np.asarray(x, dtype=float))


def to_numpy(x) -> np.ndarray:
    """A numeric casadi value (or array) as a flat numpy array."""
    if isinstance(x, ca.DM):
        return np.asarray(x.full(), dtype=float).ravel()
    return np.asarray(x, dtype=float).ravel()


def numeric(*xs) -> bool:
    """True when every input is a number array: then the functions here compute in numpy.

    numpy is what the control-rate callers need (a casadi DM operation costs
    microseconds each); the NLP passes SX and gets SX, from the same formulas.
    """
    return all(not isinstance(x, (ca.SX, ca.MX, ca.DM)) for x in xs)


def cross(a, b) -> np.ndarray:
    """a × b for 3-vectors; np.cross's generality costs ~10 µs a call."""
    a1, a2, a3 = np.ravel(a)
    b1, b2, b3 = np.ravel(b)
    return np.array([a2 * b3 - a3 * b2, a3 * b1 - a1 * b3, a1 * b2 - a2 * b1])


def skew(v):
    """[v]× such that [v]× u = v × u."""
    if numeric(v):
        x, y, z = np.asarray(v, dtype=float).ravel()
        return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    v = as_casadi(v)
    z = 0 * v[0]
    return ca.vertcat(
        ca.horzcat(z, -v[2], v[1]),
        ca.horzcat(v[2], z, -v[0]),
        ca.horzcat(-v[1], v[0], z),
    )


def wrench_transform(r) -> ca.SX:
    """Eq. 4: W_Ci = [[I, 0], [−[r_Ci]×, I]], with r_Ci from contact i to the object centre.

    It maps a wrench [f; m] at the contact to the same wrench about the centre:
    m_o = m − r × f.
    """
    if numeric(r):
        w = np.eye(6)
        w[3:, :3] = -skew(r)
        return w
    r = as_casadi(r)
    eye = ca.DM.eye(3)
    return ca.vertcat(ca.horzcat(eye, ca.DM.zeros(3, 3)), ca.horzcat(-skew(r), eye))


def grasp_matrix(contacts: Sequence, center) -> ca.SX:
    """Eq. 3: W_C = [W_C1 … W_Cn], so that h_o = W_C h_C."""
    if numeric(center, *contacts):
        center = np.asarray(center, dtype=float)
        return np.hstack([wrench_transform(center - np.asarray(p, dtype=float)) for p in contacts])
    center = as_casadi(center)
    return ca.horzcat(*[wrench_transform(center - as_casadi(p)) for p in contacts])


def hand_wrenches(contacts: Sequence, center, h_o) -> list:
    """h_C = W_C⁺ h_o: the least-norm split of h_o between the hands (Eqs. 3-4).

    W_C has full row rank for two distinct grasp points, so W_C⁺ = W_Cᵀ (W_C W_Cᵀ)⁻¹.
    Returns one 6-vector [f; m] per hand: what that hand applies on the object.
    """
    w = grasp_matrix(contacts, center)
    if numeric(w, h_o):
        h_c = w.T @ np.linalg.solve(w @ w.T, np.asarray(h_o, dtype=float))
    else:
        h_c = w.T @ ca.solve(w @ w.T, as_casadi(h_o))
    return [h_c[6 * i : 6 * i + 6] for i in range(len(contacts))]


def on_robot(points: Sequence, hand_wrenches: Sequence) -> list[tuple]:
    """What the bar applies on the robot at each hand, (point, force, moment): −h_Ci, by Newton's third law."""
    return [(p, -h[:3], -h[3:]) for p, h in zip(points, hand_wrenches)]


def zmp(com, mass: float, gravity, wrenches: Sequence[tuple]) -> ca.SX:
    """Eqs. 1-2: the ground point p_R = (x, y, 0) where the horizontal moment vanishes.

    `wrenches` lists (point, force, moment) applied on the robot besides gravity and
    the ground. With F and M the sum of those forces and of their moments about the
    origin (gravity m g at the CoM included), Eq. 1 gives f_R = −F and Eq. 2,
    (p_R × f_R + M)ₓᵧ = 0, gives
        x = −M_y / F_z,   y = M_x / F_z.
    Eq. 2 as printed repeats p_Ci × f_Ci; the second term is the support's p_Si × f_Si.
    Leaving the support forces out of `wrenches` gives the FZMP.
    """
    if numeric(com, *(x for w in wrenches for x in w)):
        weight = mass * np.asarray(gravity, dtype=float)
        force, moment = weight.copy(), cross(com, weight)
        for point, f, m in wrenches:
            force = force + np.ravel(f)
            moment = moment + cross(point, f) + np.ravel(m)
        return np.array([-moment[1] / force[2], moment[0] / force[2]])
    weight = mass * as_casadi(gravity)
    force = weight
    moment = ca.cross(as_casadi(com), weight)
    for point, f, m in wrenches:
        f = as_casadi(f)
        force = force + f
        moment = moment + ca.cross(as_casadi(point), f) + as_casadi(m)
    return ca.vertcat(-moment[1] / force[2], moment[0] / force[2])
