"""Support contact between a forearm and a round port's rim, in 3D (Eqs. 5 and 8).

The port is a circle in the wall plane: centre c, radius R, and the rim basis
(e₁, e₂) in the wall, so that its points are
    e(ψ) = c + R (cos ψ e₁ + sin ψ e₂)     (ψ = −90°: the bottom; e₁ = +x, e₂ = +z)
The forearm is a capsule about its axis a + s u (its joint's origin a, u towards its
child joint), of radius ρ; its collision mesh lies on s ∈ [s_lo, s_hi].

Non-penetration (Eq. 5) is the exact distance from the rim to the axis, with the rim
angle ψ as a variable of the NLP:
    p_a = a + (u·(e − a)) u,   r = p_a − e,   φ = ‖r‖ − ρ ≥ 0,
    r·t(ψ) = 0                     e is a critical point of ‖r‖² (t = de/dψ / R)
    R(1 − (u·t)²) + r·(e − c)/R ≥ 0   … and a minimum, not the far rim's maximum
Without the last row the solver met φ ≥ 0 by moving ψ to the far side of the port.
The axis must cross the wall inside the port (R² − ‖x_c − c‖² ≥ 0, x_c the crossing
point), on the forearm's mesh (s_cross, and the contact's s_e, in [s_lo, s_hi]), and
pointing into the glovebox (n·u ≥ NU_MIN).

Why not the crossing formula φ = (R − ρ) − ‖x_c − c‖? A forearm tilted by α from the wall
normal cuts the wall in an ellipse of semi-axis ρ/cos α, not a circle of ρ, so the
crossing formula lets it into the rim by up to ρ(1/cos α − 1): measured, 1.05 mm at
10°, 4.2 mm at 20°, 9.3 mm at 30°, 16.2 mm at 40° (tests/planner/physics/test_rim.py), and its
contact point and normal are those of an approximate point. The exact form costs a
variable and three rows per forearm.

Force model (Eq. 8), in the NLP, the ZMP and the torques alike: frictionless, normal
to the forearm's axis, from the rim towards the axis, i.e. towards the port's centre,
    f_S = γ r / ‖r‖   at p_a,
of magnitude γ in newtons (the paper's ½ left out, as in planner.physics.contact).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from planner.physics.contact import ContactGeometry
from planner.physics.statics import as_casadi, numeric

#: n·u: the forearm points into the glovebox, within 78° of the wall's normal (cos 78° ≈ 0.2):
#: the rim rows lose meaning as the forearm lies flat against the wall
NU_MIN = 0.2
#: angles (rad) sampled before Newton's method finds the rim point nearest the axis
SAMPLES = 64
NEWTON = 12
_SAMPLED = np.linspace(-np.pi, np.pi, SAMPLES, endpoint=False)
_SAMPLED_COS, _SAMPLED_SIN = np.cos(_SAMPLED), np.sin(_SAMPLED)  # once: a third of `nearest`'s time was making them


@dataclass(frozen=True)
class RimGeometry(ContactGeometry):
    """A rim candidate at one configuration (ContactGeometry's fields, and the rim's own).

    Attributes:
        rim: (3,) m, the rim point e(ψ).
        psi: rad, its angle.
        stationary: m², r·t: 0 at the rim point nearest the axis.
        curvature: m, ≥ 0 there when it is a minimum of the distance.
        inside: m², R² − ‖x_c − c‖²: ≥ 0 when the axis crosses the wall inside the port.
        t_cross: where along the forearm (as t) the axis crosses the wall.
        nu: n·u, the cosine of the forearm's angle to the wall's normal.
    """

    rim: ca.SX = None
    psi: ca.SX = None
    stationary: ca.SX = None
    curvature: ca.SX = None
    inside: ca.SX = None
    t_cross: ca.SX = None
    nu: ca.SX = None


@dataclass(frozen=True)
class RimCandidate:
    """One forearm against its port's rim.

    Attributes:
        name, arm, link: e.g. "left_arm/left_port.rim", its arm, its forearm link.
        joint: the joint that moves the forearm.
        center: (3,) m, the port's centre.
        port_radius: R, m.
        wall_normal: (3,) the wall's normal, from the robot into the glovebox.
        e1, e2: (3,) the rim basis in the wall plane.
        radius: ρ, the forearm capsule's, m.
        segment_local: the forearm's axis segment in its joint frame, m.
        span: (s_lo, s_hi) m, where along the axis its collision mesh is.
    """

    name: str
    arm: str
    link: str
    joint: int
    center: np.ndarray
    port_radius: float
    wall_normal: np.ndarray
    e1: np.ndarray
    e2: np.ndarray
    radius: float
    segment_local: tuple[np.ndarray, np.ndarray]
    span: tuple[float, float]

    #: its own NLP variable: the rim angle ψ
    extra = 1

    @property
    def length(self) -> float:
        return float(np.linalg.norm(self.segment_local[1] - self.segment_local[0]))

    @property
    def env_point(self) -> np.ndarray:
        """The port's centre: where the rim is anchored (the contact point itself moves with ψ)."""
        return self.center

    @property
    def t_range(self) -> tuple[float, float]:
        """The mesh's span as t: the rim touches, and the axis crosses the wall, only there."""
        return self.span[0] / self.length, self.span[1] / self.length

    def rim_point(self, psi) -> np.ndarray:
        return self.center + self.port_radius * (np.cos(psi) * self.e1 + np.sin(psi) * self.e2)

    def geometry(self, R, p, axis=None, psi=None) -> RimGeometry:
        """The rim against the forearm whose joint frame is (R, p), at rim angle ψ.

        numpy inputs give numpy values, and ψ defaults to the rim point nearest the
        axis (`nearest`): what the check, the controller and the simulator use.
        casadi inputs need ψ (the NLP's variable).
        """
        return geometry(self, R, p, psi)

    def rows(self, geo: RimGeometry, cons) -> None:
        """Its rows of the NLP (module docstring)."""
        lo, hi = self.t_range
        cons.add(geo.phi, 0.0, ca.inf, f"phi {self.name}")
        cons.add(geo.stationary, 0.0, 0.0, f"nearest rim point {self.name}")
        cons.add(geo.curvature, 0.0, ca.inf, f"nearest rim point is a minimum {self.name}")
        cons.add(geo.inside, 0.0, ca.inf, f"crosses inside the port {self.name}")
        cons.add(geo.t, lo, hi, f"contact on link {self.name}")
        cons.add(geo.t_cross, lo, hi, f"the forearm's mesh at the wall {self.name}")
        cons.add(geo.nu, NU_MIN, ca.inf, f"into the glovebox {self.name}")

    def clearances(self, geo: RimGeometry) -> list[tuple[str, float]]:
        """The rows the check re-derives as margins (≥ 0 when they hold), in m or as n·u."""
        lo, hi = self.t_range
        length = self.length
        return [
            (f"{self.link} crosses the wall inside its port", self.port_radius - float(np.sqrt(max(0.0, r2(self, geo))))),
            (f"{self.link}'s mesh at the wall", length * min(float(geo.t_cross) - lo, hi - float(geo.t_cross))),
            (f"{self.link} into the glovebox", float(geo.nu) - NU_MIN),
        ]


