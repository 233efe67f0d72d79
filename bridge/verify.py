"""The bridge's own check of a plan before it may be approved: the physics, re-derived.

A plan's `feasible`, its torques, ZMPs and contact points are the planner's claims,
and the bridge takes none of them on its word. From the plan it takes only the path
(q at [start_q, waypoint 0, …]), the support magnitudes γ there and the segment time,
and derives the rest with its own model (the URDF and the scene, planner.physics.check):

- the joint limits at every point of the path;
- the joint velocities along it, at the plan's segment times (planner.planning.stream),
  against the URDF's velocity limits;
- the supports: 0 ≤ γ ≤ the scene's max_support_force, loaded only where the link touches its edge or rim (γ·φ ≈ 0),
  at a point on the link, no link through an edge or rim (φ ≥ 0), and the wall's rules
  (the links on their side of it; a forearm through its round port, on its mesh);
- the grasp: the palms the bar's length apart (planar arms), or the 6-D weld of the
  start grasp (spatial arms);
- the torques at every point, by the arms' statics (τ = τ_g + τ_S + τ_h,
  planner.physics.controller), against the effort limits; and the plan's own τ at each
  waypoint, which must be that equilibrium of its γ up to a squeeze of the bar between
  the hands (`statics`): a torque that leans on a rim with more or less than the plan
  says, or pushes it tangentially as the paper's Eq. 10 does, is refused;
- the ZMP of Eqs. 1-4 with those supports, inside r_s (where the bridge faults), at
  every point and between them, where a support whose link does not touch carries
  nothing (planner.planning.between).

What it derives is what it then holds the stream to: the equilibrium torque along the
path, which every command's tau_ff must match; the support to hold with; and the
statics read backwards there, with which `Predictor` finds what each command would do
to the ZMP before the robot gets it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from planner.physics import ACTIVE_FORCE, Balance, Checker, Controller
from planner.planning import between, interpolate, phase_at, segment_times, stream_phase
from planner.world import World
from wire import schema

#: what the bridge allows a plan, each in its own unit: rounding, not a margin
JOINT_TOL = 1e-9  # rad
PENETRATION_TOL = 1e-5  # m: no link through an edge
FORCE_TOL = 1e-6  # N: a solver's γ ≥ 0 holds to its own tolerance
COMPLEMENTARITY_TOL = 1e-3  # N·m: γ·φ of a loaded support
GRASP_TOL = 1e-5  # m
TORQUE_TOL = 1e-6  # N·m
STATICS_TOL = 1e-6  # N·m: the plan's τ off the equilibrium of its γ, less any squeeze of the bar
ZMP_TOL = 1e-9  # m
#: the bridge's torque is sampled this many times per segment, and on both sides of each
#: point where a support engages or lets go (γ crosses ACTIVE_FORCE: the paper's Eq. 10 steps
#: there as N_S switches; the equilibrium is linear in γ and does not); a command's reference
#: is the linear interpolation of the samples at its phase: within 0.01 N·m of the torque at
#: the stream's own (q, γ) on the paper path, against a tolerance of 10% + 1 N·m
#: (tests/bridge/test_verify.py)
TAU_SAMPLES = 4
#: phase on each side of a support's switch at which the torque is sampled
SWITCH = 1e-9


class PlanRefused(Exception):
    """A plan the bridge will not approve; `rule` names the rule it breaks."""

    def __init__(self, rule: str, reason: str):
        super().__init__(reason)
        self.rule = rule


@dataclass(frozen=True, slots=True)
class Reference:
    """The verified plan at one phase (VerifiedPlan.at).

    Attributes:
        tau: (n,) N·m, the equilibrium by the bridge's model.
        reading: (k, n) N per N·m, G: the statics read backwards.
        support: (k,) N, the plan's γ.
        q: (n,) rad, the path there: where tau and reading were derived.
    """

    tau: np.ndarray
    reading: np.ndarray
    support: np.ndarray
    q: np.ndarray

    def pushed(self, tau: np.ndarray) -> np.ndarray:
        """(k,) N: the support a torque τ pushes, γ̂ = max(γ + G (τ − τ_ref), 0): the plan's own for its own torque."""
        return np.maximum(self.support + self.reading @ (tau - self.tau), 0.0)


