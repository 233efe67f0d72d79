"""The harness the tests and the benchmarks share: real processes, real Zenoh, a real browser.

- `Stack`: a bridge and a planner (and an app) as child processes on 127.0.0.1,
  plus a probe session that watches every message and drives them.
- The browser helpers: Debian's chromium and its flags, where a world point shows
  in the page through the app's initial camera, and a mouse drag.

It stands on the processes' own modules and on the wire; nothing of the product imports it.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
import uuid
from contextlib import ExitStack
from pathlib import Path

import msgspec
import numpy as np
import pinocchio as pin
import zenoh

from app.gui import CAMERA_FOV, camera
from wire import pki, schema
from wire.errors import WireError
from wire.keys import Keys
from wire.schema import MOVING
from wire.session import Endpoints, host_port, open_session

#: where the processes run from: the tree this module was imported from
REPO = Path(__file__).resolve().parents[1]
#: the page size every browser test and benchmark uses
VIEW = {"width": 1400, "height": 900}
#: Debian's chromium, headless with software WebGL, and nothing that reaches the internet
FLAGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
#: the bridge's watchdog in tests whose subject is not the watchdog. This shared VM stalls
#: a process for 30-95 ms now and then (benchmarks.runtime, "longest gap"), which trips the
#: product's 20 ms default; the watchdog itself is tested in test_safety and by SIGKILL/SIGSTOP.
#: Benchmarks pass watchdog_ms=None: they run the product's default.
TEST_WATCHDOG_MS = 250.0
#: the ride-through in the same tests, for the same stalls: with the product's 100 ms a stall of 100-250 ms
#: (one froze a CI run for ~250 ms) would hold a test that is not about it. Tests of the ride-through
#: itself pass ride_through_ms=None: the product's default.
TEST_RIDE_THROUGH_MS = 250.0


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for(condition, timeout: float, what: str):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(0.005)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def client(router: str, role: str = "app", home: Path | None = None) -> Endpoints:
    """A client of router as `role`: mTLS with the credentials in `home` for a tls/ router, plain for tcp/."""
    return dataclasses.replace(Endpoints.client(role, router, secure=router.startswith("tls/")), home=home)


def _listening(endpoint: str) -> bool:
    """Something accepts connections at a tcp/ or tls/ endpoint."""
    with socket.socket() as s:
        return s.connect_ex(host_port(endpoint)) == 0


def try_open(router: str, role: str = "app", home: Path | None = None):
    """A client session on router, or None while it is not up yet."""
    try:
        return open_session(client(router, role, home))
    except Exception:
        return None


def goto(page, url: str) -> bool:
    """Load url in a Playwright page; False while the server is not up yet."""
    try:
        page.goto(url, timeout=5_000)
        return True
    except Exception:
        return False


class NoBrowser(RuntimeError):
    """No Chromium to test in: install Debian's (apt-get install -y chromium; .ci/run does)."""


def chromium() -> str:
    """Debian's chromium (or $GLOVEBOX_CHROMIUM)."""
    path = os.environ.get("GLOVEBOX_CHROMIUM") or shutil.which("chromium") or shutil.which("chromium-browser")
    if not path:
        raise NoBrowser(
            "no Chromium found: install Debian's (apt-get install -y chromium; .ci/run does) or set GLOVEBOX_CHROMIUM"
        )
    return path


def pixel(p, world) -> tuple[float, float]:
    """Where world point p appears in the page, through the app's initial camera (z up) on `world`."""
    eye, look = camera(world.scene, world.work_height)
    f = (look - eye) / np.linalg.norm(look - eye)
    r = np.cross(f, [0.0, 0.0, 1.0])
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    d = np.asarray(p, float) - eye
    focal = VIEW["height"] / 2 / np.tan(CAMERA_FOV / 2)
    return VIEW["width"] / 2 + focal * (d @ r) / (d @ f), VIEW["height"] / 2 - focal * (d @ u) / (d @ f)


def viser_metadata(frame: bytes) -> bytes:
    """The msgpack part of one of viser's websocket frames: [8-byte size, 8-byte zstd size, zstd bytes, buffers]."""
    import zstandard

    size, packed = int.from_bytes(frame[:8], "little"), int.from_bytes(frame[8:16], "little")
    return zstandard.ZstdDecompressor().decompress(frame[16 : 16 + packed], max_output_size=size)


