"""Candidate support contacts between an arm link and a port edge (Eqs. 5 and 8).

A link is a capsule: its axis segment [a, b] (from its joint to its child joint, as
in the URDF) swollen by its collision radius ρ. A port edge is a point e of the
arm plane. With u the unit axis and n = ω × u the in-plane normal (ω the joint
axis), the signed distance of Eq. 5 is
    φ = σ n·(e − a) − ρ,
where σ = ±1 is the side of the link the edge is on in the initial configuration.
Keeping φ ≥ 0 with a fixed σ forbids the link from passing through the edge, which
an unsigned distance would allow. It is the distance to the segment while the foot
of the perpendicular lies on it: t = u·(e − a)/ℓ ∈ [0, 1].

Force model (Eq. 8), used by the NLP, the ZMP and the torques alike: frictionless,
normal to the link, of magnitude γ, pushing the link away from the edge,
    f_S = −σ γ n.
The paper's ½ in Eq. 8 is left out: γ here is the force itself, in newtons.

This is the contact model of the paper's 2.5D robot (`Robot.planar`); a spatial arm
leans on a round port's rim (planner.physics.rim), through the same `ContactGeometry`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import casadi as ca
import numpy as np
import pinocchio as pin

from planner.model import Robot, joint_axis
from planner.physics.statics import as_casadi, cross, numeric
from planner.scene import Scene

#: a support carries force, and enters N_S (Eq. 11), above this (N)
ACTIVE_FORCE = 1e-3
#: m: a link within this of its edge or rim touches it and can carry force; farther, a force
#: the plan asks of it is not there (the simulated robot's contact, the stream's check)
CONTACT_TOLERANCE = 2e-3


@dataclass(frozen=True)
class ContactGeometry:
    """Where a candidate stands at one configuration (numpy or casadi values).

    Attributes:
        phi: m, Eq. 5's signed distance: ≥ 0 apart, 0 touching.
        t: where along the link's axis the contact falls, 0 at its joint, 1 at its child joint.
        axis_point: (3,) m, the point of the link's axis the force acts through.
        normal: (3,) the unit normal of the link there (planar: n = ω × u).
        direction: (3,) the unit force on the robot per newton of γ: normal to the link,
            away from the environment point (Eq. 8).
        point: (3,) m, the point of the link's surface nearest the environment (it when φ = 0).
        segment: the link's axis ends (a, b), m.
    """

    phi: ca.SX
    t: ca.SX
    axis_point: ca.SX
    normal: ca.SX
    direction: ca.SX
    point: ca.SX
    segment: tuple[ca.SX, ca.SX]

    def force(self, gamma) -> ca.SX:
        """Eq. 8 (without the ½): the force on the robot, γ along `direction`."""
        return gamma * self.direction


def held(geo: ContactGeometry, gamma: ca.SX) -> tuple[tuple, ca.SX]:
    """A support as a compiled check sees it: (its wrench on the robot as statics.zmp takes it, lost).

    Lost where γ > ACTIVE_FORCE is asked of a link farther than CONTACT_TOLERANCE from its
    edge or rim: it carries nothing; nor does an unloaded one. The force acts through the
    link's axis point (Eq. 8).
    """
    loaded = gamma > ACTIVE_FORCE
    gone = ca.logic_and(loaded, geo.phi > CONTACT_TOLERANCE)
    carried = ca.if_else(ca.logic_and(loaded, ca.logic_not(gone)), gamma, 0.0)
    return (geo.axis_point, geo.force(carried), ca.DM.zeros(3)), gone


class SupportCandidate(Protocol):
    """What the planner asks of a support candidate, a port's edge (here) or its rim (planner.physics.rim)."""

    name: str
    arm: str
    link: str
    joint: int
    radius: float
    segment_local: tuple[np.ndarray, np.ndarray]
    extra: int  # its own NLP variables (a rim's ψ)

    @property
    def env_point(self) -> np.ndarray: ...

    @property
    def t_range(self) -> tuple[float, float]: ...

    def geometry(self, R, p, axis, extra=None) -> ContactGeometry: ...

    def rows(self, geo: ContactGeometry, cons) -> None: ...

    def clearances(self, geo: ContactGeometry) -> list[tuple[str, float]]: ...


