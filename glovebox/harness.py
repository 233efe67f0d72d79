"""The harness the tests and the benchmarks share: real processes, real Zenoh, a real browser.

- `Stack`: a bridge and a planner (and an app) as child processes on 127.0.0.1,
  plus a probe session that watches every message and drives them.
- The browser helpers: Debian's chromium and its flags, where a world point shows
  in the page through the app's initial camera, and a mouse drag.

It stands on the processes' own modules and on the wire; nothing of the product imports it.
"""

from __future__ import annotations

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

import numpy as np
import zenoh

from app.gui import CAMERA_FOV, CAMERA_LOOK_AT, CAMERA_POSITION
from wire import schema
from wire.keys import Keys
from wire.schema import MOVING
from wire.session import Endpoints, open_session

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


def try_open(router: str):
    """A client session on router, or None while it is not up yet."""
    try:
        return open_session(Endpoints("client", connect=(router,)))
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


def pixel(p) -> tuple[float, float]:
    """Where world point p appears in the page, through the app's initial camera (z up)."""
    eye, look = np.array(CAMERA_POSITION), np.array(CAMERA_LOOK_AT)
    f = (look - eye) / np.linalg.norm(look - eye)
    r = np.cross(f, [0.0, 0.0, 1.0])
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    d = np.asarray(p, float) - eye
    focal = VIEW["height"] / 2 / np.tan(CAMERA_FOV / 2)
    return VIEW["width"] / 2 + focal * (d @ r) / (d @ f), VIEW["height"] / 2 - focal * (d @ u) / (d @ f)


def drag(page, a, b, steps: int = 25) -> None:
    """Press at pixel a, move to b in steps the browser sees as a drag, release."""
    page.mouse.move(*a)
    page.mouse.down()
    for s in np.linspace(0, 1, steps)[1:]:
        page.mouse.move(a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1]))
        time.sleep(0.02)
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
    ):
        self.port = free_port()
        self.router = f"tcp/127.0.0.1:{self.port}"
        self.prefix = f"test/{uuid.uuid4().hex[:8]}"
        self.keys = Keys(self.prefix)
        self.tmp = tmp
        self.procs: dict[str, subprocess.Popen] = {}
        self.owned = ExitStack()  # the probe session and what it declares, closed by close()
        self.logs: dict[str, Path] = {}
        self.lock = threading.Lock()
        self.states: list[schema.State] = []
        self.plans: list[schema.Plan] = []
        self.statuses: list[schema.Status] = []
        self.alive: dict[str, bool] = {}
        self.cmds = 0
        common = ["--prefix", self.prefix]
        watchdog = [] if watchdog_ms is None else ["--watchdog-ms", str(watchdog_ms)]
        self.start("bridge", ["bridge", *common, "--listen", self.router, *watchdog, *bridge_args])
        self.session = self.owned.enter_context(wait_for(self._connect, 60, "the bridge's router"))
        k, declare = self.keys, self.owned.enter_context
        declare(self.session.declare_subscriber(k.state, self._on(schema.State, self.states)))
        declare(self.session.declare_subscriber(k.plan, self._on(schema.Plan, self.plans)))
        declare(self.session.declare_subscriber(k.status, self._on(schema.Status, self.statuses)))
        declare(self.session.declare_subscriber(k.cmd, self._count))
        declare(self.session.liveliness().declare_subscriber(k.alive_all, self._on_alive, history=True))
        if planner:
            args = ["planner", *common, "--connect", self.router, "--segment-time", str(segment_time), *planner_args]
            self.start("planner", args)
            wait_for(lambda: self.alive.get("planner"), 60, "the planner's liveliness token")
        if app_port is not None:
            self.start("app", ["app", *common, "--connect", self.router, "--port", str(app_port)])
            wait_for(lambda: self.alive.get("app"), 60, "the app's liveliness token")
        wait_for(lambda: self.states, 10, "the bridge's state")

    def start(self, name: str, args: list[str]) -> None:
        self.logs[name] = self.tmp / f"{name}.log"
        with open(self.logs[name], "w") as log:
            env = dict(os.environ, PYTHONUNBUFFERED="1")
            cmd = [sys.executable, "-m", "glovebox.cli", *args]
            self.procs[name] = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, cwd=REPO, env=env)

    def log(self, name: str) -> str:
        return self.logs[name].read_text()

    def _connect(self):
        try:
            return open_session(Endpoints("client", connect=(self.router,)))
        except Exception:
            if self.procs["bridge"].poll() is not None:
                raise AssertionError(f"the bridge exited:\n{self.log('bridge')}") from None
            return None

    def _on(self, cls, into: list):
        def cb(sample: zenoh.Sample) -> None:
            msg = schema.decode(cls, sample.payload.to_bytes())
            with self.lock:
                into.append(msg)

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
        return schema.unpack(self.state.q, 8).copy()

    def put(self, key: str, msg_or_bytes) -> None:
        payload = msg_or_bytes if isinstance(msg_or_bytes, bytes) else schema.encode(msg_or_bytes)
        self.session.put(key, payload)

    def goal(self, goal_id: int, target) -> schema.Plan:
        n = len(self.plans)
        self.put(self.keys.goal, schema.Goal(goal_id=goal_id, stamp_ns=time.time_ns(), target=schema.pack(target), who="test"))
        wait_for(lambda: len(self.plans) > n and self.plans[-1].goal_id == goal_id, 30, f"the preview of goal {goal_id}")
        return self.plans[-1]

    def approve(self, plan_id: str) -> schema.ApproveReply:
        req = schema.encode(schema.ApproveRequest(plan_id=plan_id, who="test"))
        replies = list(self.session.get(self.keys.approve, payload=req, timeout=5.0))
        assert len(replies) == 1 and replies[0].ok is not None, replies
        return schema.decode(schema.ApproveReply, replies[0].ok.payload.to_bytes())

    def wait_mode(self, mode: str, timeout: float = 10.0) -> schema.State:
        return wait_for(lambda: self.state if self.state.mode == mode else None, timeout, f"bridge mode {mode}")

    def wait_done(self, timeout: float) -> schema.State:
        """Until the bridge leaves ARMED/EXECUTING: IDLE at the end of the plan, or a hold."""
        return wait_for(lambda: self.state if self.state.mode not in MOVING else None, timeout, "the execution to end")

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