def viser_buffers(frame: bytes, lengths) -> list[bytes]:
    """The raw binary buffers after a frame's zstd part, each 8-byte aligned from the frame's start
    (viser.infra._infra), by the lengths its metadata's `binaryBufferLengths` gives."""
    offset, out = 16 + int.from_bytes(frame[8:16], "little"), []
    for n in lengths:
        offset += (8 - offset % 8) % 8
        out.append(frame[offset : offset + n])
        offset += n
    return out


def viser_messages(frames, t0: float = -np.inf, t1: float = np.inf):
    """(receipt, message, buffers) of every message in (receipt, frame) pairs of viser's websocket frames
    received between t0 and t1: a batch is msgpack, an array in it a placeholder for one of the binary
    buffers after it (viser_buffers)."""
    import msgspec

    for t, frame in frames:
        if t0 <= t <= t1:
            batch = msgspec.msgpack.decode(viser_metadata(frame))
            buffers = viser_buffers(frame, batch["binaryBufferLengths"])
            for m in batch.get("messages", []):
                yield t, m, buffers


def viser_array(value: dict, buffers: list[bytes]) -> np.ndarray:
    """The array a message's placeholder ({"__binary_index": i, "dtype": …}) stands for."""
    return np.frombuffer(buffers[value["__binary_index"]], value["dtype"])


def viser_updates(frames, name: str, prop: str, t0: float = -np.inf, t1: float = np.inf) -> list[np.ndarray]:
    """The arrays of `prop` a page received for scene node `name` between t0 and t1 (viser_messages)."""

    def walk(x, buffers, out):
        if isinstance(x, dict):
            updates = x.get("updates") if x.get("name") == name else None
            value = updates.get(prop) if isinstance(updates, dict) else None
            if isinstance(value, dict) and "__binary_index" in value:
                out.append(viser_array(value, buffers))
            for v in x.values():
                walk(v, buffers, out)
        elif isinstance(x, list):
            for v in x:
                walk(v, buffers, out)

    out = []
    named = [(t, frame) for t, frame in frames if name.encode() in viser_metadata(frame)]
    for _, m, buffers in viser_messages(named, t0, t1):
        walk(m, buffers, out)
    return out


def drag(page, a, b, steps: int = 25, pause: float = 0.02) -> None:
    """Press at pixel a, move to b in steps the browser sees as a drag (`pause` s each), release."""
    page.mouse.move(*a)
    page.mouse.down()
    for s in np.linspace(0, 1, steps)[1:]:
        page.mouse.move(a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1]))
        time.sleep(pause)
    page.mouse.up()


