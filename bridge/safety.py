"""The bridge's safety authority: what may reach the robot, decided here alone.

`Guard` is a plain state machine over numpy arrays and nanosecond times, with no
Zenoh in it, so every rule is tested directly. The bridge service feeds it the
messages and its monotonic clock, and sends the robot only what it returns. Its
modes are the wire's (wire.schema.Mode).

Every message may lie. The guard holds a command to the plan the bridge verified
itself (bridge.verify) and to its own monotonic clock:
- seq only increases, by no more than seq_slack plus two per stream period since
  the last accepted command, and its stream time (seq / rate) runs no faster than
  the bridge's clock from the first command on (max_age of slack: that first one
  may have come late);
- the phase is the plan's at that seq: the bridge derives it (planner.planning.stream),
  so a command cannot jump ahead on the path;
- a command is stale when it arrived more than max_age after the freshest of its
  stream: the sender's stamps are compared with each other on the bridge's clock,
  so no skew between the machines' clocks and no step of the bridge's wall clock
  enters (a step of the sender's clock makes its commands stale or "from the
  future", and the watchdog holds);
- q_des stays on the path at its phase and within the joint limits; no farther than max_step from
  where the bridge is on the path (the last accepted command's time, run on by the bridge's clock:
  a stream that resumes on the path is accepted after a stall, one that lags or leaps is not,
  "jump"); and no farther than max_step ("step") and no faster than the URDF's joint velocities
  from what the robot was last sent (a command, or the ride-through's reference);
- tau_ff is the verified torque (the equilibrium of the plan) at its phase, within tau_relative + tau_absolute;
- what q_des and tau_ff (clamped to the efforts) would do keeps the ZMP inside r_s, by the
  bridge's model (bridge.verify.Predictor): the tolerances above are filters, not physics.
  Within them a command can still unload a rim (1.09 τ + 0.95 N·m does on the paper path, read
  by the simulated robot's statics, and so does 0.015 rad on the paper's left shoulder, which
  lifts its forearm off): the ZMP would leave
  the circle and the bridge fault, so such a command never reaches the robot.

A stream that goes quiet is ridden through (`Guard.tick`), as IHMC's controller integrates a
streamed input forward for its `stream_integration_duration`: once no valid command has come
for a period plus ride_margin_ms, and while the planner's liveliness token is there, the
bridge sends the robot its own verified reference (q and τ of the plan, at the phase its clock
gives from the last accepted command) under the step, velocity and ZMP rules a command meets,
for at most ride_through_ms, then holds. What it rides comes out of a budget of ride_through_ms
that the live stream earns back at ride_refill (a tenth): a sender that lands one valid command
per ride cannot keep the bridge riding. A command that comes back takes over; one more than a
period and ride_margin_ms behind where the ride has taken the robot is refused ("behind"), so
none takes it back along the path. Without a ride (none configured, or no token) the watchdog
holds after watchdog_ms, as before (and before the first command, first_command_ms). Nothing
else waits for the ride: an abort, a fault and the loss of the planner's token hold at once,
and the measured ZMP is checked in every mode.
"""

from __future__ import annotations

import collections
import functools
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from bridge.errors import BridgeError
from bridge.verify import ZMP_TOL, Prediction, Predictor, Reference, VerifiedPlan
from planner.physics import Controller
from planner.planning import interpolate
from planner.world import World
from wire.schema import LATCHED, MOVING, Mode, clip


