"""`glovebox up`: the processes start, a busy port is an error, and SIGTERM leaves nothing running."""

import os
import signal
import socket
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest

from glovebox.harness import FLAGS, REPO, VIEW, NoBrowser, Stack, free_port, log_in, try_open, up_login, wait_for
from glovebox.harness import chromium as find_chromium
from wire.keys import Keys


def _running(prefix: str) -> list[int]:
    pids = []
    for d in Path("/proc").iterdir():
        try:
            if d.name.isdigit() and prefix.encode() in (d / "cmdline").read_bytes():
                pids.append(int(d.name))
        except OSError:
            pass
    return pids


def _up(home: Path, *args):
    """`glovebox up` with its own $GLOVEBOX_HOME (credentials, users): never the tester's."""
    home.mkdir(mode=0o700, exist_ok=True)
    cmd = [sys.executable, "-m", "glovebox.cli", "up", *args]
    env = dict(os.environ, GLOVEBOX_HOME=str(home))
    return subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)


def test_up_starts_everything_and_sigterm_stops_it_within_2_s(tmp_path):
    port, prefix = free_port(), f"test/{uuid.uuid4().hex[:8]}"
    router, home = f"tls/127.0.0.1:{port}", tmp_path / "home"
    proc = _up(home, "--router", router, "--port", str(free_port()), "--prefix", prefix, "--recordings", str(tmp_path))
    alive = {}
    try:
        session = wait_for(lambda: try_open(router, home=home), 60, "the router of glovebox up")
        with session:
            sub = session.liveliness().declare_subscriber(
                Keys(prefix).alive_all, lambda s: alive.update({str(s.key_expr).rsplit("/", 1)[-1]: True}), history=True
            )
            wait_for(lambda: alive.get("planner") and alive.get("bridge"), 60, "planner and bridge liveliness")
            sub.undeclare()
        assert len(_running(prefix)) == 6  # up, bridge, relay, recorder, planner, app
        t0 = time.monotonic()
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=5)
        wait_for(lambda: not _running(prefix), 2.0 - (time.monotonic() - t0), "every child to exit")
        assert time.monotonic() - t0 <= 2.0
        assert "http://127.0.0.1:" in out
    finally:
        if proc.poll() is None:
            proc.kill()
        for pid in _running(prefix):
            os.kill(pid, signal.SIGKILL)


def test_a_busy_port_is_a_clear_error_not_a_silent_move(tmp_path):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        busy = s.getsockname()[1]
        cases = [
            (["--router", f"tls/127.0.0.1:{busy}"], f"tls/127.0.0.1:{busy}"),
            (["--router", f"tls/127.0.0.1:{free_port()}", "--port", str(busy)], f"tcp/127.0.0.1:{busy}"),
        ]
        for args, endpoint in cases:
            proc = _up(tmp_path / "home", *args)
            out, err = proc.communicate(timeout=30)
            assert proc.returncode == 2
            assert f"cannot listen on {endpoint}" in err and "Address already in use" in err


def test_ctrl_c_then_up_again_at_once_comes_up(tmp_path):
    """The router's closed connections linger in TIME_WAIT for a minute; only a live listener is a busy port."""
    port, prefix = free_port(), f"test/{uuid.uuid4().hex[:8]}"
    router, gui, home = f"tls/127.0.0.1:{port}", free_port(), tmp_path / "home"
    args = ("--router", router, "--port", str(gui), "--prefix", prefix, "--recordings", str(tmp_path))
    for attempt in range(2):
        proc = _up(home, *args)
        try:
            t0 = time.monotonic()
            session = wait_for(lambda: try_open(router, home=home), 30, f"the router of glovebox up, start {attempt + 1}")
            alive: dict[str, bool] = {}
            seen = alive.update
            with (
                session,
                session.liveliness().declare_subscriber(
                    Keys(prefix).alive_all, lambda s, seen=seen: seen({str(s.key_expr).rsplit("/", 1)[-1]: True}), history=True
                ),
            ):
                up_in = 30 - (time.monotonic() - t0)
                wait_for(lambda alive=alive: alive.get("planner") and alive.get("app"), up_in, "everything up")
            proc.send_signal(signal.SIGINT)
            out, err = proc.communicate(timeout=10)
            assert proc.returncode == 0, err
        finally:
            if proc.poll() is None:
                proc.kill()
    assert "Address already in use" not in err


@pytest.fixture
def chromium() -> str:
    try:
        return find_chromium()
    except NoBrowser as exc:
        pytest.fail(str(exc))


def test_a_second_up_prints_a_fresh_login_link_that_logs_chromium_in(tmp_path, chromium):
    """Issue 24: the first run makes the supervisor and prints its link; the next start, in the same
    $GLOVEBOX_HOME, prints a new one (the first unused), and Chromium logs in with it."""
    from playwright.sync_api import sync_playwright

    first = Stack(tmp_path, up=())
    try:
        link1 = up_login(first.logs["up"])
    finally:
        first.close()
    second = Stack(tmp_path, up=())  # the same home: the users of the first run
    try:
        link2 = up_login(second.logs["up"])
        assert link2 != link1
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=chromium, headless=True, args=FLAGS)
            try:
                page = browser.new_page(viewport=VIEW)
                log_in(page, link2)
                page.get_by_text("You: supervisor, supervisor.").wait_for(timeout=30_000)
                page.get_by_text("Control: supervisor (browser").wait_for(timeout=10_000)
            finally:
                browser.close()
    finally:
        second.close()