class Stack:
    """A bridge and a planner as child processes, plus a probe client."""

    def __init__(
        self,
        tmp: Path,
        segment_time: float = 0.5,
        bridge_args=(),
        planner_args=(),
        planner: bool = True,
        app_port: int | None = None,
        watchdog_ms: float | None = TEST_WATCHDOG_MS,
        ride_through_ms: float | None = TEST_RIDE_THROUGH_MS,
        up: tuple[str, ...] | None = None,
        bridge_env: dict[str, str] | None = None,
        secure: bool = True,
    ):
        """The processes one by one; or, with `up` (its extra flags), `glovebox up` starting them all.

        `secure`: mTLS and the router's access control, as in the product, with a CA and
        credentials of the stack's own in tmp/home ($GLOVEBOX_HOME of every child); False:
        plain tcp (--insecure), for tests of what the bridge refuses by itself.
        """
        self.port = free_port()
        self.secure = secure
        self.router = f"{'tls' if secure else 'tcp'}/127.0.0.1:{self.port}"
        #: the observers' relay (glovebox.relay), as `up` starts it; plain tcp has no roles, and none
        self.relay = f"tls/127.0.0.1:{free_port()}" if secure else None
        self.home = tmp / "home"
        self.home.mkdir(mode=0o700, exist_ok=True)
        if secure:
            pki.ensure(self.home)  # here, before the children: they find it made
        self.prefix = f"test/{uuid.uuid4().hex[:8]}"
        self.keys = Keys(self.prefix)
        self.tmp = tmp
        self.procs: dict[str, subprocess.Popen] = {}
        self.owned = ExitStack()  # the probe session and what it declares, closed by close()
        self.roles: dict[str, zenoh.Session] = {}  # sessions of other roles (as_role)
        self.logs: dict[str, Path] = {}
        self.lock = threading.Lock()
        self.states: list[schema.State] = []
        self.plans: list[schema.Plan] = []
        self.digests: dict[str, str] = {}  # plan id → the digest of the plan's bytes as they came
        self.statuses: list[schema.Status] = []
        self.maps: list[tuple[int, schema.ReachMap]] = []  # (receipt, monotonic ns; the map)
        self.alive: dict[str, bool] = {}
        self.cmds = 0
        common = ["--prefix", self.prefix]
        watchdog = [] if watchdog_ms is None else ["--watchdog-ms", str(watchdog_ms)]
        watchdog += [] if ride_through_ms is None else ["--ride-through-ms", str(ride_through_ms)]
        if up is not None:
            self.gui_port = free_port()
            args = ["up", *common, "--router", self.router, "--port", str(self.gui_port), *watchdog]
            args += ["--relay", self.relay] if secure else []
            self.start("up", [*args, "--recordings", str(tmp / "recordings"), "--segment-time", str(segment_time), *up])
            planner = False  # up starts it, and the app and the recorder
        else:
            self.start("bridge", ["bridge", *common, "--listen", self.router, *watchdog, *bridge_args], bridge_env)
        self.session = self.owned.enter_context(wait_for(self._connect, 60, "the bridge's router"))
        k, declare = self.keys, self.owned.enter_context
        declare(self.session.declare_subscriber(k.state, self._on(schema.State, self.states)))
        declare(self.session.declare_subscriber(k.plan, self._on(schema.Plan, self.plans)))
        declare(self.session.declare_subscriber(k.status, self._on(schema.Status, self.statuses)))
        declare(self.session.declare_subscriber(k.reach, self._on(schema.ReachMap, self.maps)))
        declare(self.session.declare_subscriber(k.cmd, self._count))
        declare(self.session.liveliness().declare_subscriber(k.alive_all, self._on_alive, history=True))
        if secure and up is None:
            self.start("relay", ["relay", *common, "--listen", self.relay, "--connect", self.router])
            wait_for(lambda: "relay: up" in self.log("relay"), 60, "the observers' relay")
        if planner:
            args = ["planner", *common, "--connect", self.router, "--segment-time", str(segment_time), *planner_args]
            self.start("planner", args)
            wait_for(lambda: self.alive.get("planner"), 60, "the planner's liveliness token")
        if app_port is not None:
            self.start("app", ["app", *common, "--connect", self.router, "--port", str(app_port)])
            wait_for(lambda: self.alive.get("app"), 60, "the app's liveliness token")
        if up is not None:
            wait_for(lambda: self.alive.get("planner") and self.alive.get("app"), 60, "up's planner and app")
            if secure:
                wait_for(lambda: _listening(self.relay), 60, "up's relay")
        wait_for(lambda: self.states, 10, "the bridge's state")

    def start(self, name: str, args: list[str], env: dict[str, str] | None = None) -> None:
        self.logs[name] = self.tmp / f"{name}.log"
        if not self.secure and args[0] in ("bridge", "planner", "app", "record", "up"):
            args = [*args, "--insecure"]
        with open(self.logs[name], "w") as log:
            env = dict(os.environ, PYTHONUNBUFFERED="1", GLOVEBOX_HOME=str(self.home), **(env or {}))
            cmd = [sys.executable, "-m", "glovebox.cli", *args]
            self.procs[name] = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, cwd=REPO, env=env)

    def log(self, name: str) -> str:
        return self.logs[name].read_text()

    def endpoints(self, role: str) -> Endpoints:
        """A client session of this stack's bus as `role`: an observer's of its relay, every other's of the router."""
        if role == pki.OBSERVER_ROLE and self.relay is not None:
            return client(self.relay, role, self.home)
        return client(self.router, role, self.home)

    def _connect(self):
        try:
            return open_session(self.endpoints("app"))  # it puts goals, approves and aborts: the app's rights
        except Exception:
            first = next(iter(self.procs))
            if self.procs[first].poll() is not None:
                raise AssertionError(f"{first} exited:\n{self.log(first)}") from None
            return None

    def pid(self, command: str) -> int | None:
        """The pid of this stack's `glovebox <command>` process, however it was started (by `up`, say)."""
        for d in Path("/proc").iterdir():
            try:
                argv = (d / "cmdline").read_bytes().split(b"\0")
            except OSError:
                continue
            if d.name.isdigit() and b"glovebox.cli" in argv and command.encode() in argv and self.prefix.encode() in argv:
                return int(d.name)
        return None

    def _on(self, cls, into: list):
        def cb(sample: zenoh.Sample) -> None:
            payload = sample.payload.to_bytes()
            try:
                msg = schema.decode(cls, payload)
            except WireError:  # a liar's garbage: the probe watches the genuine traffic
                return
            with self.lock:
                if cls is schema.Plan:  # before the plan shows: a waiter may approve it at once
                    self.digests.setdefault(msg.plan_id, schema.digest(payload))  # the first, as the bridge keeps it
                into.append((time.monotonic_ns(), msg) if cls is schema.ReachMap else msg)

        return cb

    def _count(self, sample) -> None:
        self.cmds += 1

    def _on_alive(self, sample: zenoh.Sample) -> None:
        self.alive[str(sample.key_expr).rsplit("/", 1)[-1]] = sample.kind == zenoh.SampleKind.PUT

    # -- driving -----------------------------------------------------------------
    @property
    def state(self) -> schema.State:
        with self.lock:
            return self.states[-1]

    def q(self) -> np.ndarray:
        return np.frombuffer(self.state.q, dtype="<f8").copy()

    def put(self, key: str, msg_or_bytes, role: str = "app") -> None:
        """Put as `role`: the probe's own session is the app's; another role's is opened on first use."""
        payload = msg_or_bytes if isinstance(msg_or_bytes, bytes) else schema.encode(msg_or_bytes)
        self.as_role(role).put(key, payload)

    def as_role(self, role: str) -> zenoh.Session:
        """A session of the stack's bus with `role`'s certificate (the probe's for the app), closed by close()."""
        if role == "app":
            return self.session
        if role not in self.roles:
            self.roles[role] = self.owned.enter_context(open_session(self.endpoints(role)))
        return self.roles[role]

    def goal(self, goal_id: int, target) -> schema.Plan:
        n = len(self.plans)
        self.put(self.keys.goal, schema.Goal(goal_id=goal_id, stamp_ns=time.time_ns(), target=schema.pack(target), who="test"))
        wait_for(lambda: len(self.plans) > n and self.plans[-1].goal_id == goal_id, 30, f"the preview of goal {goal_id}")
        return self.plans[-1]

    def approve(self, plan_id: str, digest: str | None = None) -> schema.ApproveReply:
        """Approve a plan as the probe saw it (or by another digest)."""
        digest = self.digests.get(plan_id, "0" * 64) if digest is None else digest
        req = schema.encode(schema.ApproveRequest(plan_id=plan_id, digest=digest, who="test"))
        replies = list(self.session.get(self.keys.approve, payload=req, timeout=5.0))
        assert len(replies) == 1 and replies[0].ok is not None, replies
        return schema.decode(schema.ApproveReply, replies[0].ok.payload.to_bytes())

    def mark(self) -> int:
        """Where the bridge's states stand now: a `since` for wait_mode."""
        with self.lock:
            return len(self.states)

    def wait_mode(self, mode: str, timeout: float = 10.0, since: int | None = None) -> schema.State:
        """The bridge in `mode` now, or (given `since`, a mark()) in any state received after the mark:
        a mode held for a motion's few seconds is missed by a test thread busy elsewhere that long (a
        browser click waits for its frames in software WebGL), never by the record."""

        def seen():
            if since is None:
                return self.state if self.state.mode == mode else None
            with self.lock:
                return next((s for s in self.states[since:] if s.mode == mode), None)

        return self._wait(seen, timeout, f"bridge mode {mode}")

    def told(self, last: int = 8) -> str:
        """The bridge's mode and fault now, and the last status lines on the bus: what a failed wait saw."""
        with self.lock:
            s = self.states[-1] if self.states else None
        lines = "; ".join(f"{m.process}: {m.text}" for m in self.statuses[-last:])
        return f"the bridge is {s.mode if s else 'silent'} ({s.fault if s else ''}); last statuses: {lines}"

    def wait_done(self, timeout: float) -> schema.State:
        """Until the bridge leaves ARMED/EXECUTING: IDLE at the end of the plan, or a hold."""
        return self._wait(lambda: self.state if self.state.mode not in MOVING else None, timeout, "the execution to end")

    def _wait(self, condition, timeout: float, what: str):
        """wait_for, and a timeout that says what the bridge and the bus said: a failure seen once on a
        loaded runner must say what happened instead."""
        try:
            return wait_for(condition, timeout, what)
        except AssertionError as exc:
            raise AssertionError(f"{exc}; {self.told()}") from None

    def kill(self, name: str, sig=signal.SIGKILL) -> None:
        self.procs[name].send_signal(sig)
        if sig != signal.SIGSTOP:
            self.procs[name].wait(5)

    def close(self) -> None:
        self.owned.close()  # the probe's subscribers, then its session
        for p in self.procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in self.procs.values():
            try:
                p.wait(5)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


