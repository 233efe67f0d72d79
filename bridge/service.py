"""`glovebox bridge`: the only process that talks to the robot.

It hosts the Zenoh router of the embedded default, and enforces safety by itself
through `bridge.safety.Guard`. Every path into the robot goes through the guard:
commands, approvals, aborts, resets, the planner's liveliness, the watchdog and the
ZMP check. A plan is approved only once the bridge has derived it with its own model
(bridge.verify). Callbacks are short (decode, decide, send), so no key waits behind
another; the measurement and state publishing run on the bridge's own thread.

No message can stop the bridge: every callback catches everything, and a fault of
the robot's interface latches FAULT and holds, with the bridge's own holding torque.
"""

from __future__ import annotations

import collections
import os
import threading
import time
import traceback
from contextlib import ExitStack

import numpy as np
import zenoh

from bridge.backend import Backend, Measurement
from bridge.config import BridgeConfig
from bridge.errors import BridgeError
from bridge.safety import Guard
from bridge.sim import SimRobot
from bridge.verify import PlanRefused, VerifiedPlan, Verifier
from planner.physics import Controller
from planner.world import World, load_world
from wire import schema
from wire.errors import WireError
from wire.keys import Keys
from wire.log import Bucket, Log
from wire.realtime import cpus_awake, prompt_callbacks, realtime
from wire.session import encoding, open_session, payload

#: the guard's periodic checks (watchdog, stream start) run at this period
TICK_NS = 1_000_000
#: verified plans kept, by digest: a repeated approval of the same content is not derived again
VERIFIED = 8


def _simulated(cfg: BridgeConfig) -> dict:
    """What the simulated robots take of the bridge's settings: the bar, the sensors' noise, the interface's fault."""
    return dict(bar_mass=cfg.bar_mass, q_noise=cfg.q_noise, force_noise=cfg.force_noise, seed=cfg.seed, fail_after=cfg.fail_after)


def simulated(world: World, cfg: BridgeConfig) -> Backend:
    """The quasi-static simulated robot (bridge.sim), at the world's initial grasp."""
    return SimRobot(world.robot, world.scene, world.candidates, world.q_start, **_simulated(cfg))


def engine(world: World, cfg: BridgeConfig) -> Backend:
    """The robot in MuJoCo (bridge.engine), at the world's initial grasp."""
    from bridge.engine.robot import EngineRobot  # MuJoCo and the meshes: only for this backend

    return EngineRobot(world.robot, world.scene, world.candidates, world.q_start, cfg.engine, **_simulated(cfg))


#: the robot interfaces the bridge can drive, by --backend name: the quasi-static model (bridge.sim),
#: the fast check of the plan against its own statics; MuJoCo's dynamics (bridge.engine), the judge
BACKENDS = {"quasistatic": simulated, "mujoco": engine}
#: the environment variable without which BridgeConfig.zmp_fault=False is refused
UNSAFE_TEST = "GLOVEBOX_UNSAFE_TEST"


def _guarded(method):
    """A Zenoh callback that never raises into Zenoh: whatever goes wrong is logged, counted and survived."""

    def callback(self, arg) -> None:
        try:
            method(self, arg)
        except Exception as exc:  # a bug of ours on a payload nobody foresaw: the bridge goes on
            self.guard.refuse("callback-error", str(exc))
            self.log(f"{method.__name__}: {type(exc).__name__}: {exc} | {traceback.format_exc(limit=2)}")

    callback.__name__ = method.__name__
    return callback