def r2(c: RimCandidate, geo: RimGeometry) -> float:
    """‖x_c − c‖² from the inside row: R² − inside."""
    return c.port_radius**2 - float(geo.inside)


def geometry(c: RimCandidate, R, p, psi=None) -> RimGeometry:
    """The exact rim-to-axis geometry (module docstring); numpy or casadi, as the inputs."""
    if numeric(R, p, psi):
        R, p = np.asarray(R, dtype=float), np.asarray(p, dtype=float)
        dot, sqrt, cos, sin = np.dot, np.sqrt, np.cos, np.sin
        a_l, b_l, center, n, e1, e2 = c.segment_local[0], c.segment_local[1], c.center, c.wall_normal, c.e1, c.e2
    else:
        R, p, psi = as_casadi(R), as_casadi(p), as_casadi(psi)
        dot, sqrt, cos, sin = ca.dot, ca.sqrt, ca.cos, ca.sin
        a_l, b_l, center, n, e1, e2 = (ca.DM(v) for v in (*c.segment_local, c.center, c.wall_normal, c.e1, c.e2))
    a, b, u = _axis(c, R, p, a_l, b_l)
    length = c.length
    if psi is None:
        psi = nearest(a, u, c)
    nu = dot(n, u)
    s_cross = dot(n, center - a) / nu
    x_c = a + s_cross * u
    rim = center + c.port_radius * (cos(psi) * e1 + sin(psi) * e2)
    tangent = -sin(psi) * e1 + cos(psi) * e2
    s_e = dot(u, rim - a)
    axis_point = a + s_e * u
    r = axis_point - rim
    dist = sqrt(dot(r, r) + 1e-18)  # > 0 always: the rim is never on the axis while φ ≥ 0
    direction = r / dist
    ut = dot(u, tangent)
    return RimGeometry(
        phi=dist - c.radius,
        t=s_e / length,
        axis_point=axis_point,
        normal=direction,
        direction=direction,
        point=axis_point - c.radius * direction,
        segment=(a, b),
        rim=rim,
        psi=psi,
        stationary=dot(r, tangent),
        curvature=c.port_radius * (1 - ut * ut) + dot(r, rim - center) / c.port_radius,
        inside=c.port_radius**2 - dot(x_c - center, x_c - center),
        t_cross=s_cross / length,
        nu=nu,
    )


def _axis(c: RimCandidate, R, p, a_l, b_l):
    """The forearm's axis ends a, b and its unit direction u, for the joint frame (R, p)."""
    a, b = p + R @ a_l, p + R @ b_l
    return a, b, (b - a) / c.length


def nearest_at(c: RimCandidate, R: np.ndarray, p: np.ndarray) -> float:
    """rad: `nearest` for the forearm whose joint frame is (R, p), numpy (what `Checker.held` passes its compiled geometry)."""
    a, _, u = _axis(c, R, p, *c.segment_local)
    return nearest(a, u, c)


