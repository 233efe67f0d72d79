"""`glovebox up`: bridge, planner and GUI as separate processes on 127.0.0.1.

The bridge starts first: its session is the Zenoh router the others connect to. Then the
observers' relay (glovebox.relay), where observers connect, so that none of them can take
one of the router's sessions from the stack's own processes.

- A relay, recorder, planner or app that dies is started again, after a backoff that
  doubles from RESTART_S up to RESTART_MAX_S (back to RESTART_S once it has run
  STEADY_S), and `up` says so. The bridge is never stopped because another died:
  the robot stays held by it.
- The bridge dying ends `up` (exit 1): the robot's interface and the safety
  authority are gone, and a new bridge would start a new session without the
  operator knowing.
- Ctrl-C or SIGTERM stops every child within STOP_S, by SIGTERM and then SIGKILL,
  so nothing is left running.
- Every start prints a fresh one-time login link for the first supervisor (made on the
  first run), as Jupyter prints its token: whoever reads this terminal could run
  `glovebox users login` anyway. Only with the GUI on loopback: with --host beyond it the
  link would cross the network in clear HTTP, so none is made or printed (`login_line`).
"""

from __future__ import annotations

import ipaddress
import signal
import socket
import subprocess
import sys
import threading
import time

from glovebox.errors import UpError
from wire import pki
from wire.home import home
from wire.session import INSECURE_ROUTER, ROUTER, check_free, host_port

STOP_S = 1.5
READY_S = 60.0
RESTART_S = 0.5
RESTART_MAX_S = 30.0
STEADY_S = 60.0


def _forward(args, names: list[str]) -> list[str]:
    out = []
    for name in names:
        value = getattr(args, name)
        flag = "--" + name.replace("_", "-")
        if isinstance(value, bool):
            out += [flag] if value else []
        elif value is not None:
            out += [flag, str(value)]
    return out


def _wait_listening(endpoint: str, proc: subprocess.Popen, timeout: float) -> None:
    host, port = host_port(endpoint)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise UpError(f"the bridge exited with code {proc.returncode} before its router was up")
        with socket.socket() as s:
            if s.connect_ex((host, port)) == 0:
                return
        time.sleep(0.05)
    raise UpError(f"the bridge's router on {endpoint} was not up after {timeout:.0f} s")