class ProbePlanner:
    """Plans and streams in the test's own process, exactly as the planner service does: the
    genuine article a test then lies beside (planner library, planner_service.preview)."""

    def __init__(self, world, segment_s: float = 1.0, rate_hz: float = 500.0):
        from planner.physics import Controller
        from planner.planning import Planner
        from planner_service.config import PlannerConfig

        self.world, self.cfg = world, PlannerConfig(segment_s=segment_s, rate_hz=rate_hz)
        self.planner = Planner(world, self.cfg.options)
        self.controller = Controller(world.robot, world.scene, list(world.candidates))

    def plan(self, plan_id: str, state: schema.State, forward: float) -> schema.Plan:
        """A plan from the measured state, the bar `forward` m ahead along +y."""
        from planner.physics import controller
        from planner_service.service import preview

        robot = self.world.robot
        q = np.frombuffer(state.q, dtype="<f8").copy()
        gamma0 = np.frombuffer(state.gamma, dtype="<f8").copy()
        data = robot.model.createData()
        pin.framesForwardKinematics(robot.model, data, q)
        hands = controller.hand_points(robot, self.world.scene, data)
        start = ((hands[0] + hands[1]) / 2)[:2]
        plan = self.planner.plan(self.world.scene.path_between(start, start + [0.0, forward]), start=q)
        assert plan.feasible, plan.reason
        return preview(plan_id, 1, plan, gamma0, self.planner, self.cfg)

    def command(self, msg: schema.Plan, seq: int, **change) -> schema.Command:
        """Command seq of msg's stream, as the planner would send it now; `change` lies in it."""
        from planner.planning import interpolate, segment_times, stream_length, stream_phase

        n, k = len(msg.joint_names), len(msg.contact_names)
        qs = np.array([schema.unpack(msg.start_q, n), *(schema.unpack(w.q, n) for w in msg.waypoints)])
        gammas = np.array([schema.unpack(msg.start_gamma, k), *(schema.unpack(w.gamma, k) for w in msg.waypoints)])
        durations = segment_times(qs, msg.segment_s)
        phase = stream_phase(seq, msg.rate_hz, durations)
        q = interpolate(qs, phase)
        fields = dict(
            seq=seq,
            stamp_ns=time.time_ns(),
            plan_id=msg.plan_id,
            q_des=schema.pack(q),
            tau_ff=schema.pack(self.controller(q, interpolate(gammas, phase))),
            phase=phase,
            final=seq == stream_length(msg.rate_hz, durations),
        )
        return schema.Command(**(fields | change))


