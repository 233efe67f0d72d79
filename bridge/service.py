"""`glovebox bridge`: the only process that talks to the robot.

It hosts the Zenoh router of the embedded default, and enforces safety by itself
through `bridge.safety.Guard`. Every path into the robot goes through the guard:
commands, approvals, aborts, resets, the planner's liveliness, the watchdog and the
ZMP check. Callbacks are short (decode, decide, send), so no key waits behind
another; the measurement and state publishing run on the bridge's own thread.
"""

from __future__ import annotations

import sys
import threading
import time
from contextlib import ExitStack

import numpy as np
import zenoh

from bridge.backend import Backend, Measurement
from bridge.config import BridgeConfig
from bridge.errors import BridgeError
from bridge.safety import Guard, Limits
from bridge.sim import SimRobot
from planner.world import World, load_world
from wire import schema
from wire.errors import WireError
from wire.keys import Keys
from wire.realtime import cpus_awake, prompt_callbacks, realtime
from wire.session import encoding, open_session

#: the guard's periodic checks (watchdog, stream start) run at this period
TICK_NS = 1_000_000


def simulated(world: World, cfg: BridgeConfig) -> Backend:
    """The quasi-static simulated robot (bridge.sim), at the world's initial grasp."""
    return SimRobot(
        world.robot,
        world.scene,
        world.candidates,
        world.q_start,
        bar_mass=cfg.bar_mass,
        q_noise=cfg.q_noise,
        force_noise=cfg.force_noise,
        seed=cfg.seed,
    )


#: the robot interfaces the bridge can drive, by --backend name
BACKENDS = {"sim": simulated}


class _Log:
    """stderr lines through a token bucket (bursts of `burst`, then `per_s` a second), so a
    flood of bad input cannot flood the log; the dropped lines are counted."""

    def __init__(self, per_s: float = 20.0, burst: int = 50):
        self.per_s, self.burst = per_s, burst
        self.tokens, self.last, self.dropped = float(burst), time.monotonic(), 0

    def __call__(self, text: str) -> None:
        now = time.monotonic()
        self.tokens = min(self.burst, self.tokens + (now - self.last) * self.per_s)
        self.last = now
        if self.tokens < 1.0:
            self.dropped += 1
            return
        self.tokens -= 1.0
        extra = f" (+{self.dropped} lines dropped)" if self.dropped else ""
        print(f"bridge: {text}{extra}", file=sys.stderr, flush=True)
        self.dropped = 0