@dataclass(frozen=True)
class VerifiedPlan:
    """A plan as the bridge derived it, ready to be approved.

    Attributes:
        plan_id, digest: the plan, and the SHA-256 of its bytes.
        rate_hz: the stream's rate: command seq is due seq / rate_hz s after the first.
        path: (P, n) rad, [start_q, waypoint 0, …].
        gamma: (P, k) N, the support at each point of the path.
        durations: (P − 1,) s, each segment's time (planner.planning.stream.segment_times).
        tau_phase: (S,) the phases at which tau_ref is sampled, 0 … P − 1.
        tau_ref: (S, n) N·m, the equilibrium by the bridge's own model along the path.
        reading: (S, k, n) N per N·m, the statics read backwards at the same phases
            (planner.physics.controller.Controller.with_reading): how much more each planned support
            a torque δτ off tau_ref pushes, δγ = G δτ.
        peak_velocity: rad/s, the fastest joint speed along the path.
        max_zmp: m, the ZMP's largest distance from the centre at the path's points.
    """

    plan_id: str
    digest: str
    rate_hz: float
    path: np.ndarray
    gamma: np.ndarray
    durations: np.ndarray
    tau_phase: np.ndarray
    tau_ref: np.ndarray
    reading: np.ndarray
    peak_velocity: float
    max_zmp: float

    @property
    def last(self) -> int:
        """The last phase: the path's last point."""
        return len(self.path) - 1

    def tau_at(self, phase: float) -> np.ndarray:
        """The reference torque at a phase: linear between the samples."""
        return self.at(phase).tau

    def at(self, phase: float) -> Reference:
        """The plan at a phase: its torque and reading linear between their samples, its support between the path's points."""
        i = int(np.clip(np.searchsorted(self.tau_phase, phase, side="right") - 1, 0, len(self.tau_phase) - 2))
        s = (phase - self.tau_phase[i]) / (self.tau_phase[i + 1] - self.tau_phase[i])
        tau = (1.0 - s) * self.tau_ref[i] + s * self.tau_ref[i + 1]
        reading = (1.0 - s) * self.reading[i] + s * self.reading[i + 1]
        return Reference(tau, reading, self.support_at(phase), interpolate(self.path, min(phase, self.last)))

    def phase_of(self, seq: int) -> float:
        """The phase of command seq: where the stream is seq / rate_hz s after its start, as the planner computes it."""
        return stream_phase(seq, self.rate_hz, self.durations)

    @property
    def duration(self) -> float:
        """s, the stream's length: its last command is due then."""
        return float(np.sum(self.durations))

    def phase_at(self, t: float) -> float:
        """The phase t s into the stream, the path's last point from its end on: where a ride-through is."""
        return min(phase_at(t, self.durations), float(self.last))

    def support_at(self, phase: float) -> np.ndarray:
        """(k,) N: the plan's support at `phase`, linear between the path's points as the stream's.

        Not the support of the point before it: between two points with their ZMP at
        r_s − margin, holding with the earlier (smaller) support put the measured ZMP
        1 mm outside r_s on the paper path, and the bridge faulted at its own hold.
        """
        return interpolate(self.gamma, min(phase, self.last))


