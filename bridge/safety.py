"""The bridge's safety authority: what may reach the robot, decided here alone.

`Guard` is a plain state machine over numpy arrays and nanosecond times, with no
Zenoh in it, so every rule is tested directly. The bridge service feeds it the
messages and the clock, and sends the robot only what it returns. Its modes are
the wire's (wire.schema.Mode).
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

import numpy as np

from planner.trajectory import interpolate
from wire.schema import LATCHED, MOVING, Mode


@dataclass(frozen=True)
class Rules:
    """The bridge's tunable rules. These defaults are the product's: the CLI's flags read them here."""

    path_tolerance: float = 0.02  # rad, |q_des − the approved path at its phase|∞
    max_step: float = 0.02  # rad, |q_des − previous q_des|∞ between two commands
    start_tolerance: float = 0.02  # rad, |plan start − measured q|∞ to approve
    watchdog_ms: float = 20.0  # no valid command for this long while executing → HOLD
    max_age_ms: float = 50.0  # a command older (or further in the future) than this is stale
    first_command_ms: float = 1000.0  # ARMED with no stream for this long → HOLD


@dataclass(frozen=True)
class Limits:
    """What the bridge enforces: the robot's bounds (from the URDF), the scene's r_s, and the rules."""

    q_min: np.ndarray  # (n,) rad
    q_max: np.ndarray  # (n,) rad
    effort: np.ndarray  # (n,) N·m
    safe_radius: float  # m
    rules: Rules = Rules()

    @property
    def watchdog_ns(self) -> int:
        return int(self.rules.watchdog_ms * 1e6)

    @property
    def max_age_ns(self) -> int:
        return int(self.rules.max_age_ms * 1e6)

    @property
    def first_command_ns(self) -> int:
        return int(self.rules.first_command_ms * 1e6)


@dataclass
class Decision:
    """The outcome of one command: what to send the robot, or why nothing is sent."""

    accepted: bool
    reason: str = ""
    q: np.ndarray | None = None
    tau: np.ndarray | None = None
    clamped: list[str] = field(default_factory=list)
    final: bool = False


@dataclass(frozen=True)
class ApprovedPlan:
    plan_id: str
    path: np.ndarray  # (waypoints, n)


