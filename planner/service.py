"""`glovebox planner`: goals in, previews out, and the approved plan streamed.

- A goal is planned from the robot's measured state. A newer goal supersedes the
  plan in progress between two waypoints; goals are not queued.
- The preview goes out on `plan`. Only the bridge approves; its announcement on
  `approved` starts the stream.
- The stream interpolates q and γ linearly between waypoints and computes τ by
  Eq. 10 at every tick, at the control rate.
- It stops at once on an abort, or when the bridge's liveliness is lost.

The planning and the stream run on their own threads; the Zenoh callbacks only
store what arrived and wake them.
"""

from __future__ import annotations

import sys
import threading
import time
import uuid
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import zenoh

from glovebox import schema
from glovebox.realtime import cpus_awake, prompt_callbacks, realtime
from glovebox.schema import Keys, WireError
from glovebox.session import Endpoints, open_session
from planner.controller import Controller, hand_points
from planner.errors import GloveboxError
from planner.model import load_robot
from planner.nlp import Options
from planner.plan import Planner, Waypoint
from planner.scene import load_scene

MAX_RATE_HZ = 1000.0
#: the first segment (measured start → waypoint 0) takes at least this share of segment_s
FIRST_SEGMENT_MIN = 0.05
#: a goal waits this long for the bridge's first state before it is refused (s)
STATE_WAIT_S = 2.0


@dataclass(frozen=True)
class PlannerConfig:
    endpoints: Endpoints
    prefix: str = "glovebox/valkyrie"
    scene: str = "paper"
    rate_hz: float = 500.0
    segment_s: float = 0.5
    options: Options = Options()
    cmd_qos: str = "realtime"  # "default": Zenoh's defaults, the baseline of benchmarks.runtime
    cpus_awake: bool = True  # hold the PM QoS request that idle CPUs poll (glovebox.realtime)

    def __post_init__(self):
        if self.cmd_qos not in ("realtime", "default"):
            raise GloveboxError(f"--cmd-qos {self.cmd_qos!r} must be realtime or default")
        if not 0 < self.rate_hz <= MAX_RATE_HZ:
            raise GloveboxError(f"--rate {self.rate_hz} Hz must be in (0, {MAX_RATE_HZ:.0f}]")
        if not self.segment_s > 0:
            raise GloveboxError(f"--segment-time {self.segment_s} s must be > 0")


def segment_times(qs: np.ndarray, segment_s: float) -> np.ndarray:
    """Each segment's duration along the path [start_q, waypoint 0, …]: segment_s per waypoint
    step, and the first (from the measured start to waypoint 0, usually a tiny move) in
    proportion to its largest joint step."""
    steps = np.max(np.abs(np.diff(qs, axis=0)), axis=1)
    ref = np.max(steps[1:]) if len(steps) > 1 and np.max(steps[1:]) > 0 else max(steps[0], 1e-9)
    d = np.full(len(steps), segment_s)
    d[0] = segment_s * float(np.clip(steps[0] / ref, FIRST_SEGMENT_MIN, 1.0))
    return d


def phase_at(t: float, durations: np.ndarray) -> float:
    """The fractional path index at time t, given each segment's duration."""
    ends = np.cumsum(durations)
    k = int(np.searchsorted(ends, t, side="right"))
    if k >= len(durations):
        return float(len(durations))
    start = ends[k] - durations[k]
    return float(k + (t - start) / durations[k])


def interpolate(values: np.ndarray, phase: float) -> np.ndarray:
    """values (waypoints × m) at a fractional waypoint index, linear in between."""
    k = min(int(np.floor(phase)), len(values) - 2)
    s = phase - k
    return (1.0 - s) * values[k] + s * values[k + 1]