@dataclass(frozen=True)
class Candidate:
    """One (link, port edge) pair that may carry a support force.

    Attributes:
        name, arm, link: e.g. "left_arm/left_port.right_edge", its arm, its support link.
        joint: the joint that moves the link.
        env_point: (3,) m, the port edge.
        side: σ, the side of the link the edge is on at the start (+1 along n).
        radius: ρ, m.
        segment_local: the link's axis segment in its joint frame, m.
    """

    name: str
    arm: str
    link: str
    joint: int
    env_point: np.ndarray
    side: float
    radius: float
    segment_local: tuple[np.ndarray, np.ndarray]

    #: NLP variables of its own (a rim's ψ); an edge has none
    extra = 0

    @property
    def length(self) -> float:
        return float(np.linalg.norm(self.segment_local[1] - self.segment_local[0]))

    @property
    def t_range(self) -> tuple[float, float]:
        """Where along the link (as t) a contact may be: the whole segment."""
        return 0.0, 1.0

    def geometry(self, R, p, axis, extra=None) -> ContactGeometry:
        return geometry(self, R, p, axis)

    def rows(self, geo: ContactGeometry, cons) -> None:
        """Its rows of the NLP: φ ≥ 0 (Eq. 5) and the contact on the link, 0 ≤ t ≤ 1."""
        cons.add(geo.phi, 0.0, ca.inf, f"phi {self.name}")
        cons.add(geo.t, 0.0, 1.0, f"contact on link {self.name}")

    def clearances(self, geo: ContactGeometry) -> list[tuple[str, float]]:
        """Rows beyond φ and t that the check re-derives: an edge has none (the wall rules hold the rest)."""
        return []


def geometry(candidate: Candidate, R, p, axis) -> ContactGeometry:
    """Eq. 5's φ for a link whose joint frame is (R, p) and whose joint axis is `axis`.

    numpy inputs give numpy values (control rate), casadi inputs casadi ones (the NLP).
    """
    a_local, b_local = candidate.segment_local
    e = candidate.env_point
    if numeric(R, p, axis):
        R, p, axis = (np.asarray(v, dtype=float) for v in (R, p, axis))
        cross_, dot = cross, np.dot
    else:
        R, p, axis = as_casadi(R), as_casadi(p), as_casadi(axis)
        a_local, b_local, e = ca.DM(a_local), ca.DM(b_local), ca.DM(e)
        cross_, dot = ca.cross, ca.dot
    a = p + R @ a_local
    b = p + R @ b_local
    u = (b - a) / candidate.length
    n = cross_(axis, u)
    along = dot(u, e - a)
    phi = candidate.side * dot(n, e - a) - candidate.radius
    axis_point = a + along * u
    sigma = candidate.side
    return ContactGeometry(
        phi=phi,
        t=along / candidate.length,
        axis_point=axis_point,
        normal=n,
        direction=-sigma * n,
        point=axis_point + sigma * candidate.radius * n,
        segment=(a, b),
    )


def side_of(R, p, axis, candidate_env_point: np.ndarray, segment_local) -> float:
    """σ: the side (+1 along n, −1 against) of the link axis the edge lies on."""
    a = np.asarray(p) + np.asarray(R) @ segment_local[0]
    b = np.asarray(p) + np.asarray(R) @ segment_local[1]
    u = (b - a) / np.linalg.norm(b - a)
    n = np.cross(np.asarray(axis), u)
    d = float(n @ (candidate_env_point - a))
    return 1.0 if d >= 0 else -1.0


def candidates(robot: Robot, scene: Scene, q: np.ndarray) -> list[Candidate]:
    """Every (support link, port edge) pair of the scene, with the side σ each edge is on at q."""
    model = robot.model
    data = model.createData()
    pin.forwardKinematics(model, data, np.asarray(q, dtype=float))
    out = []
    for arm in scene.arms:
        joint = robot.link_joint(arm.support_link)
        segment = robot.link_segment_local(arm.support_link)
        M = data.oMi[joint]
        axis = M.rotation @ joint_axis(model.joints[joint])
        for edge, x in scene.ports[arm.port].edges().items():
            e = np.array([x, scene.wall_y, robot.arm_height])
            out.append(
                Candidate(
                    name=f"{arm.name}_arm/{arm.port}_port.{edge}",
                    arm=arm.name,
                    link=arm.support_link,
                    joint=joint,
                    env_point=e,
                    side=side_of(M.rotation, M.translation, axis, e, segment),
                    radius=robot.radius(arm.support_link),
                    segment_local=segment,
                )
            )
    return out
