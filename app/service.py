"""`glovebox app`: the browser supervisor, a Zenoh client of the bridge.

The Zenoh callbacks only decode and store into the Supervisor; a refresh thread
draws at REFRESH_HZ; the viser callbacks send through `ZenohActions`.
"""

from __future__ import annotations

import threading
import time
from contextlib import ExitStack

import viser
import zenoh

from app.config import AppConfig
from app.gui import Gui
from app.supervisor import Supervisor
from planner.errors import PlannerError
from planner.world import load_world
from wire import schema
from wire.errors import SessionError, WireError
from wire.keys import Keys
from wire.log import Log
from wire.session import check_free, encoding, open_session, payload

REFRESH_HZ = 25.0
APPROVE_TIMEOUT_S = 2.0


class ZenohActions:
    """What the GUI sends, over the app's one session."""

    def __init__(self, session: zenoh.Session, keys: Keys, owned: ExitStack):
        self.session, self.keys = session, keys
        self.goal_pub = owned.enter_context(session.declare_publisher(keys.goal, encoding=encoding(schema.Goal)))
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


def start_server(host: str, port: int) -> viser.ViserServer:
    """A viser server on exactly host:port; viser would silently take the next free port."""
    check_free(f"tcp/{host}:{port}")
    server = viser.ViserServer(host=host, port=port, verbose=False)
    if server.get_port() != port:
        server.stop()
        raise SessionError(f"cannot serve the GUI on {host}:{port}: the port is taken; choose another with --port")
    return server


class App:
    def __init__(self, cfg: AppConfig = AppConfig()):
        self.cfg = cfg
        self.keys = Keys(cfg.prefix)
        self.world = load_world(cfg.scene)
        self.scene, self.robot, self.candidates = self.world.scene, self.world.robot, self.world.candidates
        robot = self.robot
        self.sup = Supervisor(robot.joint_names, [c.arm for c in self.candidates], robot.effort_limit)
        self.dirty = threading.Event()
        self.log = Log("app")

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

    def _alive(self, sample: zenoh.Sample) -> None:
        self.sup.on_alive(str(sample.key_expr).rsplit("/", 1)[-1], sample.kind == zenoh.SampleKind.PUT)

    def run(self, stop: threading.Event) -> None:
        k = self.keys
        with ExitStack() as owned:
            server = start_server(self.cfg.host, self.cfg.port)
            owned.callback(server.stop)
            session = owned.enter_context(open_session(self.cfg.endpoints))
            declare = owned.enter_context
            actions = ZenohActions(session, k, owned)
            gui = Gui(server, self.scene, self.robot.urdf, self.candidates, self.robot.arm_height, self.sup, actions)
            declare(session.declare_subscriber(k.state, self._store(schema.State, lambda m, _: self.sup.on_state(m))))
            declare(session.declare_subscriber(k.plan, self._store(schema.Plan, self._on_plan)))
            declare(session.declare_subscriber(k.status, self._store(schema.Status, lambda m, _: self.sup.on_status(m))))
            declare(session.declare_subscriber(k.reach, self._store(schema.ReachMap, lambda m, _: self.sup.on_reach(m))))
            declare(session.liveliness().declare_subscriber(k.alive_all, self._alive, history=True))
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