class Verifier:
    """Derives a plan with the bridge's own model; built once per bridge, owns its Pinocchio data."""

    def __init__(self, world: World):
        self.world = world
        self.robot, self.scene = world.robot, world.scene
        self.checker = Checker(world.robot, world.scene, list(world.candidates), grasp=world.grasp)
        self.controller = Controller(world.robot, world.scene, list(world.candidates))
        self.names = [c.name for c in world.candidates]

    def verify(self, msg: schema.Plan, digest: str) -> VerifiedPlan:
        """The plan derived and checked, or PlanRefused naming the first rule it breaks."""
        robot = self.robot
        n, k = robot.nq, len(self.names)
        if msg.joint_names != robot.joint_names or msg.contact_names != self.names:
            raise PlanRefused("plan-model", f"plan {msg.plan_id} is for other joints or contacts than this robot's")
        if not msg.feasible or not msg.waypoints or any(w.status != "solved" for w in msg.waypoints):
            raise PlanRefused("plan-infeasible", f"plan {msg.plan_id} is not feasible: {msg.reason or 'no waypoint'}")
        try:
            path = np.array([schema.unpack(msg.start_q, n), *(schema.unpack(w.q, n) for w in msg.waypoints)])
            gamma = np.array([schema.unpack(msg.start_gamma, k), *(schema.unpack(w.gamma, k) for w in msg.waypoints)])
        except Exception as exc:  # a WireError: non-finite values
            raise PlanRefused("plan-values", f"plan {msg.plan_id}: {exc}") from None
        names = ["start", *(f"waypoint {w.index}" for w in msg.waypoints)]

        out = np.maximum(robot.q_min - path, path - robot.q_max)
        if np.any(out > JOINT_TOL):
            i, j = np.unravel_index(np.argmax(out), out.shape)
            raise PlanRefused(
                "joint-limit",
                f"plan {msg.plan_id}, {names[i]}: {robot.joint_names[j]} at {path[i, j]:.4f} rad is outside "
                f"[{robot.q_min[j]}, {robot.q_max[j]}]",
            )
        durations = segment_times(path, msg.segment_s)
        speed = np.abs(np.diff(path, axis=0)) / durations[:, None]
        over = speed / robot.model.velocityLimit
        if np.any(over > 1.0):
            i, j = np.unravel_index(np.argmax(over), over.shape)
            raise PlanRefused(
                "velocity",
                f"plan {msg.plan_id}, {names[i]} → {names[i + 1]}: {robot.joint_names[j]} at {speed[i, j]:.2f} rad/s "
                f"exceeds its limit {robot.model.velocityLimit[j]} rad/s",
            )
        if np.any(gamma < -FORCE_TOL):
            i, c = np.unravel_index(np.argmin(gamma), gamma.shape)
            raise PlanRefused("support", f"plan {msg.plan_id}, {names[i]}: {self.names[c]} pulls ({gamma[i, c]:.3f} N)")
        if np.any(gamma > self.scene.max_support_force + FORCE_TOL):
            i, c = np.unravel_index(np.argmax(gamma), gamma.shape)
            raise PlanRefused(
                "support-force",
                f"plan {msg.plan_id}, {names[i]}: {self.names[c]} carries {gamma[i, c]:.1f} N, over the "
                f"{self.scene.max_support_force:g} N the scene lets a support carry (max_support_force)",
            )
        max_zmp = 0.0
        for i, (q, g) in enumerate(zip(path, gamma)):
            ev = self.checker.evaluate(q, g, np.zeros(2))
            max_zmp = max(max_zmp, self._point(msg.plan_id, names[i], ev, measured=i == 0))
        gap = between(self.checker, path, gamma, self.scene.safe_radius + ZMP_TOL)
        if gap is not None:  # each point holds, but the stream between two of them would fault the bridge
            raise PlanRefused("zmp-between", f"plan {msg.plan_id}: {gap.words(self.scene.safe_radius)}")
        self._statics(msg, path, gamma, names)  # last: a lie about γ alone is first named by what it breaks
        phases = self._samples(gamma)
        tau, reading = zip(*(self.controller.with_reading(interpolate(path, p), interpolate(gamma, p)) for p in phases))
        return VerifiedPlan(
            msg.plan_id, digest, msg.rate_hz, path, gamma, durations, phases, np.array(tau), np.array(reading),
            float(speed.max()), max_zmp,
        )  # fmt: skip

    def _statics(self, msg: schema.Plan, path: np.ndarray, gamma: np.ndarray, names: list[str]) -> None:
        """Each waypoint's τ is the equilibrium of its γ: (I − B B⁺)(τ − τ_eq(q, γ)) = 0, B the squeeze's torque.

        What the plan says it streams must hold what it says the rims carry: a squeeze of the
        bar between the hands is free (it moves no support), anything else is a lie about γ.
        """
        n = self.robot.nq
        for i, w in enumerate(msg.waypoints, start=1):
            try:
                tau = schema.unpack(w.tau, n)
            except Exception as exc:  # a WireError: non-finite values
                raise PlanRefused("plan-values", f"plan {msg.plan_id}, {names[i]}: {exc}") from None
            off = tau - self.controller(path[i], gamma[i])
            B = self.controller.squeeze(path[i])
            off = off - B @ np.linalg.lstsq(B, off, rcond=None)[0]
            j = int(np.argmax(np.abs(off)))
            if abs(off[j]) > STATICS_TOL:
                raise PlanRefused(
                    "statics",
                    f"plan {msg.plan_id}, {names[i]}: its torque does not hold its support forces: "
                    f"{self.robot.joint_names[j]} {off[j]:+.4f} N·m off the equilibrium of its γ "
                    f"(τ = τ_g + τ_S + τ_h; the paper's Eq. 10 is not an equilibrium with frictionless rims)",
                )

    @staticmethod
    def _samples(gamma: np.ndarray) -> np.ndarray:
        """Phases to sample the torque at: TAU_SAMPLES a segment, and either side of every support switch."""
        phases = [np.linspace(0.0, len(gamma) - 1, TAU_SAMPLES * (len(gamma) - 1) + 1)]
        a, b = gamma[:-1] - ACTIVE_FORCE, gamma[1:] - ACTIVE_FORCE
        for i, c in zip(*np.nonzero(a * b < 0)):
            s = i + a[i, c] / (a[i, c] - b[i, c])
            phases.append([s - SWITCH, s + SWITCH])
        return np.unique(np.clip(np.concatenate(phases), 0.0, len(gamma) - 1))

    def _point(self, plan_id: str, where: str, ev, measured: bool) -> float:
        """One point of the path against every rule; returns its ZMP's distance from the centre.

        The start is where the robot was measured, in the support measured there (which the
        bridge compares with its own measurement at approval): its contacts are as sensed,
        not as planned, so only its torques and its ZMP are checked.
        """
        robot, scene = self.robot, self.scene
        for c in () if measured else ev.contacts:
            if c.phi < -PENETRATION_TOL:
                raise PlanRefused("support", f"plan {plan_id}, {where}: {c.name}'s link is {-c.phi:.2e} m through its edge")
            if c.gamma > ACTIVE_FORCE and c.gamma * max(c.phi, 0.0) > COMPLEMENTARITY_TOL:
                raise PlanRefused(
                    "support", f"plan {plan_id}, {where}: {c.gamma:.2f} N on {c.name}, whose link is {c.phi:.4f} m from its edge"
                )
            if c.gamma > ACTIVE_FORCE and not c.t_range[0] - 1e-6 <= c.t <= c.t_range[1] + 1e-6:
                raise PlanRefused("support", f"plan {plan_id}, {where}: {c.name}'s support is off its link")
        for rule, clearance in () if measured else ev.wall:
            if clearance < -PENETRATION_TOL:
                raise PlanRefused("support", f"plan {plan_id}, {where}: {rule}: broken by {-clearance:.2e}")
        if ev.grasp_error > GRASP_TOL and not measured:
            raise PlanRefused("grasp", f"plan {plan_id}, {where}: the palms are {ev.grasp_error:.2e} off their grasp on the bar")
        over = np.abs(ev.tau) - robot.effort_limit
        if np.any(over > TORQUE_TOL):
            j = int(np.argmax(over))
            raise PlanRefused(
                "torque",
                f"plan {plan_id}, {where}: the equilibrium gives {robot.joint_names[j]} {ev.tau[j]:.2f} N·m, beyond its "
                f"limit {robot.effort_limit[j]} N·m",
            )
        zmp = float(np.linalg.norm(ev.zmp - scene.zmp_desired))
        if zmp > scene.safe_radius + ZMP_TOL:
            raise PlanRefused(
                "zmp",
                f"plan {plan_id}, {where}: with its supports the ZMP is {zmp:.4f} m from the centre, outside the "
                f"safe circle r_s = {scene.safe_radius}",
            )
        return zmp