def preview(plan_id: str, goal_id: int, start: np.ndarray, waypoints: list[Waypoint], planner: Planner, cfg, ms: float):
    """The Plan message of a list of planned waypoints."""
    rows = []
    for w in waypoints:
        ev = w.report
        rows.append(
            schema.PlanWaypoint(
                index=w.index,
                status=w.status,
                reason=w.reason,
                q=schema.pack(w.q),
                tau=schema.pack(ev["tau"]),
                gamma=schema.pack(w.gamma),
                contact_points=schema.pack([c["point"] for c in ev["contacts"]]),
                contact_forces=schema.pack([c["force"] for c in ev["contacts"]]),
                zmp=schema.pack(ev["zmp"]),
                fzmp=schema.pack(ev["fzmp"]),
                object=schema.pack(ev["object"]["actual"]),
                object_desired=schema.pack(w.desired),
                hands=schema.pack([h["point"] for h in ev["hands"]]),
            )
        )
    failed = [w for w in waypoints if w.status != "solved"]
    reason = "; ".join(f"waypoint {w.index}: {w.reason}" for w in failed)
    return schema.Plan(
        plan_id=plan_id,
        goal_id=goal_id,
        stamp_ns=time.time_ns(),
        feasible=bool(waypoints) and not failed,
        reason=reason if failed else ("" if waypoints else "no waypoint was planned"),
        joint_names=planner.robot.joint_names,
        contact_names=[c.name for c in planner.candidates],
        start_q=schema.pack(start),
        segment_s=cfg.segment_s,
        waypoints=rows,
        plan_ms=ms,
    )


