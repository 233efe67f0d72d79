"""`glovebox planner`: goals in, previews out, and the approved plan streamed.

- A goal is planned from the robot's measured state. A newer goal supersedes the
  plan in progress between two waypoints; goals are not queued.
- The preview goes out on `plan`. Only the bridge approves; its announcement on
  `approved` starts the stream.
- The stream interpolates q and γ linearly between waypoints and computes τ, the
  equilibrium of the plan (planner.physics.controller), at every tick, at the control rate.
- It stops at once on an abort, or when the bridge's liveliness is lost.

The planning and the stream run on their own threads; the Zenoh callbacks only
store what arrived and wake them.

The present, for a late joiner: the planner keeps the bytes it last put on `reach` and
on `plan` (while that preview is not approved yet) and answers a query on those keys
with them, so an app that starts (or is restarted) after them asks once and shows what a
running app shows. A queryable, and not the two alternatives:
- Zenoh's advanced publisher with a cache (zenoh.ext, eclipse-zenoh 1.10.2): under the
  router's access control a late advanced subscriber got nothing (tried here): its
  history queries and liveliness go to `<key>/@adv/pub/...`, verbatim chunks that
  `<prefix>/**` does not match, so it needs new rights for both roles on keys that name
  the publisher's zid (chosen by the peer, not authenticated), and timestamping on every
  session.
- A re-publish when the app's liveliness token appears: it sends the same bytes again
  to every subscriber, the bridge included, which takes a plan it sees again as newly
  received (its clock offset to the planner, wire-level), and the recorder records it twice.
A reply goes to the asker alone; the bridge neither asks nor sees it. Only the app may
ask (wire.access), and the answer is bytes already sent, under the key's size limit.
"""

from __future__ import annotations

import enum
import sys
import threading
import time
import uuid
from collections import OrderedDict
from contextlib import ExitStack

import numpy as np
import zenoh

from planner.errors import PlannerError
from planner.physics import Controller
from planner.planning import (
    Plan,
    Planner,
    ReachMapBuilder,
    interpolate,
    same_start,
    segment_times,
    stream_length,
    stream_phase,
)
from planner.world import load_world
from planner_service.config import PlannerConfig
from wire import schema
from wire.errors import WireError
from wire.keys import Keys
from wire.log import Log, survives
from wire.realtime import cpus_awake, prompt_callbacks, realtime
from wire.session import encoding, open_session, payload


class Activity(enum.StrEnum):
    """What the planner process is doing, as its `status` says (the bridge's mode is another thing)."""

    IDLE = "IDLE"
    PLANNING = "PLANNING"
    PREVIEW = "PREVIEW"
    EXECUTING = "EXECUTING"


#: a goal waits this long for the bridge's first state before it is refused (s)
STATE_WAIT_S = 2.0
#: ms: a stall of the stream longer than this is logged (the shorter ones, jitter, only counted)
STALL_SAID_MS = 5.0
#: plans kept by their question's digest: a goal asked again from the same start (a release where the
#: drag already planned it, a replan) is answered from the plan, which planning again would repeat bit for bit
ANSWERS_KEPT = 64
#: the keys whose last put the planner answers a query with (wire.access.ANSWERS), and their messages
PRESENT: dict[str, type[schema.Message]] = {"reach": schema.ReachMap, "plan": schema.Plan}


def cuts(planning: schema.Goal, newer: schema.Goal | None) -> bool:
    """Whether the goal last received (`newer`) ends the plan of `planning`. Any newer goal does, but a
    drag goal's plan is finished after a newer drag goal (the preview under the mouse is shown, then
    the newest is planned: previews keep coming however fast the mouse moves) and after the release
    at the same target (which its plan then answers, by question: `PlannerService.answers`)."""
    if newer is None or newer.goal_id == planning.goal_id:
        return False
    return not (planning.drag and (newer.drag or newer.target == planning.target))