@dataclass(frozen=True)
class Prediction:
    """What one command would do to the robot, by the bridge's model.

    Attributes:
        gamma: (k,) N, the support the command's torque pushes at its q_des (Predictor).
        lost: (k,) bool, where γ̂ is pushed onto a link that the command's q_des lifts
            farther than CONTACT_TOLERANCE from its edge or rim: it carries nothing.
        zmp: m, the ZMP's distance from the centre at q_des with γ̂ (Eqs. 1-4,
            planner.physics.balance).
        names: the candidates, for the words.
    """

    gamma: np.ndarray
    lost: np.ndarray
    zmp: float
    names: tuple[str, ...]

    def words(self, limit: float) -> str:
        lifted = [n for n, gone in zip(self.names, self.lost) if gone]
        pushed = ", ".join(f"{n} {g:.1f} N" for n, g in zip(self.names, self.gamma) if g > 0 and n not in lifted) or "none"
        return (
            f"would put the ZMP {self.zmp:.4f} m from the centre, outside the safe circle r_s = {limit}"
            f" (supports pushed: {pushed}" + (f"; lifted off: {', '.join(lifted)}" if lifted else "") + ")"
        )


class Predictor:
    """What a command would do to the ZMP, before the robot gets it (Guard.command, every command).

    The command's torque is read at the command's own q_des: γ̂ = max(γ + G(q_des) (τ − τ_eq(q_des)), 0),
    with τ_eq and G the equilibrium and its reading backwards there (Controller.with_reading), γ the
    plan's support at the phase less what q_des lifts off; exact for the plan's own torque. Reading it against the plan's q
    instead (Reference.pushed) let through 0.015 rad on the paper's left shoulder that the simulated
    robot, which solves the statics at q_des, measured 2.7 mm outside r_s (tests/bridge/test_verify.py).
    The geometry is not linearised either: it is Eqs. 1-5 at q_des (planner.physics.balance), so a
    support that q_des lifts off carries nothing, whatever the torque. Within the stream's tolerances
    both happen: 0.015 rad on the paper's left shoulder lifts its forearm off the rim, and 1.09 τ +
    0.95 N·m presses both edges with less than planned; each puts the ZMP outside r_s.
    """

    def __init__(self, world: World):
        self.balance = Balance(world.robot, world.scene, list(world.candidates))
        self.controller = Controller(world.robot, world.scene, list(world.candidates))
        self.centre = world.scene.zmp_desired
        self.names = tuple(c.name for c in world.candidates)

    def __call__(self, q: np.ndarray, tau: np.ndarray, ref: Reference) -> Prediction:
        """At q_des, with the support γ̂ that the command's torque τ pushes there, against the plan's at its phase."""
        # a support q_des lifts off carries nothing, and what the torque pushed on it goes elsewhere: the
        # reading is of the supports that still touch (a plan's reading of both, 3.1 N kept on the paper's
        # right edge where the simulated robot, solving the statics, measured 0.4 N)
        if np.array_equal(q, ref.q):  # on the path: the plan's own reading there (the genuine stream's case)
            gamma = ref.pushed(tau)
            zmp, lost = self.balance(q, gamma)
            return Prediction(gamma, lost, math.hypot(*(zmp - self.centre)), self.names)
        lifted = self.balance(q, ref.support)[1]
        touching = np.where(lifted, 0.0, ref.support)
        tau_eq, reading = self.controller.with_reading(q, touching)
        gamma = np.maximum(touching + reading @ (tau - tau_eq), 0.0)
        zmp, lost = self.balance(q, gamma)
        return Prediction(gamma, lost | lifted, math.hypot(*(zmp - self.centre)), self.names)
