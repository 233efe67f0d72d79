"""Real processes over real Zenoh on 127.0.0.1, and a probe session to watch and drive them."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

import numpy as np
import zenoh

from glovebox import schema
from glovebox.session import Endpoints, open_session

REPO = Path(__file__).resolve().parents[1]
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
        self.keys = schema.Keys(self.prefix)
        self.tmp = tmp
        self.procs: dict[str, subprocess.Popen] = {}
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
        self.session = wait_for(self._connect, 60, "the bridge's router")
        k = self.keys
        self._subs = [
            self.session.declare_subscriber(k.state, self._on(schema.State, self.states)),
            self.session.declare_subscriber(k.plan, self._on(schema.Plan, self.plans)),
            self.session.declare_subscriber(k.status, self._on(schema.Status, self.statuses)),
            self.session.declare_subscriber(k.cmd, self._count),
            self.session.liveliness().declare_subscriber(k.alive_all, self._on_alive, history=True),
        ]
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
        return wait_for(
            lambda: self.state if self.state.mode not in ("ARMED", "EXECUTING") else None, timeout, "the execution to end"
        )

    def kill(self, name: str, sig=signal.SIGKILL) -> None:
        self.procs[name].send_signal(sig)
        if sig != signal.SIGSTOP:
            self.procs[name].wait(5)

    def close(self) -> None:
        for s in self._subs:
            s.undeclare()
        self.session.close()
        for p in self.procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in self.procs.values():
            try:
                p.wait(5)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