def preview(plan_id: str, goal_id: int, plan: Plan, gamma0: np.ndarray, planner: Planner, cfg: PlannerConfig) -> schema.Plan:
    """The Plan message of a planned path, from the measured support gamma0 (N) it starts in."""
    rows = []
    for w in plan.waypoints:
        ev = w.evaluation
        rows.append(
            schema.PlanWaypoint(
                index=w.index,
                status=w.status,
                phase=w.phase,
                reason=schema.clip(w.reason),
                q=schema.pack(w.q),
                tau=schema.pack(ev.tau),
                gamma=schema.pack(w.gamma),
                contact_points=schema.pack([c.point for c in ev.contacts]),
                contact_forces=schema.pack([c.force for c in ev.contacts]),
                zmp=schema.pack(ev.zmp),
                fzmp=schema.pack(ev.fzmp),
                object=schema.pack(ev.object),
                object_desired=schema.pack(w.desired),
                hands=schema.pack([h.point for h in ev.hands]),
            )
        )
    return schema.Plan(
        plan_id=plan_id,
        goal_id=goal_id,
        stamp_ns=time.time_ns(),
        feasible=plan.feasible,
        reason=schema.clip(plan.reason),
        joint_names=planner.robot.joint_names,
        contact_names=[c.name for c in planner.candidates],
        start_q=schema.pack(plan.start),
        start_gamma=schema.pack(gamma0),
        segment_s=cfg.segment_s,
        rate_hz=cfg.rate_hz,
        waypoints=rows,
        goal=schema.pack(plan.goal),
        goal_tolerance=plan.tolerance,
        final_error=plan.final_error if plan.feasible else 0.0,
        closest=schema.pack(plan.closest if plan.feasible else plan.goal),
        binding=[schema.clip(b.words) for b in plan.binding[:8]],
        plan_ms=plan.ms,
        question=plan.question,
    )