class Guard:
    def __init__(self, limits: Limits, joint_names: list[str]):
        self.limits = limits
        self.joint_names = list(joint_names)
        self.n = len(joint_names)
        self.lock = threading.RLock()
        self._mode = Mode.IDLE
        self.mode_since_ns = time.time_ns()
        self.fault = ""
        self.latest: tuple[str, bool, np.ndarray | None] | None = None  # (plan id, feasible, path) last seen
        self.approved: ApprovedPlan | None = None
        self.last_seq = -1
        self.last_phase = 0.0
        self.last_q: np.ndarray | None = None
        self.last_valid_ns = 0
        self.armed_ns = 0
        self.accepted = 0
        self.rejected = 0
        self.last_reject = ""
        self.clamped: list[str] = []

    @property
    def mode(self) -> Mode:
        return self._mode

    @mode.setter
    def mode(self, mode: Mode) -> None:
        # when the robot entered this mode, for the supervisor and for the abort/hold latency figures
        if mode != self._mode:
            self._mode, self.mode_since_ns = mode, time.time_ns()

    # -- plans and approval -------------------------------------------------
    def saw_plan(self, plan_id: str, feasible: bool, path: np.ndarray | None) -> None:
        """A plan on `plan`; only the latest one seen may be approved."""
        with self.lock:
            self.latest = (plan_id, feasible, None if path is None else np.array(path, dtype=float))

    def approve(self, plan_id: str, q_measured: np.ndarray, now_ns: int) -> tuple[bool, str]:
        with self.lock:
            if self.mode in LATCHED:
                return False, f"the bridge is {self.mode.value} ({self.fault}); reset it first"
            if self.mode in MOVING:
                return False, f"plan {self.approved.plan_id} is executing; abort it first"
            if self.latest is None:
                return False, "no plan has been seen on `plan`"
            latest_id, feasible, path = self.latest
            if plan_id != latest_id:
                return False, f"plan {plan_id} is stale: the latest plan seen is {latest_id}"
            if not feasible or path is None:
                return False, f"plan {plan_id} is not feasible"
            if path.ndim != 2 or path.shape[1] != self.n or len(path) < 2:
                return False, f"plan {plan_id} has a path of shape {path.shape}, expected (>= 2, {self.n})"
            off = float(np.max(np.abs(path[0] - q_measured)))
            if off > self.limits.rules.start_tolerance:
                return False, f"plan {plan_id} starts {off:.3f} rad from the measured configuration; plan again"
            if np.any(path < self.limits.q_min - 1e-9) or np.any(path > self.limits.q_max + 1e-9):
                return False, f"plan {plan_id} leaves the joint limits"
            self.approved = ApprovedPlan(plan_id, path)
            self.mode, self.fault = Mode.ARMED, ""
            self.last_seq, self.last_phase = -1, 0.0
            self.last_q = np.array(q_measured, dtype=float)
            self.armed_ns = self.last_valid_ns = now_ns
            return True, "accepted"

    # -- the command stream -------------------------------------------------
    def _reject(self, reason: str) -> Decision:
        self.rejected += 1
        self.last_reject = reason
        return Decision(False, reason)

    def command(self, seq: int, stamp_ns: int, plan_id: str, q_des, tau_ff, phase: float, final: bool, now_ns: int) -> Decision:
        """Check one command; accepted ones come back with the torque clamped to the limits."""
        with self.lock:
            lim = self.limits
            if self.mode not in MOVING or self.approved is None:
                return self._reject(f"cmd seq {seq}: the bridge is {self.mode.value}, no approved plan to execute")
            if plan_id != self.approved.plan_id:
                return self._reject(f"cmd seq {seq}: plan {plan_id!r} is not the approved plan {self.approved.plan_id}")
            if seq <= self.last_seq:
                return self._reject(f"cmd seq {seq}: out of order or replayed (last accepted {self.last_seq})")
            age = now_ns - stamp_ns
            if abs(age) > lim.max_age_ns:
                return self._reject(
                    f"cmd seq {seq}: stale, stamped {age / 1e6:.1f} ms from now (limit {lim.max_age_ns / 1e6:.0f} ms)"
                )
            q_des, tau_ff = np.asarray(q_des, dtype=float), np.asarray(tau_ff, dtype=float)
            if q_des.shape != (self.n,) or tau_ff.shape != (self.n,):
                return self._reject(f"cmd seq {seq}: q_des {q_des.shape} and tau_ff {tau_ff.shape} must both be ({self.n},)")
            if not (np.all(np.isfinite(q_des)) and np.all(np.isfinite(tau_ff)) and np.isfinite(phase)):
                return self._reject(f"cmd seq {seq}: NaN or infinity in q_des, tau_ff or phase")
            last = len(self.approved.path) - 1
            if not (self.last_phase - 1e-9 <= phase <= last + 1e-9):
                return self._reject(f"cmd seq {seq}: phase {phase:.3f} outside [{self.last_phase:.3f}, {last}]")
            if np.any(q_des < lim.q_min - 1e-9) or np.any(q_des > lim.q_max + 1e-9):
                j = int(np.argmax(np.maximum(lim.q_min - q_des, q_des - lim.q_max)))
                return self._reject(f"cmd seq {seq}: {self.joint_names[j]} at {q_des[j]:.3f} rad is outside its limits")
            stray = np.abs(q_des - interpolate(self.approved.path, min(phase, last)))
            if stray.max() > lim.rules.path_tolerance:
                j = int(np.argmax(stray))
                return self._reject(
                    f"cmd seq {seq}: {self.joint_names[j]} strays {stray[j]:.3f} rad from the approved path "
                    f"(tolerance {lim.rules.path_tolerance})"
                )
            step = np.abs(q_des - self.last_q)
            if step.max() > lim.rules.max_step:
                j = int(np.argmax(step))
                return self._reject(f"cmd seq {seq}: {self.joint_names[j]} jumps {step[j]:.3f} rad (limit {lim.rules.max_step})")
            tau = np.clip(tau_ff, -lim.effort, lim.effort)
            self.clamped = [self.joint_names[j] for j in np.flatnonzero(tau != tau_ff)]
            self.last_seq, self.last_phase, self.last_q = seq, phase, q_des
            self.last_valid_ns = now_ns
            self.accepted += 1
            self.mode = Mode.EXECUTING
            if final and phase >= last - 1e-9:
                self.mode, self.approved = Mode.IDLE, None
            return Decision(True, q=q_des, tau=tau, clamped=self.clamped, final=self.mode == Mode.IDLE)

    def snapshot(self) -> dict:
        """The guard's fields of a State (wire.schema.State), read as one under the lock."""
        with self.lock:
            return dict(
                mode=self.mode.value,
                mode_since_ns=self.mode_since_ns,
                plan_id=self.approved.plan_id if self.approved else "",
                phase=self.last_phase,
                fault=self.fault,
                clamped=list(self.clamped),
                accepted=self.accepted,
                rejected=self.rejected,
                last_reject=self.last_reject,
            )

    # -- events that stop motion --------------------------------------------
    def tick(self, now_ns: int) -> str:
        """The watchdog; returns the new fault, or "" when nothing changed."""
        with self.lock:
            lim = self.limits
            if self.mode == Mode.EXECUTING and now_ns - self.last_valid_ns > lim.watchdog_ns:
                return self._hold(Mode.HOLD, f"watchdog: no valid command for {(now_ns - self.last_valid_ns) / 1e6:.1f} ms")
            if self.mode == Mode.ARMED and now_ns - self.armed_ns > lim.first_command_ns:
                return self._hold(Mode.HOLD, f"no command stream {lim.first_command_ns / 1e6:.0f} ms after the approval")
            return ""

    def check_zmp(self, zmp_distance: float) -> str:
        """The measured ZMP's distance from the centre; outside r_s is a latched fault."""
        with self.lock:
            if self.mode not in LATCHED and not zmp_distance <= self.limits.safe_radius:  # NaN faults too
                r = self.limits.safe_radius
                return self._hold(
                    Mode.FAULT, f"measured ZMP {zmp_distance:.4f} m from the centre, outside the safe circle r_s = {r}"
                )
            return ""

    def planner_lost(self) -> str:
        with self.lock:
            if self.mode in MOVING:
                return self._hold(Mode.HOLD, "planner liveliness lost during execution")
            return ""

    def abort(self, who: str, reason: str) -> str:
        with self.lock:
            text = f"aborted by {who or 'an unnamed sender'}" + (f": {reason}" if reason else "")
            self.mode, self.fault, self.approved = Mode.ABORTED, text, None
            return text

    def reset(self) -> None:
        with self.lock:
            self.mode, self.fault, self.approved = Mode.IDLE, "", None

    def _hold(self, mode: Mode, fault: str) -> str:
        self.mode, self.fault, self.approved = mode, fault, None
        return fault