class PlannerService:
    def __init__(self, cfg: PlannerConfig):
        self.cfg = cfg
        self.keys = Keys(cfg.prefix)
        self.scene = load_scene(cfg.scene)
        self.robot = load_robot(self.scene.robot)
        self.planner = Planner(self.robot, self.scene, cfg.options)
        self.controller = Controller(self.robot, self.scene, self.planner.candidates)
        self.data = self.robot.model.createData()
        self.lock = threading.Lock()
        self.wake = threading.Event()
        self.goal: schema.Goal | None = None
        self.state: schema.State | None = None
        self.state_seen = threading.Event()
        self.latest: tuple[schema.Plan, list[Waypoint], np.ndarray] | None = None
        self.stream_stop = threading.Event()
        self.streaming: threading.Thread | None = None
        self.bridge_alive = False
        self.mode = "IDLE"

    # -- callbacks -------------------------------------------------------------
    def on_goal(self, sample: zenoh.Sample) -> None:
        try:
            goal = schema.decode(schema.Goal, sample.payload.to_bytes())
            schema.unpack(goal.target, 2, "goal target")
        except WireError as exc:
            self.status("IDLE", f"refused goal: {exc}")
            return
        with self.lock:
            self.goal = goal
        self.wake.set()

    def on_state(self, sample: zenoh.Sample) -> None:
        try:
            state = schema.decode(schema.State, sample.payload.to_bytes())
        except WireError:
            return
        self.state = state
        self.state_seen.set()
        thread = self.streaming
        if (
            state.mode in ("HOLD", "ABORTED", "FAULT")
            and thread is not None
            and thread.is_alive()
            and not self.stream_stop.is_set()
        ):
            # the bridge rejects everything from here: stop now (once, though states keep coming), and say why
            self.stream_stop.set()
            why = f"the bridge is {state.mode} ({state.fault}): streaming stopped"
            threading.Thread(target=self._stopped, args=(thread, why), daemon=True).start()

    def on_approved(self, sample: zenoh.Sample) -> None:
        try:
            msg = schema.decode(schema.Approval, sample.payload.to_bytes())
        except WireError as exc:
            self.status(self.mode, f"ignored approval: {exc}")
            return
        if not msg.accepted:
            return
        latest = self.latest
        if latest is None or latest[0].plan_id != msg.plan_id or not latest[0].feasible:
            self.status(self.mode, f"approval of {msg.plan_id} is not for the latest feasible preview; not streaming")
            return
        self.start_stream(*latest)

    def on_abort(self, sample: zenoh.Sample) -> None:
        self.stop_stream("aborted: streaming stopped")

    def on_alive(self, sample: zenoh.Sample) -> None:
        if str(sample.key_expr) != self.keys.alive("bridge"):
            return
        self.bridge_alive = sample.kind == zenoh.SampleKind.PUT
        if not self.bridge_alive:
            self.stop_stream("the bridge's liveliness was lost: streaming stopped")

    # -- status ----------------------------------------------------------------
    def status(self, state: str, text: str) -> None:
        self.mode = state
        print(f"planner: {state}: {text}", file=sys.stderr if "refused" in text or "lost" in text else sys.stdout, flush=True)
        msg = schema.Status(process="planner", stamp_ns=time.time_ns(), state=state, text=text)
        self.status_pub.put(schema.encode(msg))

    # -- planning ----------------------------------------------------------------
    def _superseded(self, goal_id: int) -> bool:
        with self.lock:
            return self.goal is not None and self.goal.goal_id != goal_id

    def plan_goal(self, goal: schema.Goal) -> None:
        if self.streaming is not None and self.streaming.is_alive():
            self.status("EXECUTING", f"goal {goal.goal_id} refused: a plan is executing; wait for it or abort it")
            return
        if not self.state_seen.wait(STATE_WAIT_S):
            self.status("IDLE", f"goal {goal.goal_id} refused: no state from the bridge in {STATE_WAIT_S} s")
            return
        q = schema.unpack(self.state.q, self.robot.nq, "state q")
        gamma0 = schema.unpack(self.state.gamma, len(self.planner.candidates), "state gamma")
        pin.framesForwardKinematics(self.robot.model, self.data, q)
        hands = hand_points(self.robot, self.scene, self.data)
        start = ((hands[0] + hands[1]) / 2)[:2]
        target = schema.unpack(goal.target, 2, "goal target")
        path = self.scene.path_between(start, target)
        self.status("PLANNING", f"goal {goal.goal_id}: {len(path)} waypoints to ({target[0]:.3f}, {target[1]:.3f})")
        t0 = time.perf_counter()
        waypoints = self.planner.plan(path, start=q, cancelled=lambda: self._superseded(goal.goal_id))
        ms = (time.perf_counter() - t0) * 1e3
        if self._superseded(goal.goal_id):
            self.status("PLANNING", f"goal {goal.goal_id} superseded by a newer goal")
            return
        plan_id = f"{goal.goal_id}-{uuid.uuid4().hex[:8]}"
        msg = preview(plan_id, goal.goal_id, q, waypoints, self.planner, self.cfg, ms)
        self.latest = (msg, waypoints, gamma0)
        self.plan_pub.put(schema.encode(msg))
        if msg.feasible:
            self.status("PREVIEW", f"plan {plan_id}: {len(waypoints)} waypoints, feasible, planned in {ms:.0f} ms")
        else:
            self.status("PREVIEW", f"plan {plan_id} is NOT feasible: {msg.reason}")

    def planning_loop(self, stop: threading.Event) -> None:
        done = None
        while not stop.is_set():
            if not self.wake.wait(0.1):
                continue
            self.wake.clear()
            with self.lock:
                goal = self.goal
            if goal is None or goal is done:
                continue
            done = goal
            try:
                self.plan_goal(goal)
            except GloveboxError as exc:
                self.status("IDLE", f"goal {goal.goal_id} refused: {exc}")

    # -- streaming -----------------------------------------------------------------
    def start_stream(self, plan: schema.Plan, waypoints: list[Waypoint], gamma0: np.ndarray) -> None:
        self.stop_stream("")
        self.stream_stop = threading.Event()
        self.streaming = threading.Thread(target=self.stream, args=(plan, waypoints, gamma0, self.stream_stop), daemon=True)
        self.streaming.start()

    def stop_stream(self, why: str) -> None:
        thread = self.streaming
        if thread is not None and thread.is_alive() and not self.stream_stop.is_set():
            self.stream_stop.set()
            self._stopped(thread, why)
        self.stream_stop.set()

    def _stopped(self, thread: threading.Thread, why: str) -> None:
        """Wait for a stopped stream's thread to end, and say why it stopped."""
        if threading.current_thread() is not thread:
            thread.join(1.0)
        if why:
            self.status("IDLE", why)

    def stream(self, plan: schema.Plan, waypoints: list[Waypoint], gamma0: np.ndarray, stop: threading.Event) -> None:
        """The command stream along [start_q, waypoint 0, …]: Eq. 10 at every tick, on an absolute schedule.

        The path starts at the measured configuration the plan was made from, so the
        first command is where the robot is, whatever waypoint 0's solve moved.
        """
        qs = np.array([schema.unpack(plan.start_q, self.robot.nq), *(w.q for w in waypoints)])
        gammas = np.array([gamma0, *(w.gamma for w in waypoints)])
        durations = segment_times(qs, self.cfg.segment_s)
        last = len(qs) - 1
        dt = 1.0 / self.cfg.rate_hz
        ticks = int(np.ceil(durations.sum() / dt))
        self.status("EXECUTING", f"streaming plan {plan.plan_id}: {ticks + 1} commands at {self.cfg.rate_hz:.0f} Hz")
        t0 = time.perf_counter()
        for seq in range(ticks + 1):
            if stop.is_set():
                return
            phase = min(phase_at(seq * dt, durations), float(last))
            q, gamma = interpolate(qs, phase), interpolate(gammas, phase)
            tau = self.controller(q, gamma)
            cmd = schema.Command(
                seq=seq,
                stamp_ns=time.time_ns(),
                plan_id=plan.plan_id,
                q_des=schema.pack(q),
                tau_ff=schema.pack(tau),
                phase=phase,
                final=seq == ticks,
            )
            self.cmd_pub.put(schema.encode(cmd))
            wait = t0 + (seq + 1) * dt - time.perf_counter()
            if wait > 0:
                stop.wait(wait)
        self.status("IDLE", f"plan {plan.plan_id} streamed to its last waypoint")

    # -- the process -----------------------------------------------------------------
    def run(self, stop: threading.Event) -> None:
        prompt_callbacks()
        # the whole process, before the session opens: a normal-priority thread holding the
        # GIL (a Zenoh callback) would otherwise stall the real-time stream behind it
        realtime("planner")
        k = self.keys
        with cpus_awake("planner", self.cfg.cpus_awake), open_session(self.cfg.endpoints) as session:
            enc = schema.encoding
            self.status_pub = session.declare_publisher(k.status, encoding=enc(schema.Status))
            self.plan_pub = session.declare_publisher(
                k.plan, encoding=enc(schema.Plan), congestion_control=zenoh.CongestionControl.BLOCK
            )
            qos = {}
            if self.cfg.cmd_qos == "realtime":
                # express: sent at once, not batched; REAL_TIME: ahead of previews and state. DROP, not
                # BLOCK: with BLOCK one slow subscriber of `cmd` (a recorder, a probe) stalls the
                # router's forwarding, and the bridge's watchdog fires; a dropped tick is one the
                # bridge's seq check and watchdog already handle.
                qos = dict(congestion_control=zenoh.CongestionControl.DROP, priority=zenoh.Priority.REAL_TIME, express=True)
            self.cmd_pub = session.declare_publisher(k.cmd, encoding=enc(schema.Command), **qos)
            subs = [
                session.declare_subscriber(k.goal, self.on_goal),
                session.declare_subscriber(k.state, self.on_state),
                session.declare_subscriber(k.approved, self.on_approved),
                session.declare_subscriber(k.abort, self.on_abort),
                session.liveliness().declare_subscriber(k.alive_all, self.on_alive, history=True),
            ]
            token = session.liveliness().declare_token(k.alive("planner"))
            worker = threading.Thread(target=self.planning_loop, args=(stop,), daemon=True)
            worker.start()
            self.status("IDLE", "planner up: waiting for a goal")
            try:
                stop.wait()
            finally:
                self.stream_stop.set()
                worker.join(2.0)
                token.undeclare()
                for s in subs:
                    s.undeclare()