class Liar:
    """A second client on the bus that lies in well-formed messages: it follows what the genuine
    processes send (the latest plan, the latest command), forges the stream's next command as the
    planner would send it (ProbePlanner), and changes in it what it is told to."""

    def __init__(self, stack: Stack, world, role: str = "planner"):
        self.keys = stack.keys
        self.probe = ProbePlanner(world)
        self.owned = ExitStack()
        self.session = self.owned.enter_context(open_session(stack.endpoints(role)))
        self.lock = threading.Lock()
        self.sent: set[bytes] = set()
        self.cmd: schema.Command | None = None
        self.first: schema.Command | None = None  # the stream's first command seen: when it began
        self.plan: schema.Plan | None = None
        self.owned.enter_context(self.session.declare_subscriber(self.keys.cmd, self._on_cmd))
        self.owned.enter_context(self.session.declare_subscriber(self.keys.plan, self._on_plan))
        self.forged = 0
        self.seqs: list[int] = []  # the seq of every command it forged, as sent

    def _on_cmd(self, sample) -> None:
        payload = sample.payload.to_bytes()
        if payload not in self.sent:  # its own lies come back to it too
            with self.lock:
                self.cmd = schema.decode(schema.Command, payload)
                if self.cmd.seq == 0 or self.first is None or self.first.plan_id != self.cmd.plan_id:
                    self.first = self.cmd

    def _on_plan(self, sample) -> None:
        payload = sample.payload.to_bytes()
        if payload not in self.sent:
            with self.lock:
                self.plan = schema.decode(schema.Plan, payload)

    def put(self, key: str, msg_or_bytes) -> None:
        payload = msg_or_bytes if isinstance(msg_or_bytes, bytes) else schema.encode(msg_or_bytes)
        self.sent.add(payload)
        self.session.put(key, payload)

    #: s ahead of the genuine stream the liar forges its command: due that soon, still to come
    #: when the lie arrives (the liar's own copy of the stream may lag it by a few periods)
    LEAD_S = 0.006

    def command(self, change) -> schema.Command:
        """A command of the genuine stream still to come, exactly as the planner will send it,
        passed through `change` (Command → the fields to change); sent."""
        with self.lock:
            first, plan = self.first, self.plan
        # the planner streams on an absolute schedule from its first command, on this machine's clock
        seq = first.seq + int((time.time_ns() - first.stamp_ns) / 1e9 * plan.rate_hz + self.LEAD_S * plan.rate_hz)
        base = self.probe.command(plan, seq)
        msg = msgspec.structs.replace(base, **change(base))
        self.put(self.keys.cmd, msg)
        self.forged += 1
        self.seqs.append(msg.seq)
        return msg

    def close(self) -> None:
        self.owned.close()


