"""End to end in a real headless Chromium against `glovebox up`.

Load the page, drag the target gizmo with the mouse, see the preview, approve, see
the execution move the FZMP overlay, abort, and see the bridge hold. Screenshots go
to $GLOVEBOX_ARTIFACTS (default out/test-artifacts/).
"""

import os
import re
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import numpy as np
import pytest

from app.gui import GIZMO_SCALE
from glovebox.harness import FLAGS, REPO, TEST_WATCHDOG_MS, VIEW, NoBrowser, drag, free_port, goto, pixel, try_open, wait_for
from glovebox.harness import chromium as find_chromium
from wire import schema
from wire.keys import Keys

ARTIFACTS = Path(os.environ.get("GLOVEBOX_ARTIFACTS", REPO / "out" / "test-artifacts"))


def chromium() -> str:
    """Debian's chromium; a clear failure, never a skip, without one."""
    try:
        return find_chromium()
    except NoBrowser as exc:
        pytest.fail(str(exc))


def _fzmp(text: str) -> float:
    m = re.search(r"FZMP (\d+\.\d+) m from the centre", text)
    return float(m.group(1)) if m else float("nan")


@pytest.fixture
def up(tmp_path):
    router, port, prefix = f"tcp/127.0.0.1:{free_port()}", free_port(), f"test/{uuid.uuid4().hex[:8]}"
    log = open(tmp_path / "up.log", "w")
    cmd = [sys.executable, "-m", "glovebox.cli", "up", "--router", router, "--port", str(port), "--prefix", prefix]
    cmd += ["--recordings", str(tmp_path), "--watchdog-ms", str(TEST_WATCHDOG_MS)]
    proc = subprocess.Popen([*cmd, "--segment-time", "3.0"], cwd=REPO, stdout=log, stderr=subprocess.STDOUT)
    try:
        yield router, port, prefix, tmp_path / "up.log"
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(10)
        log.close()


def test_drag_preview_approve_execute_abort_in_chromium(up, robot, scene):
    from playwright.sync_api import sync_playwright

    router, port, prefix, log = up
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    keys = Keys(prefix)
    states, plans = [], []
    session = wait_for(lambda: try_open(router), 60, "glovebox up's router")
    try:
        session.declare_subscriber(keys.state, lambda s: states.append(schema.decode(schema.State, s.payload.to_bytes())))
        session.declare_subscriber(keys.plan, lambda s: plans.append(schema.decode(schema.Plan, s.payload.to_bytes())))
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=chromium(), headless=True, args=FLAGS)
            page = browser.new_page(viewport=VIEW)
            try:
                _flow(page, port, log, robot, scene, states, plans)
            except Exception:
                page.screenshot(path=ARTIFACTS / "failed.png")
                raise
            finally:
                browser.close()
    finally:
        session.close()


def _flow(page, port, log, robot, scene, states, plans) -> None:
    """The supervisor's steps 1-6, each checked in the page and on the wire."""
    url = f"http://127.0.0.1:{port}"
    wait_for(lambda: goto(page, url), 60, f"the GUI at {url}\n{log.read_text()}")
    # 1. the page loads, with both processes alive
    page.get_by_text("planner alive · bridge alive").wait_for(timeout=30_000)
    page.get_by_text("IDLE", exact=True).wait_for(timeout=10_000)
    time.sleep(1.5)  # the client sends its camera, and two frames are drawn
    page.screenshot(path=ARTIFACTS / "1-loaded.png")
    before = _fzmp(page.inner_text("body"))

    # 2. drag the gizmo's plane handle 30 cm forward with the mouse
    z, off = robot.arm_height, GIZMO_SCALE / 4
    start = np.array([*scene.object_start, z])
    target = start + [0.0, 0.30, 0.0]
    a, b = pixel(start + [off, off, 0.0]), pixel(target + [off, off, 0.0])
    drag(page, a, b)

    # 3. a preview is shown, for a goal where the mouse left the gizmo
    wait_for(lambda: plans, 30, "the planner's preview of the dragged goal")
    page.get_by_text(re.compile(r"Plan \S+: feasible")).wait_for(timeout=10_000)
    last = schema.unpack(plans[-1].waypoints[-1].object_desired, 2)
    assert np.linalg.norm(last - target[:2]) < 0.03, last
    page.screenshot(path=ARTIFACTS / "2-preview.png")

    # 4. Approve
    approve = page.get_by_role("button", name="Approve")
    wait_for(lambda: approve.is_enabled(), 10, "Approve to be enabled")
    approve.click()

    # 5. execution, and the FZMP overlay moves forward with the bar
    page.get_by_text("EXECUTING", exact=True).wait_for(timeout=10_000)
    wait_for(lambda: _fzmp(page.inner_text("body")) > before + 0.01, 10, "the FZMP to move")
    assert any(s.mode == "EXECUTING" for s in states)
    page.screenshot(path=ARTIFACTS / "3-executing.png")

    # 6. Abort mid-motion: the bridge holds, latched
    assert states[-1].mode == "EXECUTING"
    page.get_by_role("button", name="Abort").click()
    page.get_by_text("ABORTED", exact=True).wait_for(timeout=5_000)
    wait_for(lambda: states[-1].mode == "ABORTED", 5, "the bridge to hold")
    assert "aborted by app:" in states[-1].fault
    assert states[-1].phase < len(plans[-1].waypoints)  # it stopped short of the last waypoint
    page.screenshot(path=ARTIFACTS / "4-aborted.png")