class PlannerService:
    def __init__(self, cfg: PlannerConfig = PlannerConfig()):
        self.cfg = cfg
        self.keys = Keys(cfg.prefix)
        world = load_world(cfg.scene)
        self.scene, self.robot = world.scene, world.robot
        self.planner = Planner(world, cfg.options)
        self.planner.terminal_nlp(cfg.options.solver)  # the settle's and the map's, built before the first goal
        self.controller = Controller(self.robot, self.scene, self.planner.candidates)
        self.lock = threading.Lock()
        # held around every solve of the planning loop, and taken by a stream before its first
        # command: one casadi solve holds the GIL throughout (tens of ms on Valkyrie), longer than
        # the bridge's watchdog, so no solve may run beside a stream
        self.solving = threading.Lock()
        self.wake = threading.Event()
        self.goal: schema.Goal | None = None
        self.state: schema.State | None = None
        self.state_seen = threading.Event()
        self.latest: tuple[schema.Plan, str, Plan, np.ndarray] | None = None  # message, its digest, plan, start support
        self.stream_stop = threading.Event()
        self.streaming: threading.Thread | None = None
        self.bridge_alive = False
        self.activity = Activity.IDLE
        self.log = Log("planner")
        self.reach: ReachMapBuilder | None = None  # the map being built, or the last one
        self.reach_sent = False
        self.map_id = 0
        #: the bytes last put on `reach` and `plan`, by key name: the answer to a late joiner's query
        self.present: dict[str, bytes] = {}
        #: plans by question digest, the newest last (ANSWERS_KEPT)
        self.answers: OrderedDict[str, Plan] = OrderedDict()
        #: (q, γ) the last goal was planned from: the start of every goal while the robot stays within
        #: SAME_START_RAD of it (planner.planning.reach), so that the measured q's noise at rest does not
        #: make each drag update another question (the bridge approves within its start tolerance, 0.02 rad);
        #: dropped when a plan streams
        self.anchor: tuple[np.ndarray, np.ndarray] | None = None

    # -- callbacks: they store and wake; none raises into Zenoh ------------------
    @survives
    def on_goal(self, sample: zenoh.Sample) -> None:
        try:
            goal = schema.decode(schema.Goal, payload(sample, schema.Goal))
            schema.unpack(goal.target, 2, "goal target")
        except WireError as exc:
            self.log(f"refused goal: {exc}")  # not on `status`: a flood of garbage stays here
            return
        with self.lock:
            self.goal = goal
        self.wake.set()

    @survives
    def on_state(self, sample: zenoh.Sample) -> None:
        try:
            state = schema.decode(schema.State, payload(sample, schema.State))
        except WireError as exc:
            self.log(f"ignored state: {exc}")
            return
        self.state = state
        self.state_seen.set()
        thread = self.streaming
        if state.mode in schema.STOPPED and thread is not None and thread.is_alive() and not self.stream_stop.is_set():
            # the bridge rejects everything from here: stop now (once, though states keep coming), and say why
            self.stream_stop.set()
            why = f"the bridge is {state.mode} ({state.fault}): streaming stopped"
            threading.Thread(target=self._stopped, args=(thread, why), daemon=True).start()

    @survives
    def on_approved(self, sample: zenoh.Sample) -> None:
        try:
            msg = schema.decode(schema.Approval, payload(sample, schema.Approval))
        except WireError as exc:
            self.log(f"ignored approval: {exc}")
            return
        if not msg.accepted:
            return
        latest = self.latest
        if latest is None or latest[0].plan_id != msg.plan_id or latest[1] != msg.digest or not latest[0].feasible:
            why = f"approval of {msg.plan_id} is not for the latest feasible preview as this planner sent it; not streaming"
            self.status(self.activity, why)
            return
        self.start_stream(*latest)

    @survives
    def on_abort(self, sample: zenoh.Sample) -> None:
        self.stop_stream("aborted: streaming stopped")

    @survives
    def on_alive(self, sample: zenoh.Sample) -> None:
        if str(sample.key_expr) != self.keys.alive("bridge"):
            return
        self.bridge_alive = sample.kind == zenoh.SampleKind.PUT
        if not self.bridge_alive:
            self.stop_stream("the bridge's liveliness was lost: streaming stopped")

    @survives
    def on_present(self, query: zenoh.Query) -> None:
        """A query on `reach` or `plan` (the app's, at its start): the last put there, as it went out; no reply without one."""
        name = str(query.key_expr).rsplit("/", 1)[-1]
        data = self.present.get(name)
        with query:
            if data is not None:
                query.reply(getattr(self.keys, name), data, encoding=encoding(PRESENT[name]))

    # -- status ----------------------------------------------------------------
    def status(self, state: Activity, text: str) -> None:
        self.activity = state
        print(f"planner: {state}: {text}", file=sys.stderr if "refused" in text or "lost" in text else sys.stdout, flush=True)
        msg = schema.Status(process="planner", stamp_ns=time.time_ns(), state=state, text=schema.clip(text))
        self.status_pub.put(schema.encode(msg))

    # -- planning ----------------------------------------------------------------
    def _superseded(self, goal: schema.Goal) -> bool:
        with self.lock:
            return cuts(goal, self.goal)

    def _start_of(self, q: np.ndarray, gamma: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Where a goal is planned from: the anchor while q is within SAME_START_RAD of it, else q (the new anchor)."""
        if self.anchor is None or not same_start(self.anchor[0], q):
            self.anchor = (q, gamma)
        return self.anchor

    def _streaming(self) -> bool:
        return self.streaming is not None and self.streaming.is_alive()

    def plan_goal(self, goal: schema.Goal) -> None:
        if self._streaming():
            self.status(Activity.EXECUTING, f"goal {goal.goal_id} refused: a plan is executing; wait for it or abort it")
            return
        if not self.state_seen.wait(STATE_WAIT_S):
            self.status(Activity.IDLE, f"goal {goal.goal_id} refused: no state from the bridge in {STATE_WAIT_S} s")
            return
        # a joint at its stop reads past its limit by the stop's give (MuJoCo's, 0.03 mrad on the paper's
        # wrist): the plan starts at the nearest configuration within the limits, which the bridge's start
        # tolerance absorbs, instead of one its verifier refuses
        q = np.clip(schema.unpack(self.state.q, self.robot.nq, "state q"), self.robot.q_min, self.robot.q_max)
        gamma0 = schema.unpack(self.state.gamma, len(self.planner.candidates), "state gamma")
        target = schema.unpack(goal.target, 2, "goal target")
        self.status(Activity.PLANNING, f"goal {goal.goal_id}: to ({target[0]:.3f}, {target[1]:.3f})")
        q, gamma0 = self._start_of(q, gamma0)
        # the map (built in this thread, between goals): its routes where the straight path ends short;
        # the planner finishes it first if it needs a route before the map is done
        reach = self.reach
        question = self.planner.question(target, start=q, reach=reach, start_gamma=gamma0)
        plan = self.answers.get(question)
        if plan is None:
            # a stream approved meanwhile waits for this plan's solves: they stop at the next waypoint
            plan = self.planner.plan_goal(
                target,
                start=q,
                cancelled=lambda: self._superseded(goal) or self._streaming(),
                reach=reach,
                start_gamma=gamma0,
            )
        if self._superseded(goal):
            self.status(Activity.PLANNING, f"goal {goal.goal_id} superseded by a newer goal")
            return
        if self._streaming():
            self.status(Activity.EXECUTING, f"goal {goal.goal_id} dropped: a plan started executing while it was planned")
            return
        self.answers[question] = plan
        self.answers.move_to_end(question)
        while len(self.answers) > ANSWERS_KEPT:
            self.answers.popitem(last=False)
        plan_id = f"{goal.goal_id}-{uuid.uuid4().hex[:8]}"
        msg = preview(plan_id, goal.goal_id, plan, gamma0, self.planner, self.cfg)
        payload = schema.encode(msg)
        self.latest = (msg, schema.digest(payload), plan, gamma0)
        self.present["plan"] = payload
        self.plan_pub.put(payload)
        n, ms = len(plan.waypoints), plan.ms
        if msg.feasible and plan.reached:
            self.status(Activity.PREVIEW, f"plan {plan_id}: {n} waypoints, reaches the goal, planned in {ms:.0f} ms")
        elif msg.feasible:
            self.status(Activity.PREVIEW, f"plan {plan_id}: {n} waypoints, feasible; {plan.shortfall}")
        else:
            self.status(Activity.PREVIEW, f"plan {plan_id} is NOT feasible: {msg.reason}")

    def planning_loop(self, stop: threading.Event) -> None:
        """Goals first, and between them solvers built ahead and the reach map, one solve or build at a
        time: a goal never waits for the map."""
        done = None
        while not stop.is_set():
            with self.solving:
                # fresh solvers first (the next goal's plan takes them instead of building its own), then
                # the map; neither while a plan streams, whose sends their GIL-holding builds would delay
                more = not self._streaming() and (self.planner.problems.prepare() or self._map_step())
            if not self.wake.wait(0.0 if more else 0.1):
                continue
            self.wake.clear()
            with self.lock:
                goal = self.goal
            if goal is None or goal is done:
                continue
            done = goal
            try:
                with self.solving:
                    self.plan_goal(goal)
            except (PlannerError, WireError) as exc:
                self.status(Activity.IDLE, f"goal {goal.goal_id} refused: {exc}")

    # -- the reach map ------------------------------------------------------------
    def _map_step(self) -> bool:
        """One solve of the reach map, from the measured configuration; True while there is more to do.

        The map starts afresh when the robot has moved since the last one (after every
        motion), and waits while a plan streams (its solves would hold the GIL the
        stream needs) or the bridge is moving.
        """
        state = self.state
        if state is None or state.mode in schema.MOVING or self._streaming():
            return False
        q = schema.unpack(state.q, self.robot.nq, "state q")
        # a joint farther than planner.planning.reach.SAME_START_RAD from the map's start: the robot has moved
        if self.reach is None or not self.reach.covers(q):
            gamma = schema.unpack(state.gamma, len(self.planner.candidates), "state gamma")
            self.reach = ReachMapBuilder(self.planner.problems, q, gamma)
            self.reach_sent = False
        if self.reach_sent:
            return False
        if self.reach.step():
            return True
        self._publish_map(self.reach.result())
        self.reach_sent = True
        return False

    def _publish_map(self, m) -> None:
        self.map_id += 1
        msg = schema.ReachMap(
            map_id=self.map_id,
            stamp_ns=time.time_ns(),
            start_q=schema.pack(m.start),
            xs=schema.pack(m.xs),
            ys=schema.pack(m.ys),
            verdict=schema.pack(m.verdict.astype(float)),
            error=schema.pack(m.error),
            goal_tolerance=self.scene.goal_tolerance,
            seconds=m.seconds,
        )
        data = schema.encode(msg)
        self.present["reach"] = data
        self.reach_pub.put(data)
        c = m.counts()
        self.log(f"reach map {self.map_id}: {c['reached']} cells reached, {c['short']} short, in {m.seconds:.2f} s")

    # -- streaming -----------------------------------------------------------------
    def start_stream(self, msg: schema.Plan, digest: str, plan: Plan, gamma0: np.ndarray) -> None:
        self.present.pop("plan", None)  # approved: no longer a preview to show a late joiner
        self.anchor = None  # the robot moves: the next goal starts from where it is then, its supports too
        self.stop_stream("")
        self.stream_stop = threading.Event()
        self.streaming = threading.Thread(target=self.stream, args=(msg, plan, gamma0, self.stream_stop), daemon=True)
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
            self.status(Activity.IDLE, why)

    def stream(self, msg: schema.Plan, plan: Plan, gamma0: np.ndarray, stop: threading.Event) -> None:
        """The command stream along [start_q, waypoint 0, …]: the equilibrium at every tick, on an absolute schedule.

        The path starts at the measured configuration the plan was made from, so the
        first command is where the robot is, whatever waypoint 0's solve moved.
        """
        qs = np.array([plan.start, *(w.q for w in plan.waypoints)])
        gammas = np.array([gamma0, *(w.gamma for w in plan.waypoints)])
        durations = segment_times(qs, msg.segment_s)
        rate, dt = msg.rate_hz, 1.0 / msg.rate_hz
        ticks = stream_length(rate, durations)
        with self.solving:  # the solve in progress ends first (at most one: none starts while this thread lives)
            pass
        self.status(Activity.EXECUTING, f"streaming plan {msg.plan_id}: {ticks + 1} commands at {rate:.0f} Hz")
        t0, seq, skipped = time.perf_counter(), 0, 0
        while not stop.is_set():
            phase = stream_phase(seq, rate, durations)
            q, gamma = interpolate(qs, phase), interpolate(gammas, phase)
            tau = self.controller(q, gamma)
            cmd = schema.Command(
                seq=seq,
                stamp_ns=time.time_ns(),
                plan_id=msg.plan_id,
                q_des=schema.pack(q),
                tau_ff=schema.pack(tau),
                phase=phase,
                final=seq == ticks,
            )
            self.cmd_pub.put(schema.encode(cmd))
            if seq == ticks:
                break
            wait = t0 + (seq + 1) * dt - time.perf_counter()
            if wait > 0:
                stop.wait(wait)
            # on to the tick due now: after a stall (of this process, or the machine, in the wait or
            # out of it) the missed ticks are skipped, not sent in a burst, which would drive the robot
            # through them faster than the plan's pace; the bridge rode through the gap on its own
            # verified plan and takes the stream back there
            due = min(int((time.perf_counter() - t0) * rate), ticks)
            if due > seq + 1:
                skipped += due - seq - 1
                if (due - seq) * dt * 1e3 > STALL_SAID_MS:
                    self.log(f"stream: {due - seq - 1} ticks skipped after a stall of {(due - seq) * dt * 1e3:.0f} ms")
            seq = max(seq + 1, due)
        if stop.is_set():
            return
        more = f" ({skipped} ticks skipped after stalls)" if skipped else ""
        self.status(Activity.IDLE, f"plan {msg.plan_id} streamed to its last waypoint{more}")

    # -- the process -----------------------------------------------------------------
    def run(self, stop: threading.Event) -> None:
        prompt_callbacks()
        # the whole process, before the session opens: a normal-priority thread holding the
        # GIL (a Zenoh callback) would otherwise stall the real-time stream behind it
        realtime("planner")
        k = self.keys
        with ExitStack() as owned:
            owned.enter_context(cpus_awake("planner", self.cfg.cpus_awake))
            session = owned.enter_context(open_session(self.cfg.endpoints))
            declare = owned.enter_context
            self.status_pub = declare(session.declare_publisher(k.status, encoding=encoding(schema.Status)))
            self.plan_pub = declare(
                session.declare_publisher(
                    k.plan, encoding=encoding(schema.Plan), congestion_control=zenoh.CongestionControl.BLOCK
                )
            )
            qos = {}
            if self.cfg.cmd_qos == "realtime":
                # express: sent at once, not batched; REAL_TIME: ahead of previews and state. DROP, not
                # BLOCK: with BLOCK one slow subscriber of `cmd` (a recorder, a probe) stalls the
                # router's forwarding, and the bridge's watchdog fires; a dropped tick is one the
                # bridge's seq check and watchdog already handle.
                qos = dict(congestion_control=zenoh.CongestionControl.DROP, priority=zenoh.Priority.REAL_TIME, express=True)
            self.cmd_pub = declare(session.declare_publisher(k.cmd, encoding=encoding(schema.Command), **qos))
            self.reach_pub = declare(session.declare_publisher(k.reach, encoding=encoding(schema.ReachMap)))
            declare(session.declare_subscriber(k.goal, self.on_goal))
            declare(session.declare_subscriber(k.state, self.on_state))
            declare(session.declare_subscriber(k.approved, self.on_approved))
            declare(session.declare_subscriber(k.abort, self.on_abort))
            declare(session.liveliness().declare_subscriber(k.alive_all, self.on_alive, history=True))
            for name in PRESENT:
                declare(session.declare_queryable(getattr(k, name), self.on_present, complete=True))
            declare(session.liveliness().declare_token(k.alive("planner")))
            worker = threading.Thread(target=self.planning_loop, args=(stop,), daemon=True)
            worker.start()
            # on the way out, before the session closes: the stream stops and the worker ends
            owned.callback(worker.join, 2.0)
            owned.callback(lambda: self.stream_stop.set())  # the stream running then, not the first
            self.status(Activity.IDLE, "planner up: waiting for a goal")
            stop.wait()