def nearest(a: np.ndarray, u: np.ndarray, c: RimCandidate) -> float:
    """rad: the rim angle ψ whose point is nearest the axis line a + s u.

    With w₀ = c − a, α_i = w₀·e_i, β_i = u·e_i and the rim's radius R,

        d²(ψ) = ‖w₀‖² + R² + 2R(α₁ cos ψ + α₂ sin ψ) − (u·w₀ + R(β₁ cos ψ + β₂ sin ψ))²,

    a trigonometric polynomial of degree 2 in ψ: at most two minima. The best of
    SAMPLES angles, then Newton's method on d²'(ψ) = 0 (in scalars: this runs at the
    control rate), finds the global one to machine precision.
    """
    w0 = c.center - a
    R = c.port_radius
    a1, a2 = float(w0 @ c.e1), float(w0 @ c.e2)
    b1, b2, uw = float(u @ c.e1), float(u @ c.e2), float(u @ w0)
    cs, sn = _SAMPLED_COS, _SAMPLED_SIN
    d2 = 2 * R * (a1 * cs + a2 * sn) - (uw + R * (b1 * cs + b2 * sn)) ** 2
    psi = float(_SAMPLED[int(np.argmin(d2))])
    for _ in range(NEWTON):
        cs, sn = math.cos(psi), math.sin(psi)
        m = uw + R * (b1 * cs + b2 * sn)  # u·w
        m1 = R * (b2 * cs - b1 * sn)  # its derivative
        m2 = -R * (b1 * cs + b2 * sn)  # its second
        g = 2 * R * (a2 * cs - a1 * sn) - 2 * m * m1
        h = -2 * R * (a1 * cs + a2 * sn) - 2 * (m1 * m1 + m * m2)
        step = g / h if h > 0 else g  # off a minimum's basin: a gradient step
        step = min(max(step, -0.2), 0.2)
        psi -= step
        if abs(step) < 1e-14:
            break
    return math.atan2(math.sin(psi), math.cos(psi))


def nearest_expr(c: RimCandidate, R: ca.SX, p: ca.SX) -> ca.SX:
    """`nearest_at` as a casadi expression of the joint frame (R, p), for the compiled checks (planner.physics.balance).

    The same steps: the best of SAMPLES angles (a chain of comparisons, where `nearest`
    takes an argmin), then all NEWTON steps (converged ones move ψ by nothing: no early
    exit). tests/planner/test_rim.py holds the two to each other.
    """
    a, _, u = _axis(c, R, p, *(ca.DM(v) for v in c.segment_local))
    w0 = ca.DM(c.center) - a
    R = c.port_radius
    e1, e2 = ca.DM(c.e1), ca.DM(c.e2)
    a1, a2, b1, b2, uw = ca.dot(w0, e1), ca.dot(w0, e2), ca.dot(u, e1), ca.dot(u, e2), ca.dot(u, w0)
    best, psi = None, None
    for angle, cs, sn in zip(_SAMPLED, _SAMPLED_COS, _SAMPLED_SIN):
        d2 = 2 * R * (a1 * cs + a2 * sn) - (uw + R * (b1 * cs + b2 * sn)) ** 2
        if best is None:
            best, psi = d2, ca.SX(float(angle))
        else:  # strictly less: the first of equal samples, as np.argmin's
            psi = ca.if_else(d2 < best, float(angle), psi)
            best = ca.fmin(best, d2)
    for _ in range(NEWTON):
        cs, sn = ca.cos(psi), ca.sin(psi)
        m = uw + R * (b1 * cs + b2 * sn)
        m1 = R * (b2 * cs - b1 * sn)
        m2 = -R * (b1 * cs + b2 * sn)
        g = 2 * R * (a2 * cs - a1 * sn) - 2 * m * m1
        h = -2 * R * (a1 * cs + a2 * sn) - 2 * (m1 * m1 + m * m2)
        step = ca.fmin(ca.fmax(ca.if_else(h > 0, g / h, g), -0.2), 0.2)
        psi = psi - step
    return ca.atan2(ca.sin(psi), ca.cos(psi))


def candidates(robot, scene) -> list[RimCandidate]:
    """One rim candidate per arm: its support link (the forearm) against its port's rim."""
    normal = np.array([0.0, 1.0, 0.0])  # the wall is the plane y = wall_y; the glovebox is at +y
    e1, e2 = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])
    out = []
    for arm in scene.arms:
        port = scene.ports[arm.port]
        out.append(
            RimCandidate(
                name=f"{arm.name}_arm/{arm.port}_port.rim",
                arm=arm.name,
                link=arm.support_link,
                joint=robot.link_joint(arm.support_link),
                center=scene.port_center(arm.port),
                port_radius=port.radius,
                wall_normal=normal,
                e1=e1,
                e2=e2,
                radius=robot.radius(arm.support_link),
                segment_local=robot.link_segment_local(arm.support_link),
                span=robot.span(arm.support_link),
            )
        )
    return out
