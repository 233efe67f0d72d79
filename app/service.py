"""`glovebox app`: the browser supervisor, a Zenoh client of the bridge.

The Zenoh callbacks only decode and store into the Supervisor; a refresh thread
draws at REFRESH_HZ; the viser callbacks send through `ZenohActions`. Every request
to the GUI's port passes the login (app.login) first, with the users of
$GLOVEBOX_HOME (app.users); each browser's clicks are its user's.
"""

from __future__ import annotations

import threading
import time
from contextlib import ExitStack

import zenoh

from app.config import AppConfig
from app.gui import Body, Gui
from app.login import Gate, serve
from app.supervisor import Supervisor
from app.users import Users
from planner.errors import PlannerError
from planner.world import load_world
from wire import schema
from wire.errors import WireError
from wire.home import home
from wire.keys import Keys
from wire.log import Log
from wire.session import encoding, open_session, payload

REFRESH_HZ = 25.0
APPROVE_TIMEOUT_S = 2.0
#: s the app waits at its start for the planner's answer (planner_service: the present); none comes at
#: once when no planner is up, and what the planner puts later arrives on the subscribers
PRESENT_TIMEOUT_S = 2.0


class ZenohActions:
    """What the GUI sends, over the app's one session."""

    def __init__(self, session: zenoh.Session, keys: Keys, owned: ExitStack, log: Log):
        self.session, self.keys, self.log = session, keys, log
        self.goal_pub = owned.enter_context(session.declare_publisher(keys.goal, encoding=encoding(schema.Goal)))
        self.status_pub = owned.enter_context(session.declare_publisher(keys.status, encoding=encoding(schema.Status)))
        self.abort_pub = owned.enter_context(
            session.declare_publisher(
                keys.abort,
                encoding=encoding(schema.Abort),
                congestion_control=zenoh.CongestionControl.BLOCK,
                priority=zenoh.Priority.REAL_TIME,
                express=True,
            )
        )

    def send_goal(self, goal: schema.Goal) -> None:
        self.goal_pub.put(schema.encode(goal))

    def approve(self, plan_id: str, digest: str, who: str) -> tuple[bool, str]:
        req = schema.encode(schema.ApproveRequest(plan_id=plan_id, digest=digest, who=who))
        for reply in self.session.get(self.keys.approve, payload=req, timeout=APPROVE_TIMEOUT_S):
            if reply.ok is None:
                return False, f"the bridge answered with an error: {reply.err.payload.to_string()}"
            try:
                ans = schema.decode(schema.ApproveReply, payload(reply.ok, schema.ApproveReply))
            except WireError as exc:
                return False, f"unreadable answer from the bridge: {exc}"
            return ans.accepted, ans.reason
        # no queryable, no consent
        return False, f"no answer from the bridge within {APPROVE_TIMEOUT_S} s: is it running?"

    def abort(self, who: str, reason: str) -> None:
        self.abort_pub.put(schema.encode(schema.Abort(stamp_ns=time.time_ns(), who=who, reason=reason)))

    def reset(self, who: str) -> None:
        self.session.put(self.keys.reset, schema.encode(schema.Reset(stamp_ns=time.time_ns(), who=who)))

    def record(self, text: str) -> None:
        """An event of the GUI (control taken, released, overridden) on `status`, as the app, and in its log."""
        self.log(text)
        self.status_pub.put(schema.encode(schema.Status(process="app", stamp_ns=time.time_ns(), state="CONTROL", text=text)))