@dataclass(frozen=True)
class Rules:
    """The bridge's tunable rules. These defaults are the product's: the CLI's flags read them here."""

    path_tolerance: float = 0.02  # rad, |q_des − the approved path at its phase|∞
    #: rad, |q − what the robot was last sent|∞ for a command or a ride's reference, and |q_des − where
    #: the bridge is on the path|∞ for a command
    max_step: float = 0.02
    start_tolerance: float = 0.02  # rad, |plan start − measured q|∞ to approve
    #: N, a plan's starting support against the measured one, to approve: 10% of it plus this
    #: (the sensor's noise, 0.5 N in the simulator's test of it, four times over)
    start_force_tolerance: float = 2.0
    watchdog_ms: float = 20.0  # no valid command for this long while executing, and no ride-through → HOLD
    #: ms the bridge follows the verified plan alone when the stream goes quiet, then HOLD (0: never).
    #: This machine stalls a process for 30-95 ms now and then (benchmarks.runtime's longest gaps), and
    #: each such stall used to cost an abort-reset-replan; 100 ms covers them, and is still short against
    #: the supervisor's own reaction (an abort is a human's, a few hundred ms). On the paper path at
    #: the product's pace (0.5 s a waypoint) 100 ms of the plan is 1 cm of the bar, and 0.046 rad of
    #: its fastest joint (0.46 rad/s): planned motion, verified, and no more of it
    ride_through_ms: float = 100.0
    #: ms past the stream's period before the ride-through starts: 4x the 1 kHz stream's jitter p99
    #: here (0.76-1.05 ms, benchmarks.runtime), so jitter alone does not start one
    ride_margin_ms: float = 4.0
    #: ms of ride-through one ms of live stream earns back, up to ride_through_ms: so a sender that lands
    #: one valid command every ride-through cannot keep the bridge riding; one stall a second is ridden
    ride_refill: float = 0.1
    max_age_ms: float = 50.0  # a command this much older (or newer) than the freshest of its stream is refused
    first_command_ms: float = 1000.0  # ARMED with no stream for this long → HOLD
    #: tau_ff may differ from the verified torque by this share of it plus tau_absolute (N·m), per
    #: joint: the stream computes it at its own (q, γ), the bridge interpolates its samples (0.005 N·m
    #: apart on the paper path), so 1 N·m absorbs that and small torques, 10% refuses 2× and more
    tau_relative: float = 0.10
    tau_absolute: float = 1.0
    #: seq may jump by this many, plus two per stream period since the last accepted command: a lost
    #: tick is a jump of 2, and one forged seq locks the stream out for no more than this many periods
    seq_slack: int = 4

    def __post_init__(self):
        for name in ("path_tolerance", "max_step", "watchdog_ms", "max_age_ms", "first_command_ms"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise BridgeError(f"the bridge's {name} must be a finite number > 0, not {value}")
        for name, cap in (
            ("ride_through_ms", RIDE_THROUGH_MAX_MS),
            ("ride_margin_ms", RIDE_THROUGH_MAX_MS),
            ("ride_refill", 1.0),
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0 <= value <= cap):
                raise BridgeError(f"the bridge's {name} must be in [0, {cap:g}], not {value}")


#: ms: the longest ride-through the bridge allows to be configured. A second of the plan without a
#: live sender is longer than a supervisor's reaction: past it, hold and let a person decide
RIDE_THROUGH_MAX_MS = 1000.0


@dataclass(frozen=True)
class Limits:
    """What the bridge enforces: the robot's bounds (from the URDF), the scene's r_s, and the rules."""

    q_min: np.ndarray  # (n,) rad
    q_max: np.ndarray  # (n,) rad
    effort: np.ndarray  # (n,) N·m
    velocity: np.ndarray  # (n,) rad/s
    safe_radius: float  # m
    rules: Rules = Rules()

    @classmethod
    def of(cls, world: World, rules: Rules = Rules()) -> Limits:
        """The world's robot's bounds (its URDF's) and its scene's r_s."""
        robot = world.robot
        return cls(
            q_min=robot.q_min,
            q_max=robot.q_max,
            effort=robot.effort_limit,
            velocity=np.array(robot.model.velocityLimit),
            safe_radius=world.scene.safe_radius,
            rules=rules,
        )

    @functools.cached_property
    def watchdog_ns(self) -> int:
        return int(self.rules.watchdog_ms * 1e6)

    @functools.cached_property
    def max_age_ns(self) -> int:
        return int(self.rules.max_age_ms * 1e6)

    @functools.cached_property
    def first_command_ns(self) -> int:
        return int(self.rules.first_command_ms * 1e6)

    @functools.cached_property
    def ride_through_ns(self) -> int:
        return int(self.rules.ride_through_ms * 1e6)

    @functools.cached_property
    def ride_margin_ns(self) -> int:
        return int(self.rules.ride_margin_ms * 1e6)


@dataclass
class Decision:
    """The outcome of one command: what to send the robot, or why nothing is sent."""

    accepted: bool
    reason: str = ""
    q: np.ndarray | None = None
    tau: np.ndarray | None = None
    clamped: list[str] = field(default_factory=list)
    final: bool = False
    t: float = 0.0  # s, the command's stream time (seq / rate): where a lock-step engine advances to
    rule: str = ""  # the rule that refused it


@dataclass(frozen=True)
class Tick:
    """What the guard's periodic check decided: a fault to hold on, or a ride-through's reference to send."""

    fault: str = ""
    ride: Decision | None = None
    began: bool = False  # the ride's first reference


QUIET = Tick()


@dataclass
class Stream:
    """What the guard knows of the approved plan's stream, on the bridge's monotonic clock (ns)."""

    plan: VerifiedPlan
    armed_ns: int
    offset_ns: int  # the freshest (receipt − sender stamp) seen, the plan's own included
    start_ns: int | None = None  # the first command's receipt − seq / rate: when the stream began
    last_seq: int = -1
    last_phase: float = 0.0
    last_t: float = 0.0  # s, the last accepted command's stream time (seq / rate)
    last_ns: int = 0  # receipt of the last accepted command
    sent_q: np.ndarray | None = None  # (n,) rad, what the robot was last sent: a command's q_des, or the ride's reference
    sent_ns: int = 0  # when it was sent
    sent_t: float = 0.0  # s, its stream time
    ride_since: int | None = None  # when the ride-through in progress began; None while the stream is live
    ride_budget_ns: int = 0  # what is left to ride: used by rides, earned back by the live stream (Rules.ride_refill)


#: plan ids remembered, to refuse other content under an id already seen
SEEN_PLANS = 256
#: a command's phase against the one the bridge derives for its seq (the same float arithmetic: rounding)
PHASE_TOL = 1e-9


class Guard:
    """`predict(q_des, τ, reference)` is what a command would do to the ZMP (bridge.verify.Predictor), against the
    plan at its phase; `equilibrium(q, γ)` the torque that holds q with the supports γ (planner.physics.Controller),
    what a ride-through sends: the guard's physics, both given to it."""

    def __init__(
        self,
        limits: Limits,
        joint_names: list[str],
        predict: Callable[[np.ndarray, np.ndarray, Reference], Prediction],
        contacts: int = 0,
        equilibrium: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
    ):
        self.limits = limits
        self.predict = predict
        #: None: the verified plan's torque, interpolated between its samples (a synthetic plan's, in tests)
        self.equilibrium = equilibrium
        self.joint_names = list(joint_names)
        self.n = len(joint_names)
        self._q_lo, self._q_hi = limits.q_min - 1e-9, limits.q_max + 1e-9  # rad: the limits, with rounding's slack
        self.lock = threading.RLock()
        self._mode = Mode.IDLE
        self.mode_since_ns = time.time_ns()
        self.fault = ""
        self.latest: tuple[str, str, int, int] | None = None  # (plan id, digest, receipt ns, sender stamp ns)
        self.seen: collections.OrderedDict[str, str] = collections.OrderedDict()  # plan id → digest
        self.stream: Stream | None = None  # while MOVING
        self.support = np.zeros(contacts)  # (k,) N: the support to hold with: the verified plan's at the last phase
        self.phase = 0.0
        self.plan_id = ""
        self.accepted = 0
        self.rejected = 0
        self.last_reject = ""
        self.refusals: collections.Counter[str] = collections.Counter()
        self.clamped: list[str] = []
        self.planner_alive = False  # the planner's liveliness token is there: the one condition to ride through
        self.rides = 0  # ride-throughs since start
        self.ridden_ns = 0  # the one in progress, or the last one's length

    @classmethod
    def of(cls, world: World, rules: Rules = Rules()) -> Guard:
        """The guard of the world's robot, predicting with its own model (bridge.verify.Predictor)."""
        equilibrium = Controller(world.robot, world.scene, list(world.candidates))
        return cls(
            Limits.of(world, rules), world.robot.joint_names, Predictor(world), len(world.candidates), equilibrium=equilibrium
        )

    @property
    def mode(self) -> Mode:
        return self._mode

    @mode.setter
    def mode(self, mode: Mode) -> None:
        # when the robot entered this mode, on the wall clock: for the supervisor and the latency figures
        if mode != self._mode:
            self._mode, self.mode_since_ns = mode, time.time_ns()

    def refuse(self, rule: str, reason: str) -> str:
        """Count a refusal under its rule; returns the reason."""
        with self.lock:
            self.refusals[rule] += 1
            return reason

    # -- plans and approval -------------------------------------------------
    def saw_plan(self, plan_id: str, digest: str, received_ns: int, stamp_ns: int) -> str:
        """A plan on `plan`; only the latest one seen may be approved. Returns why it is refused, or ""."""
        with self.lock:
            known = self.seen.get(plan_id)
            if known is not None and known != digest:
                return self.refuse(
                    "plan-id-reused",
                    f"plan {plan_id} was already seen with other content ({known[:12]}…, this is {digest[:12]}…): refused",
                )
            self.seen[plan_id] = digest
            self.seen.move_to_end(plan_id)
            while len(self.seen) > SEEN_PLANS:
                self.seen.popitem(last=False)
            self.latest = (plan_id, digest, received_ns, stamp_ns)
            return ""

    def may_approve(self, plan_id: str, digest: str) -> str:
        """Why approving this plan now is refused, before the bridge verifies it; "" when it may be."""
        with self.lock:
            if self.mode in LATCHED:
                return self.refuse("approve-latched", f"the bridge is {self.mode.value} ({self.fault}); reset it first")
            if self.mode in MOVING:
                return self.refuse("approve-moving", f"plan {self.plan_id} is executing; abort it first")
            if self.latest is None:
                return self.refuse("approve-unknown", "no plan has been seen on `plan`")
            latest_id, latest_digest = self.latest[:2]
            if plan_id != latest_id:
                return self.refuse("approve-stale", f"plan {plan_id} is stale: the latest plan seen is {latest_id}")
            if digest != latest_digest:
                return self.refuse(
                    "approve-digest",
                    f"plan {plan_id} as shown ({digest[:12]}…) is not the plan the bridge has ({latest_digest[:12]}…)",
                )
            return ""

    def approve(self, plan: VerifiedPlan, q_measured: np.ndarray, now_ns: int) -> tuple[bool, str]:
        """Approve a plan the bridge verified, if it is still the latest and starts where the robot is."""
        with self.lock:
            refused = self.may_approve(plan.plan_id, plan.digest)
            if refused:
                return False, refused
            off = float(np.max(np.abs(plan.path[0] - q_measured)))
            if off > self.limits.rules.start_tolerance:
                reason = f"plan {plan.plan_id} starts {off:.3f} rad from the measured configuration; plan again"
                return False, self.refuse("approve-start", reason)
            _, _, received_ns, stamp_ns = self.latest
            self.stream = Stream(
                plan,
                armed_ns=now_ns,
                offset_ns=received_ns - stamp_ns,
                last_ns=now_ns,
                sent_q=plan.path[0],
                sent_ns=now_ns,
                ride_budget_ns=self.limits.ride_through_ns,
            )
            self.mode, self.fault, self.plan_id, self.phase = Mode.ARMED, "", plan.plan_id, 0.0
            self.support = plan.support_at(0.0)
            return True, "accepted"

    # -- the command stream -------------------------------------------------
    def _reject(self, rule: str, reason: str) -> Decision:
        self.rejected += 1
        self.refusals[rule] += 1
        self.last_reject = reason
        return Decision(False, reason, rule=rule)

    def _moves(self, q: np.ndarray, now_ns: int, st: Stream) -> tuple[str, str]:
        """(rule, why) when going from what the robot was last sent to q now is a step over max_step or
        faster than a joint's velocity limit; ("", "") when it is neither. One rule for the stream's
        commands and the ride's references: no single step the robot is sent is larger, whatever the gap."""
        lim = self.limits
        step = np.abs(q - st.sent_q)
        if step.max() > lim.rules.max_step:
            j = int(np.argmax(step))
            return (
                "step",
                f"{self.joint_names[j]} steps {step[j]:.3f} rad from where the robot was sent (limit {lim.rules.max_step})",
            )
        dt = max((now_ns - st.sent_ns) / 1e9, 1.0 / st.plan.rate_hz)
        speed = step / dt
        if (speed > lim.velocity).any():
            j = int(np.argmax(speed / lim.velocity))
            return "velocity", f"{self.joint_names[j]} at {speed[j]:.2f} rad/s, beyond its limit {lim.velocity[j]} rad/s"
        return "", ""

    @staticmethod
    def _clock_t(st: Stream, now_ns: int) -> float:
        """s: where the bridge is on the stream: the last accepted command's time, run on by the bridge's clock."""
        return st.last_t + (now_ns - st.last_ns) / 1e9

    def command(self, seq: int, stamp_ns: int, plan_id: str, q_des, tau_ff, phase: float, final: bool, now_ns: int) -> Decision:
        """Check one command, received at now_ns (monotonic); accepted ones come back with the torque clamped."""
        with self.lock:
            lim, rules, st = self.limits, self.limits.rules, self.stream
            if self.mode not in MOVING or st is None:
                why = f"cmd seq {seq}: the bridge is {self.mode.value}, no approved plan to execute"
                return self._reject("not-approved", why)
            if plan_id != st.plan.plan_id:
                return self._reject("plan", f"cmd seq {seq}: plan {plan_id!r} is not the approved plan {st.plan.plan_id}")
            plan = st.plan
            if seq <= st.last_seq:
                return self._reject("seq", f"cmd seq {seq}: out of order or replayed (last accepted {st.last_seq})")
            first = st.last_seq < 0
            periods = 0.0 if first else (now_ns - st.last_ns) * plan.rate_hz / 1e9
            if seq > max(st.last_seq, 0) + rules.seq_slack + 2 * periods:
                why = f"cmd seq {seq}: jumps from {st.last_seq}, more than the time since the last command allows"
                return self._reject("seq", why)
            stream_ns = int(seq * 1e9 / plan.rate_hz)
            start_ns = now_ns - stream_ns if st.start_ns is None else st.start_ns
            if stream_ns > now_ns - start_ns + lim.max_age_ns:
                ahead = (stream_ns - (now_ns - start_ns)) / 1e6
                return self._reject("seq", f"cmd seq {seq}: {ahead:.1f} ms ahead of its stream's start on the bridge's clock")
            offset = now_ns - stamp_ns
            age = offset - st.offset_ns
            if age > lim.max_age_ns:
                why = f"cmd seq {seq}: stale, {age / 1e6:.1f} ms older than its stream (limit {rules.max_age_ms:.0f} ms)"
                return self._reject("stale", why)
            if age < -lim.max_age_ns:
                return self._reject("stale", f"cmd seq {seq}: stamped {-age / 1e6:.1f} ms in the future of its stream")
            behind = st.sent_t - stream_ns / 1e9
            if behind > 1.0 / plan.rate_hz + lim.ride_margin_ns / 1e9:  # it would take the robot back along the path
                why = f"cmd seq {seq}: {behind * 1e3:.1f} ms behind where the bridge's ride-through has taken the robot"
                return self._reject("behind", why)
            q_des, tau_ff = np.asarray(q_des, dtype=float), np.asarray(tau_ff, dtype=float)
            if q_des.shape != (self.n,) or tau_ff.shape != (self.n,):
                why = f"cmd seq {seq}: q_des {q_des.shape} and tau_ff {tau_ff.shape} must both be ({self.n},)"
                return self._reject("shape", why)
            # array methods, not np.all/np.any: a few µs each of dispatch, on every command
            if not (np.isfinite(q_des).all() and np.isfinite(tau_ff).all() and math.isfinite(phase)):
                return self._reject("nan", f"cmd seq {seq}: NaN or infinity in q_des, tau_ff or phase")
            expected = plan.phase_of(seq)
            if abs(phase - expected) > PHASE_TOL:
                return self._reject("phase", f"cmd seq {seq}: phase {phase:.4f}, but the plan is at {expected:.4f} at this seq")
            if (q_des < self._q_lo).any() or (q_des > self._q_hi).any():
                j = int(np.argmax(np.maximum(lim.q_min - q_des, q_des - lim.q_max)))
                return self._reject(
                    "joint-limit", f"cmd seq {seq}: {self.joint_names[j]} at {q_des[j]:.3f} rad is outside its limits"
                )
            at = plan.at(phase)  # its path point too: the stray below and the prediction's reading are of it
            stray = np.abs(q_des - at.q)
            off_path = stray.max()
            if off_path > rules.path_tolerance:
                j = int(np.argmax(stray))
                return self._reject(
                    "path",
                    f"cmd seq {seq}: {self.joint_names[j]} strays {stray[j]:.3f} rad from the approved path "
                    f"(tolerance {rules.path_tolerance})",
                )
            # the jump: from where the bridge is on the path (the first command: from the plan's start), so a
            # stream that resumes after a stall or a ride-through is accepted, and one that lags or leaps is not.
            # The path moves at most peak_velocity from the command's phase to the bridge's: within that
            # bound the rule holds without interpolating the path again (10 µs a command)
            if first:
                step = np.abs(q_des - st.sent_q)
            else:
                clock_t = self._clock_t(st, now_ns)
                lag = abs(clock_t - stream_ns / 1e9)
                fits = off_path + plan.peak_velocity * lag <= rules.max_step
                step = stray if fits else np.abs(q_des - interpolate(plan.path, plan.phase_at(clock_t)))
            if step.max() > rules.max_step:
                j = int(np.argmax(step))
                name, limit = self.joint_names[j], rules.max_step
                why = f"cmd seq {seq}: {name} is {step[j]:.3f} rad from where the bridge is on the path (limit {limit})"
                return self._reject("jump", why)
            rule, why = self._moves(q_des, now_ns, st)
            if rule:
                return self._reject(rule, f"cmd seq {seq}: {why}")
            ref = at.tau
            off = np.abs(tau_ff - ref) - (rules.tau_relative * np.abs(ref) + rules.tau_absolute)
            if (off > 0).any():
                j = int(np.argmax(off))
                return self._reject(
                    "tau",
                    f"cmd seq {seq}: tau_ff of {self.joint_names[j]} {tau_ff[j]:.2f} N·m is not the plan's "
                    f"torque {ref[j]:.2f} N·m at its phase",
                )
            over = np.abs(tau_ff) > lim.effort
            tau = np.clip(tau_ff, -lim.effort, lim.effort) if over.any() else tau_ff
            seen = self.predict(q_des, tau, at)
            if not seen.zmp <= lim.safe_radius + ZMP_TOL:  # NaN refused too
                return self._reject("zmp", f"cmd seq {seq}: {seen.words(lim.safe_radius)}")
            self.clamped = [self.joint_names[j] for j in np.flatnonzero(over)] if over.any() else []
            st.offset_ns = min(st.offset_ns, offset)
            st.start_ns = start_ns  # the first command's: a stream that runs fast drifts ahead of it, and is refused
            if st.ride_since is not None:  # the stream is back: it takes over from the ride's last reference
                # now is the receipt, taken before the lock: the ride may have begun after it
                self.ridden_ns, st.ride_since = max(now_ns - st.ride_since, 0), None
                st.ride_budget_ns = max(st.ride_budget_ns - self.ridden_ns, 0)
            elif not first:
                earned = int(max(now_ns - st.last_ns, 0) * rules.ride_refill)
                st.ride_budget_ns = min(st.ride_budget_ns + earned, lim.ride_through_ns)
            st.last_seq, st.last_phase, st.last_t, st.last_ns = seq, phase, stream_ns / 1e9, now_ns
            st.sent_q, st.sent_ns, st.sent_t = q_des, now_ns, stream_ns / 1e9
            self.phase, self.support = phase, at.support
            self.accepted += 1
            self.mode = Mode.EXECUTING
            if final and phase >= plan.last - 1e-9:
                self.mode, self.stream, self.plan_id = Mode.IDLE, None, ""
            return Decision(True, q=q_des, tau=tau, clamped=self.clamped, final=self.mode == Mode.IDLE, t=stream_ns / 1e9)

    def snapshot(self) -> dict:
        """The guard's fields of a State (wire.schema.State), read as one under the lock."""
        with self.lock:
            return dict(
                mode=self.mode,
                mode_since_ns=self.mode_since_ns,
                plan_id=self.plan_id,
                phase=self.phase,
                fault=self.fault,
                clamped=list(self.clamped),
                accepted=self.accepted,
                rejected=self.rejected,
                last_reject=self.last_reject,
                refusals=dict(self.refusals),
                riding=self.riding,
                ridden_ms=self.ridden_ns / 1e6,
                rides=self.rides,
            )

    @property
    def riding(self) -> bool:
        """The bridge is following the verified plan alone: the stream has gone quiet."""
        return self.stream is not None and self.stream.ride_since is not None

    # -- events that stop motion --------------------------------------------
    def tick(self, now_ns: int) -> Tick:
        """The watchdog and the ride-through, on the monotonic clock: a fault to hold on, a reference to send, or QUIET."""
        with self.lock:
            lim, st = self.limits, self.stream
            if self.mode == Mode.EXECUTING:
                late = now_ns - st.last_ns
                live = 1e9 / st.plan.rate_hz + lim.ride_margin_ns  # ns: a stream this late is still live
                if late <= live:
                    return QUIET
                if lim.ride_through_ns > 0 and self.planner_alive:
                    ridden = 0 if st.ride_since is None else now_ns - st.ride_since
                    if late <= live + lim.ride_through_ns and ridden <= st.ride_budget_ns:
                        return self._ride(st, now_ns)
                    spent = (
                        "" if ridden <= st.ride_budget_ns else f", all the ride-through left ({st.ride_budget_ns / 1e6:.1f} ms)"
                    )
                    why = f"watchdog: no valid command for {late / 1e6:.1f} ms, after {ridden / 1e6:.1f} ms ridden through{spent}"
                    return Tick(fault=self._hold(Mode.HOLD, why))
                if late > lim.watchdog_ns:
                    return Tick(fault=self._hold(Mode.HOLD, f"watchdog: no valid command for {late / 1e6:.1f} ms"))
            elif self.mode == Mode.ARMED and now_ns - st.armed_ns > lim.first_command_ns:
                why = f"no command stream {lim.first_command_ns / 1e6:.0f} ms after the approval"
                return Tick(fault=self._hold(Mode.HOLD, why))
            return QUIET

    def _ride(self, st: Stream, now_ns: int) -> Tick:
        """The verified plan where the bridge's clock puts it, under the rules a command meets."""
        lim, plan = self.limits, st.plan
        began = st.ride_since is None
        if began:
            st.ride_since, self.rides = now_ns, self.rides + 1
        self.ridden_ns = now_ns - st.ride_since
        t = min(self._clock_t(st, now_ns), plan.duration)  # at the path's end it waits there for the final command
        phase = plan.phase_at(t)
        at = plan.at(phase)
        rule, why = self._moves(at.q, now_ns, st)  # a step: this loop itself was late, by more than the robot may move at once
        if rule:
            return Tick(fault=self._hold(Mode.HOLD, f"ride-through at phase {phase:.3f}: {why}"))
        # the equilibrium at the reference itself, with the plan's γ there: exactly what the planner streams
        # at that phase (and what the bridge holds with), so a ride sends the robot nothing the stream would
        # not have; the verified torque is only linear between its samples
        ref = self.equilibrium(at.q, at.support) if self.equilibrium is not None else at.tau
        over = np.abs(ref) > lim.effort
        tau = np.clip(ref, -lim.effort, lim.effort) if over.any() else ref
        seen = self.predict(at.q, tau, at)
        if not seen.zmp <= lim.safe_radius + ZMP_TOL:
            return Tick(fault=self._hold(Mode.HOLD, f"ride-through at phase {phase:.3f}: {seen.words(lim.safe_radius)}"))
        st.sent_q, st.sent_ns, st.sent_t = at.q, now_ns, t
        self.phase, self.support = phase, at.support
        return Tick(ride=Decision(True, q=at.q, tau=tau, t=t), began=began)

    def check_zmp(self, zmp_distance: float) -> str:
        """The measured ZMP's distance from the centre, in every mode; outside r_s is a latched fault."""
        with self.lock:
            if self.mode != Mode.FAULT and not zmp_distance <= self.limits.safe_radius:  # NaN faults too
                r = self.limits.safe_radius
                return self._hold(
                    Mode.FAULT, f"measured ZMP {zmp_distance:.4f} m from the centre, outside the safe circle r_s = {r}"
                )
            return ""

    def backend_failed(self, what: str) -> str:
        """The robot's interface raised: a latched fault, held. A FAULT already latched keeps its first cause."""
        with self.lock:
            if self.mode == Mode.FAULT:
                return ""
            return self._hold(Mode.FAULT, f"backend: {what}")

    def planner_up(self) -> None:
        """The planner's liveliness token is there: a quiet stream may be ridden through."""
        with self.lock:
            self.planner_alive = True

    def planner_lost(self) -> str:
        """The planner's token went: no more ride-through, and a motion holds at once."""
        with self.lock:
            self.planner_alive = False
            if self.mode in MOVING:
                return self._hold(Mode.HOLD, "planner liveliness lost during execution")
            return ""

    def abort(self, who: str, reason: str) -> str:
        """ABORTED, latched until a reset; a FAULT stays the FAULT it is. Returns what happened, in words."""
        with self.lock:
            text = f"aborted by {who or 'an unnamed sender'}" + (f": {reason}" if reason else "")
            if self.mode == Mode.FAULT:
                return clip(f"{text}, while in FAULT ({self.fault}): still FAULT")
            return self._hold(Mode.ABORTED, text)

    def reset(self) -> str:
        """Clear a latched abort or fault; returns why it is refused, or ""."""
        with self.lock:
            if self.mode in MOVING:
                return self.refuse("reset-moving", f"reset refused: plan {self.plan_id} is executing; abort it first")
            self.mode, self.fault, self.stream, self.plan_id = Mode.IDLE, "", None, ""
            return ""

    def _hold(self, mode: Mode, fault: str) -> str:
        self.mode, self.fault, self.stream, self.plan_id = mode, clip(fault), None, ""
        return self.fault