class Bridge:
    def __init__(self, cfg: BridgeConfig = BridgeConfig()):
        self.cfg = cfg
        self.keys = Keys(cfg.prefix)
        world = load_world(cfg.scene)
        self.robot, self.scene, self.candidates = world.robot, world.scene, world.candidates
        if cfg.backend not in BACKENDS:
            raise BridgeError(f"backend {cfg.backend!r} is not one of {sorted(BACKENDS)}")
        self.backend: Backend = BACKENDS[cfg.backend](world, cfg)
        robot = world.robot
        limits = Limits(
            q_min=robot.q_min, q_max=robot.q_max, effort=robot.effort_limit, safe_radius=self.scene.safe_radius, rules=cfg.rules
        )
        self.guard = Guard(limits, robot.joint_names)
        self.robot_lock = threading.Lock()
        self.state_seq = 0
        self.log = _Log()
        self.events = threading.Event()  # a mode change: publish state now
        self._stats = np.zeros((200_000 if cfg.stats else 0, 3), dtype=np.int64)
        self._n_stats = 0

    # -- callbacks: short, and never raising into Zenoh ----------------------
    def on_cmd(self, sample: zenoh.Sample) -> None:
        now = time.time_ns()
        try:
            msg = schema.decode(schema.Command, sample.payload.to_bytes())
            q_des = schema.unpack(msg.q_des, self.robot.nq, "q_des", finite=False)
            tau_ff = schema.unpack(msg.tau_ff, self.robot.nq, "tau_ff", finite=False)
        except WireError as exc:
            with self.guard.lock:
                self.guard.rejected += 1
                self.guard.last_reject = f"cmd: {exc}"
            self.log(f"rejected cmd: {exc}")
            return
        if self._n_stats < len(self._stats):
            self._stats[self._n_stats] = (msg.seq, msg.stamp_ns, now)
            self._n_stats += 1
        # decided and applied under the guard's lock, so no state is published with the
        # new mode (IDLE after the final command) and the old configuration
        with self.guard.lock:
            d = self.guard.command(msg.seq, msg.stamp_ns, msg.plan_id, q_des, tau_ff, msg.phase, msg.final, now)
            if d.accepted:
                with self.robot_lock:
                    self.backend.command(d.q, d.tau)
        if not d.accepted:
            self.log(f"rejected {d.reason}")
            return
        if d.clamped:
            self.log(f"cmd seq {msg.seq}: torque clamped to the effort limits on {', '.join(d.clamped)}")
        if d.final:
            self.status(f"plan {msg.plan_id} executed to its last waypoint")
            self.events.set()

    def on_abort(self, sample: zenoh.Sample) -> None:
        # fail safe: anything on `abort` aborts, decodable or not
        try:
            msg = schema.decode(schema.Abort, sample.payload.to_bytes())
            who, why = msg.who, msg.reason
        except WireError as exc:
            who, why = "unknown", f"undecodable abort message treated as an abort ({exc})"
        self._stop(self.guard.abort(who, why))

    def on_reset(self, sample: zenoh.Sample) -> None:
        try:
            msg = schema.decode(schema.Reset, sample.payload.to_bytes())
        except WireError as exc:
            self.log(f"ignored reset: {exc}")
            return
        was = self.guard.mode
        self.guard.reset()
        self.status(f"reset by {msg.who or 'an unnamed sender'} (was {was.value})")
        self.events.set()

    def on_plan(self, sample: zenoh.Sample) -> None:
        try:
            plan = schema.decode(schema.Plan, sample.payload.to_bytes())
            feasible = plan.feasible and all(w.status == "solved" for w in plan.waypoints)
            # the approved path starts where the robot was when planned: [start_q, waypoint 0, …]
            start = schema.unpack(plan.start_q, self.robot.nq, f"plan {plan.plan_id} start_q")
            path = np.array([start, *(schema.unpack(w.q, self.robot.nq, f"plan {plan.plan_id} q") for w in plan.waypoints)])
        except WireError as exc:
            self.log(f"ignored plan: {exc}")
            return
        self.guard.saw_plan(plan.plan_id, feasible, path if len(path) else None)

    def on_approve(self, query: zenoh.Query) -> None:
        with query:
            plan_id, who = "", ""
            try:
                req = schema.decode(schema.ApproveRequest, query.payload.to_bytes() if query.payload else b"")
                plan_id, who = req.plan_id, req.who
                with self.robot_lock:
                    q = self.backend.measure().q
                ok, reason = self.guard.approve(req.plan_id, q, time.time_ns())
            except WireError as exc:
                ok, reason = False, f"approve: {exc}"
            reply = schema.ApproveReply(plan_id=plan_id, accepted=ok, reason=reason)
            query.reply(self.keys.approve, schema.encode(reply), encoding=encoding(schema.ApproveReply))
        decision = schema.Approval(plan_id=plan_id, who=who, stamp_ns=time.time_ns(), accepted=ok, reason=reason)
        self.approved_pub.put(schema.encode(decision))
        if ok:
            self.status(f"plan {plan_id} approved by {who or 'an unnamed sender'}")
            self.events.set()
        else:
            self.log(f"refused approval of {plan_id or '?'} for {who or 'an unnamed sender'}: {reason}")

    def on_alive(self, sample: zenoh.Sample) -> None:
        if sample.kind == zenoh.SampleKind.DELETE and str(sample.key_expr) == self.keys.alive("planner"):
            fault = self.guard.planner_lost()
            if fault:
                self._stop(fault)

    # -- state ---------------------------------------------------------------
    def _stop(self, fault: str) -> None:
        with self.robot_lock:
            self.backend.hold()
        self.log(fault)
        self.status(fault)
        self.events.set()

    def status(self, text: str) -> None:
        msg = schema.Status(process="bridge", stamp_ns=time.time_ns(), state=self.guard.mode.value, text=text)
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
            **guarded,
        )
        self.state_seq += 1
        self.state_pub.put(schema.encode(msg))

    def _measure(self) -> Measurement:
        with self.robot_lock:
            m = self.backend.measure()
        fault = self.guard.check_zmp(float(np.linalg.norm(m.zmp - self.scene.zmp_desired)))
        if fault:
            self._stop(fault)  # and the next loop publishes the FAULT at once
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
            self.status("bridge up: holding, no approved plan")
            if ready is not None:
                ready.set()
            print(f"bridge: up, router on {', '.join(self.cfg.endpoints.listen) or 'the configured endpoints'}", flush=True)
            period_ns = int(1e9 / self.cfg.state_hz)
            next_state = time.monotonic_ns()
            while not stop.is_set():
                now = time.monotonic_ns()
                if now >= next_state or self.events.is_set():
                    self.events.clear()
                    self.publish_state()
                    next_state = now + period_ns
                fault = self.guard.tick(time.time_ns())
                if fault:
                    self._stop(fault)
                time.sleep(TICK_NS / 1e9)

    def _closed(self) -> None:
        """After the session: the robot's interface, and the command statistics asked for."""
        self.backend.close()
        if self.cfg.stats:
            np.save(self.cfg.stats, self._stats[: self._n_stats])