class App:
    def __init__(self, cfg: AppConfig = AppConfig()):
        self.cfg = cfg
        self.keys = Keys(cfg.prefix)
        self.world = load_world(cfg.scene)
        self.scene, self.robot, self.candidates = self.world.scene, self.world.robot, self.world.candidates
        robot = self.robot
        self.log = Log("app")
        self.users = Users(home())
        self.gate = Gate(self.users, self.log)
        self.sup = Supervisor(robot.joint_names, [c.arm for c in self.candidates], robot.effort_limit, people=self.gate.person)
        self.dirty = threading.Event()

    def _store(self, cls, into):
        """A callback that decodes and stores; it never raises into Zenoh, whatever arrives."""

        def cb(sample: zenoh.Sample) -> None:
            try:
                data = payload(sample, cls)
                into(schema.decode(cls, data), data)
            except (WireError, PlannerError) as exc:
                self.log(f"ignored a {cls.SCHEMA}: {exc}")
            except Exception as exc:  # a bug of ours on a payload nobody foresaw: the GUI goes on
                self.log(f"{cls.SCHEMA}: {type(exc).__name__}: {exc}")

        return cb

    def _on_plan(self, plan: schema.Plan, payload: bytes) -> None:
        if self.sup.on_plan(plan, schema.digest(payload)):
            self.dirty.set()

    def _ask_present(self, session: zenoh.Session) -> None:
        """The reach map and the preview the planner last put, asked once, after the subscribers are declared
        (so nothing put meanwhile is missed; a map that comes both ways is the same map_id, drawn once)."""
        for key, store in (
            (self.keys.reach, self._store(schema.ReachMap, lambda m, _: self.sup.on_reach(m))),
            (self.keys.plan, self._store(schema.Plan, self._on_plan)),
        ):
            for reply in session.get(key, timeout=PRESENT_TIMEOUT_S):
                if reply.ok is not None:
                    store(reply.ok)
        self.dirty.set()

    def _alive(self, sample: zenoh.Sample) -> None:
        self.sup.on_alive(str(sample.key_expr).rsplit("/", 1)[-1], sample.kind == zenoh.SampleKind.PUT)

    def run(self, stop: threading.Event) -> None:
        k = self.keys
        with ExitStack() as owned:
            if not self.users.list():
                self.log(
                    f"no users in {self.users.path}: nobody can log in to the GUI. Make one with "
                    "`glovebox users add NAME --role supervisor` (`glovebox up` makes the first on its first run)"
                )
            server = serve(self.cfg.host, self.cfg.port, self.gate)
            owned.callback(server.stop)
            session = owned.enter_context(open_session(self.cfg.endpoints))
            declare = owned.enter_context
            actions = ZenohActions(session, k, owned, self.log)
            gui = Gui(
                server, self.scene, Body.of(self.robot), self.candidates, self.world.work_height, self.sup, actions,
                every_pose=self.cfg.draw_every_pose,
            )  # fmt: skip
            top_stop = threading.Event()
            top = threading.Thread(target=gui.top_view_loop, args=(top_stop,), name="top view", daemon=True)
            top.start()
            owned.callback(top.join, 1.0)
            owned.callback(top_stop.set)  # callbacks run last first: stopped, then joined
            declare(session.declare_subscriber(k.state, self._store(schema.State, lambda m, _: self.sup.on_state(m))))
            declare(session.declare_subscriber(k.plan, self._store(schema.Plan, self._on_plan)))
            declare(session.declare_subscriber(k.status, self._store(schema.Status, lambda m, _: self.sup.on_status(m))))
            declare(session.declare_subscriber(k.reach, self._store(schema.ReachMap, lambda m, _: self.sup.on_reach(m))))
            declare(session.liveliness().declare_subscriber(k.alive_all, self._alive, history=True))
            self._ask_present(session)
            declare(session.liveliness().declare_token(k.alive("app")))
            print(f"app: GUI at http://{self.cfg.host}:{self.cfg.port}", flush=True)
            # on a fixed schedule, so a refresh's own time does not lower the rate; a new
            # preview is drawn at once, between the ticks
            period, due = 1.0 / REFRESH_HZ, time.monotonic()
            while not stop.is_set():
                self.dirty.wait(max(0.0, due - time.monotonic()))
                self.dirty.clear()
                gui.refresh()
                now = time.monotonic()
                if now >= due:
                    due = max(due + period, now)  # after a stall: one refresh at once, not the missed ones