def loopback(host: str) -> bool:
    """Whether the GUI's --host is this machine alone: 127.0.0.0/8, ::1 or localhost."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:  # a DNS name: it may resolve anywhere
        return False


def _netloc(host: str, port: int) -> str:
    """host:port, an IPv6 address in brackets."""
    return f"[{host.strip('[]')}]:{port}" if ":" in host else f"{host}:{port}"


def login_line(host: str, port: int) -> str:
    """What `up` prints at its start for logging in: a fresh one-time link for the first supervisor
    on loopback; beyond it, no link (none is even made) and the supported way instead."""
    if not loopback(host):
        return (
            f"glovebox up: the GUI is on {host}, beyond loopback: no login link is printed (it would cross the "
            "network in clear HTTP). Serve it through a TLS proxy and make links with "
            "`glovebox users login NAME --url https://…` (README, Logins)"
        )
    from app.users import first_supervisor

    url = first_supervisor(home(), f"http://{_netloc(host, port)}")
    if url is None:
        return "glovebox up: no supervisor to log in as; add one: glovebox users add NAME --role supervisor"
    return (
        f"glovebox: log in at {url}\n"
        "glovebox up: a one-time link, new at every start; more users: glovebox users add NAME --role supervisor|observer"
    )


def stop_all(procs: dict[str, subprocess.Popen]) -> None:
    for p in procs.values():
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
    deadline = time.monotonic() + STOP_S
    for p in procs.values():
        try:
            p.wait(max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def up(args) -> int:
    router = args.router or (INSECURE_ROUTER if args.insecure else ROUTER)
    check_free(router)
    check_free(f"tcp/{_netloc(args.host, args.port)}")
    if not args.insecure:
        check_free(args.relay)
    if not args.insecure:
        pki.ensure()  # here, once: the children then find their credentials made
    solver = _forward(args, ["scene", "solver", "balance", "no_torque_limits"])
    base = [sys.executable, "-m", "glovebox.cli"]
    secure = _forward(args, ["insecure"])
    bridge = [*base, "bridge", "--scene", args.scene, "--prefix", args.prefix, "--listen", router, *secure]
    bridge_flags = [
        "state_rate",
        "watchdog_ms",
        "ride_through_ms",
        "path_tolerance",
        "backend",
        "bar_mass",
        "q_noise",
        "force_noise",
        "seed",
    ]
    bridge_flags += ["fail_after", "stats", "viewer", "lockstep", "push", "push_at", "port_friction"]
    bridge += _forward(args, [*bridge_flags, "let_cpus_sleep"])
    planner = [*base, "planner", *solver, "--prefix", args.prefix, "--connect", router, *secure]
    planner += _forward(args, ["rate", "segment_time", "let_cpus_sleep"])
    app = [*base, "app", "--scene", args.scene, "--prefix", args.prefix, "--connect", router, *secure]
    app += ["--host", args.host, "--port", str(args.port), *_forward(args, ["draw_every_pose"])]

    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    procs: dict[str, subprocess.Popen] = {}
    children: list[Child] = []
    try:
        procs["bridge"] = subprocess.Popen(bridge)
        _wait_listening(router, procs["bridge"], READY_S)
        if not args.insecure:  # plain tcp has no roles: there, an observer is any client of the router
            relay = [*base, "relay", "--prefix", args.prefix, "--listen", args.relay, "--connect", router]
            children.append(Child("relay", relay))
        if not args.no_record:  # before the others, so it misses nothing they say
            record = [*base, "record", "--prefix", args.prefix, "--connect", router, "--out", args.recordings, *secure]
            children.append(Child("recorder", [*record, "--scene", args.scene]))
        children += [Child("planner", planner), Child("app", app)]
        for child in children:
            procs[child.name] = child.start()

        relayed = "" if args.insecure else f", observers' relay on {args.relay}"
        print(f"glovebox up: bridge (router {router}), planner and app running{relayed}; prefix {args.prefix}", flush=True)
        print(login_line(args.host, args.port), flush=True)
        print("glovebox up: Ctrl-C stops everything", flush=True)
        while not stop.wait(0.1):
            if procs["bridge"].poll() is not None:
                print(f"glovebox up: the bridge exited with code {procs['bridge'].returncode}; stopping", file=sys.stderr)
                return 1
            for child in children:
                if child.tend():
                    procs[child.name] = child.proc
        return 0
    finally:
        stop_all(procs)


class Child:
    """A process `up` keeps running: started again with a growing backoff when it dies."""

    def __init__(self, name: str, cmd: list[str]):
        self.name, self.cmd = name, cmd
        self.proc: subprocess.Popen | None = None
        self.started = self.due = 0.0
        self.backoff = RESTART_S

    def start(self) -> subprocess.Popen:
        self.proc, self.started = subprocess.Popen(self.cmd), time.monotonic()
        return self.proc

    def tend(self) -> bool:
        """Restart the process when it is dead and its backoff is over; True when it was restarted."""
        now = time.monotonic()
        if self.proc.poll() is None:
            if now - self.started >= STEADY_S:
                self.backoff = RESTART_S
            return False
        if self.due == 0.0:
            self.due = now + self.backoff
            print(
                f"glovebox up: {self.name} exited with code {self.proc.returncode}; starting it again in {self.backoff:.1f} s",
                file=sys.stderr,
                flush=True,
            )
            return False
        if now < self.due:
            return False
        self.due, self.backoff = 0.0, min(2 * self.backoff, RESTART_MAX_S)
        self.start()
        print(f"glovebox up: {self.name} started again (pid {self.proc.pid})", file=sys.stderr, flush=True)
        return True