class Bridge:
    def __init__(self, cfg: BridgeConfig = BridgeConfig()):
        self.cfg = cfg
        self.keys = Keys(cfg.prefix)
        world = load_world(cfg.scene)
        self.robot, self.scene, self.candidates = world.robot, world.scene, world.candidates
        if cfg.backend not in BACKENDS:
            raise BridgeError(f"backend {cfg.backend!r} is not one of {sorted(BACKENDS)}")
        if not cfg.zmp_fault and os.environ.get(UNSAFE_TEST) != "1":
            raise BridgeError(f"the measured ZMP's fault can be switched off only in a test ({UNSAFE_TEST}=1)")
        self.backend: Backend = BACKENDS[cfg.backend](world, cfg)
        self.guard = Guard.of(world, cfg.rules)
        self.verifier = Verifier(world)
        self.verified: collections.OrderedDict[str, VerifiedPlan | PlanRefused] = collections.OrderedDict()
        self.plans: dict[str, schema.Plan] = {}  # the latest plan seen, by digest
        self.hold_controller = Controller(self.robot, self.scene, list(world.candidates))
        self.robot_lock = threading.Lock()
        self.state_seq = 0
        self.log = Log("bridge")
        self.refusal_said = Bucket(per_s=5.0, burst=10)
        self.clamp_said = Bucket(per_s=1.0, burst=1)
        self.events = threading.Event()  # a mode change: publish state now
        self.measured: Measurement | None = None
        self._stats = np.zeros((200_000 if cfg.stats else 0, 4), dtype=np.int64)
        self._n_stats = 0
        self._gaps = np.zeros(600_000 if cfg.stats else 0, dtype=np.int64)
        self._n_gaps = 0

    # -- the robot, through one door ---------------------------------------------
    def _robot(self, what: str, call, *args):
        """A backend call; an exception latches FAULT and holds, and is never raised further."""
        try:
            with self.robot_lock:
                return call(*args)
        except Exception as exc:
            fault = self.guard.backend_failed(f"{what} raised {type(exc).__name__}: {exc}")
            if fault:
                self._hold(fault)
            else:
                self.log(f"backend: {what} raised {type(exc).__name__}: {exc}")
            return None

    def _hold(self, fault: str) -> None:
        """Hold with the bridge's own torque: the equilibrium at the measured q, with the verified plan's
        support where the robot last was on it (none before a plan), never the last commanded torque."""
        try:
            with self.robot_lock:
                q = self.backend.measure().q
                self.backend.hold(self.hold_controller(q, self.guard.support))
        except Exception as exc:
            self.log(f"hold failed ({type(exc).__name__}: {exc}); the robot's own controller must hold")
        self.log(fault)
        self.status(fault)
        self.events.set()

    # -- callbacks: short, and never raising into Zenoh ----------------------
    @_guarded
    def on_cmd(self, sample: zenoh.Sample) -> None:
        now = time.monotonic_ns()
        t0, received = time.perf_counter_ns(), time.time_ns()  # received: for the latency figures only
        try:
            msg = schema.decode(schema.Command, payload(sample, schema.Command))
            q_des = schema.unpack(msg.q_des, self.robot.nq, "q_des", finite=False)
            tau_ff = schema.unpack(msg.tau_ff, self.robot.nq, "tau_ff", finite=False)
        except WireError as exc:
            with self.guard.lock:
                self.guard.rejected += 1
                self.guard.refusals["decode"] += 1
                self.guard.last_reject = schema.clip(f"cmd: {exc}")
            self.log(f"rejected cmd: {exc}")
            return
        # decided and applied under the guard's lock, so no state is published with the
        # new mode (IDLE after the final command) and the old configuration
        with self.guard.lock:
            d = self.guard.command(msg.seq, msg.stamp_ns, msg.plan_id, q_des, tau_ff, msg.phase, msg.final, now)
            if d.accepted:
                self._robot("command", self.backend.command, d.q, d.tau, d.t)
        if self._n_stats < len(self._stats):
            self._stats[self._n_stats] = (msg.seq, msg.stamp_ns, received, time.perf_counter_ns() - t0)
            self._n_stats += 1
        if not d.accepted:
            self.log(f"rejected [{d.rule}] {d.reason}")  # the rule by name: tests count refusals of their own seqs by it
            return
        if self.backend.lockstep and self._faults_after():
            return
        if d.clamped and (before := self.clamp_said.take()) is not None:
            # once a second: a stream over a limit is clamped on every command, and a line each would flood the log
            more = f" (and {before} more clamped commands since the last such line)" if before else ""
            self.log(f"cmd seq {msg.seq}: torque clamped to the effort limits on {', '.join(d.clamped)}{more}")
        if d.final:
            # the last command's torque stays the plan's; the bridge's own holds it there from now on
            m = self._robot("measure", self.backend.measure)
            if m is not None:
                self._robot("hold", self.backend.hold, self.hold_controller(m.q, self.guard.support))
            self.status(f"plan {msg.plan_id} executed to its last waypoint")
            self.events.set()

    @_guarded
    def on_abort(self, sample: zenoh.Sample) -> None:
        # fail safe: anything on `abort` aborts, decodable or not
        try:
            msg = schema.decode(schema.Abort, payload(sample, schema.Abort))
            who, why = msg.who, msg.reason
        except WireError as exc:
            who, why = "unknown", f"undecodable abort message treated as an abort ({exc})"
        self._hold(self.guard.abort(who, why))

    @_guarded
    def on_reset(self, sample: zenoh.Sample) -> None:
        try:
            msg = schema.decode(schema.Reset, payload(sample, schema.Reset))
        except WireError as exc:
            self.guard.refuse("decode", str(exc))
            self.log(f"ignored reset: {exc}")
            return
        was = self.guard.mode
        refused = self.guard.reset()
        if refused:
            self.log(refused)
            self.status(refused, refusal=True)
        else:
            self.status(f"reset by {msg.who or 'an unnamed sender'} (was {was.value})")
        self.events.set()

    @_guarded
    def on_plan(self, sample: zenoh.Sample) -> None:
        received = time.monotonic_ns()
        try:
            data = payload(sample, schema.Plan)
            plan = schema.decode(schema.Plan, data)
        except WireError as exc:
            self.guard.refuse("decode", str(exc))
            self.log(f"ignored plan: {exc}")
            return
        digest = schema.digest(data)
        refused = self.guard.saw_plan(plan.plan_id, digest, received, plan.stamp_ns)
        if refused:
            self.log(refused)
            self.status(refused, refusal=True)
            return
        self.plans = {digest: plan}  # only the latest may be approved

    @_guarded
    def on_approve(self, query: zenoh.Query) -> None:
        plan_id, digest, who = "", "", ""
        with query:
            try:
                req = schema.decode(schema.ApproveRequest, payload(query, schema.ApproveRequest))
                plan_id, digest, who = req.plan_id, req.digest, req.who
                ok, reason = self._approve(req)
            except WireError as exc:
                self.guard.refuse("decode", str(exc))
                ok, reason = False, f"approve: {exc}"
            reason = schema.clip(reason)
            reply = schema.ApproveReply(plan_id=plan_id, accepted=ok, reason=reason)
            query.reply(self.keys.approve, schema.encode(reply), encoding=encoding(schema.ApproveReply))
        decision = schema.Approval(plan_id=plan_id, digest=digest, who=who, stamp_ns=time.time_ns(), accepted=ok, reason=reason)
        self.approved_pub.put(schema.encode(decision))
        if ok:
            self.status(f"plan {plan_id} approved by {who or 'an unnamed sender'}")
            self.events.set()
        else:
            self.log(f"refused approval of {plan_id or '?'} for {who or 'an unnamed sender'}: {reason}")

    def _approve(self, req: schema.ApproveRequest) -> tuple[bool, str]:
        refused = self.guard.may_approve(req.plan_id, req.digest)
        if refused:
            return False, refused
        plan = self.plans.get(req.digest)
        if plan is None:
            return False, self.guard.refuse("approve-unknown", f"plan {req.plan_id} is not the latest plan seen")
        verified = self.verified.get(req.digest)
        if verified is None:
            try:
                verified = self.verifier.verify(plan, req.digest)
            except PlanRefused as exc:
                verified = exc
            self.verified[req.digest] = verified
            while len(self.verified) > VERIFIED:
                self.verified.popitem(last=False)
        if isinstance(verified, PlanRefused):
            return False, self.guard.refuse(verified.rule, f"the bridge's own check refuses it: {verified}")
        m = self._robot("measure", self.backend.measure)
        if m is None:
            return False, self.guard.refuse("approve-backend", "the robot could not be measured")
        off = np.abs(verified.gamma[0] - m.gamma) - (0.1 * np.abs(m.gamma) + self.cfg.rules.start_force_tolerance)
        if np.any(off > 0):
            k = int(np.argmax(off))
            why = (
                f"plan {req.plan_id} starts with {verified.gamma[0][k]:.1f} N on {self.candidates[k].name}, "
                f"but {m.gamma[k]:.1f} N is measured; plan again"
            )
            return False, self.guard.refuse("approve-start", why)
        return self.guard.approve(verified, m.q, time.monotonic_ns())

    @_guarded
    def on_alive(self, sample: zenoh.Sample) -> None:
        if str(sample.key_expr) != self.keys.alive("planner"):
            return
        if sample.kind == zenoh.SampleKind.PUT:
            self.guard.planner_up()
            return
        fault = self.guard.planner_lost()
        if fault:
            self._hold(fault)

    # -- state ---------------------------------------------------------------
    def status(self, text: str, refusal: bool = False) -> None:
        """Say an event on `status`; refusals at most a few a second, so a flood is not passed on."""
        if refusal and self.refusal_said.take() is None:
            return
        msg = schema.Status(process="bridge", stamp_ns=time.time_ns(), state=self.guard.mode.value, text=schema.clip(text))
        self.status_pub.put(schema.encode(msg))

    def publish_state(self) -> None:
        """One State: the guard's fields as one snapshot, then a measurement taken after it.

        The measurement runs outside the guard's lock, so a command waits for it no
        longer than for the GIL. Taken after the snapshot, it is never older than the
        mode it is published with: the final command's IDLE never goes out with the
        configuration from before that command.
        """
        guarded = self.guard.snapshot()
        m = self._measure()
        if m is None:
            return
        msg = schema.State(
            seq=self.state_seq,
            stamp_ns=time.time_ns(),
            q=schema.pack(m.q),
            tau=schema.pack(m.tau),
            contact_forces=schema.pack(m.contact_forces),
            contact_points=schema.pack(m.contact_points),
            gamma=schema.pack(m.gamma),
            zmp=schema.pack(m.zmp),
            fzmp=schema.pack(m.fzmp),
            zmp_distance=float(np.linalg.norm(m.zmp - self.scene.zmp_desired)),
            object=schema.pack(m.object),
            hands=schema.pack(m.hands),
            tilt=float(m.tilt),
            **guarded,
        )
        self.state_seq += 1
        self.state_pub.put(schema.encode(msg))

    def _faults_after(self) -> bool:
        """Lock-step (Backend.lockstep): what the command just sent did, checked before the next; True when it
        latched a fault (the command was accepted in a moving mode, so a FAULT now is this check's)."""
        self._measure()
        return self.guard.mode == schema.Mode.FAULT

    def _measure(self) -> Measurement | None:
        """A measurement, the ZMP checked on it in every mode; the last good one when the backend fails."""
        m = self._robot("measure", self.backend.measure)
        if m is None:
            return self.measured
        self.measured = m
        fault = self.guard.check_zmp(float(np.linalg.norm(m.zmp - self.scene.zmp_desired))) if self.cfg.zmp_fault else ""
        if fault:
            self._hold(fault)  # and the next loop publishes the FAULT at once
        return m

    # -- the process -----------------------------------------------------------
    def run(self, stop: threading.Event, ready: threading.Event | None = None) -> None:
        prompt_callbacks()
        realtime("bridge")  # before the session opens, so Zenoh's threads inherit it
        k = self.keys
        with ExitStack() as owned:
            owned.enter_context(cpus_awake("bridge", self.cfg.cpus_awake))
            owned.callback(self._closed)
            session = owned.enter_context(open_session(self.cfg.endpoints))
            declare = owned.enter_context
            self.state_pub = declare(session.declare_publisher(k.state, encoding=encoding(schema.State), express=True))
            self.status_pub = declare(session.declare_publisher(k.status, encoding=encoding(schema.Status)))
            self.approved_pub = declare(
                session.declare_publisher(
                    k.approved, encoding=encoding(schema.Approval), congestion_control=zenoh.CongestionControl.BLOCK
                )
            )
            declare(session.declare_subscriber(k.cmd, self.on_cmd))
            declare(session.declare_subscriber(k.abort, self.on_abort))
            declare(session.declare_subscriber(k.reset, self.on_reset))
            declare(session.declare_subscriber(k.plan, self.on_plan))
            declare(session.liveliness().declare_subscriber(k.alive_all, self.on_alive, history=True))
            declare(session.declare_queryable(k.approve, self.on_approve, complete=True))
            declare(session.liveliness().declare_token(k.alive("bridge")))
            self._hold("bridge up: holding, no approved plan")
            if ready is not None:
                ready.set()
            print(f"bridge: up, router on {', '.join(self.cfg.endpoints.listen) or 'the configured endpoints'}", flush=True)
            self._loop(stop)

    def _loop(self, stop: threading.Event) -> None:
        """State at state_hz and on every mode change; the guard's watchdog and ride-through every tick.
        Nothing ends it but stop."""
        period_ns = int(1e9 / self.cfg.state_hz)
        next_state = last = time.monotonic_ns()
        while not stop.is_set():
            now = time.monotonic_ns()
            if self._n_gaps < len(self._gaps):
                self._gaps[self._n_gaps] = now - last
                self._n_gaps += 1
            last = now
            try:
                if now >= next_state or self.events.is_set():
                    self.events.clear()
                    self.publish_state()
                    next_state = now + period_ns
                self._tick()
            except Exception as exc:  # a bug of ours: logged, and the loop goes on holding the robot
                self.log(f"loop: {type(exc).__name__}: {exc} | {traceback.format_exc(limit=2)}")
            time.sleep(TICK_NS / 1e9)

    def _tick(self) -> None:
        """The guard's watchdog and ride-through: a hold, or the ride's reference sent under the guard's lock
        (as a command is), so no abort or fault can come between the decision and the robot."""
        with self.guard.lock:
            tick = self.guard.tick(time.monotonic_ns())
            if tick.ride is not None:
                self._robot("command", self.backend.command, tick.ride.q, tick.ride.tau, tick.ride.t)
                if tick.began:
                    self.events.set()  # say at once that the bridge rides: a short ride falls between two states
        if tick.fault:
            self._hold(tick.fault)
        elif tick.ride is not None and self.backend.lockstep:
            self._faults_after()

    def _closed(self) -> None:
        """After the session: the robot's interface, and the statistics asked for."""
        self._robot("close", self.backend.close)
        if self.cfg.stats:
            np.save(self.cfg.stats, self._stats[: self._n_stats])
            np.save(self.cfg.stats.with_suffix(".gaps.npy"), self._gaps[: self._n_gaps])
            clock = getattr(self.backend, "clock", None)  # an engine's: its steps' cost and its real-time factor
            if clock is not None:
                np.save(self.cfg.stats.with_suffix(".engine.npy"), clock())