# -- GUI logins (app.users, app.login), for the browser tests and benchmarks ---------------------
# Added with the GUI's logins, apart from the rest; imports are local so the module's head is untouched.

#: what `glovebox up` prints on its first run: the first supervisor's one-time login URL
UP_LOGIN = r"^glovebox: log in at (\S+)$"


def new_login(home: Path, port: int, name: str, role: str = "supervisor") -> str:
    """A new GUI user in `home` (the app's $GLOVEBOX_HOME), and its one-time login URL for the GUI on 127.0.0.1:port."""
    from app.users import Users, login_url

    return login_url(f"http://127.0.0.1:{port}", Users(home).add(name, role))


def up_login(log: Path, timeout: float = 60.0) -> str:
    """The first supervisor's login URL, as `glovebox up` printed it into its log."""
    import re

    found = wait_for(lambda: re.search(UP_LOGIN, log.read_text(), re.M), timeout, f"`glovebox: log in at <URL>` in {log}")
    return found.group(1)


def log_in(page, url: str, timeout: float = 60.0) -> None:
    """Open a login URL in a Playwright page, again while the GUI is not up yet; AssertionError with
    the page's words when the login is refused. (Opening a used link again is harmless: the page's
    cookie is already set by then, and the GUI sends a logged-in browser on to its page.)"""

    def attempt():
        try:
            return page.goto(url, timeout=5_000)
        except Exception:
            return None

    response = wait_for(attempt, timeout, f"the GUI at {url}")
    if response.status != 200:
        raise AssertionError(f"login refused (HTTP {response.status}): {page.inner_text('body')}")
