"""Late joiners get the present (issue 24): the reach map and the current preview reach an app
that starts after the planner put them, and an app `glovebox up` restarts; a browser that
connects to either sees them. Real processes, real Zenoh with the router's access control,
real Chromium; the map is seen in the page's own websocket frames (viser's `/reach/<verdict>` meshes).

Only the app may ask the planner for the present: the recorder's and an observer's queries
get no reply.
"""

import os
import re
import signal
import time

import pytest

from glovebox.harness import FLAGS, VIEW, NoBrowser, Stack, free_port, log_in, new_login, up_login, viser_metadata, wait_for
from glovebox.harness import chromium as find_chromium
from wire.session import open_session

#: s of wall time a restarted app has, from its liveliness token back on the bus, to put the map in the page
RESTART_MAP_S = 2.0
#: the page's websocket frame names the reach map's meshes by
REACH_MESH = b"/reach/"


@pytest.fixture(scope="module")
def chromium() -> str:
    try:
        return find_chromium()
    except NoBrowser as exc:
        pytest.fail(str(exc))


@pytest.fixture(scope="module")
def late(tmp_path_factory):
    """Bridge and planner; the planner's first map and a preview on the bus; only then the app."""
    stack = Stack(tmp_path_factory.mktemp("late"))
    try:
        wait_for(lambda: stack.maps, 60, "the planner's first reach map")
        plan = stack.goal(1, [0.0, 0.75])  # sent as the app's role, before any app runs
        assert plan.feasible, plan.reason
        started = time.monotonic_ns()
        port = free_port()
        stack.start("app", ["app", "--prefix", stack.prefix, "--connect", stack.router, "--port", str(port)])
        wait_for(lambda: stack.alive.get("app"), 60, "the app's liveliness token")
        yield stack, port, plan, started
    finally:
        stack.close()


def _page(browser, url: str, frames: list):
    """A page of its own, logged in, keeping (receipt, metadata) of every websocket frame it receives."""
    page = browser.new_context(viewport=VIEW).new_page()
    page.on(
        "websocket",
        lambda ws: ws.on(
            "framereceived", lambda f: isinstance(f, bytes) and frames.append((time.monotonic(), viser_metadata(f)))
        ),
    )
    log_in(page, url)
    page.get_by_text("planner alive · bridge alive").wait_for(timeout=30_000)
    return page


def _until(page, condition, timeout: float, what: str):
    """wait_for, inside Playwright: its sync API hands the page's events (the frames) over only
    during its own calls, so each poll waits in one, and a frame is stamped within ~10 ms of its arrival."""
    return wait_for(lambda: (page.wait_for_timeout(10), condition())[1], timeout, what)


def _shown(frames: list, since: float = 0.0) -> float | None:
    """When the page first received a reach-map mesh at or after `since` (monotonic s), or None."""
    return next((t for t, m in list(frames) if t >= since and REACH_MESH in m), None)


def test_an_app_started_after_the_planner_shows_its_map(late, chromium):
    from playwright.sync_api import sync_playwright

    stack, port, _, started = late
    received, first = stack.maps[0]
    assert len(stack.maps) == 1 and received < started  # map 1, put once, before the app ran: the app missed the put
    frames: list = []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, headless=True, args=FLAGS)
        try:
            page = _page(browser, new_login(stack.home, port, "alice"), frames)
            _until(page, lambda: _shown(frames), 10, "the reach map's meshes in the page")
        finally:
            browser.close()
    assert len(stack.maps) == 1 and stack.maps[0][1].map_id == first.map_id  # still map 1: no put came meanwhile


def test_an_app_started_after_the_preview_shows_it_and_may_approve_it(late, chromium):
    from playwright.sync_api import sync_playwright

    stack, port, plan, _ = late
    assert len([p for p in stack.plans if p.plan_id == plan.plan_id]) == 1  # put once, before the app ran
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, headless=True, args=FLAGS)
        try:
            page = _page(browser, new_login(stack.home, port, "bob"), [])
            shown = re.compile(rf"Plan {re.escape(plan.plan_id)}: feasible, reaches the target")
            page.get_by_text(shown).wait_for(timeout=10_000)
            approve = page.get_by_role("button", name="Approve")
            wait_for(approve.is_enabled, 10, "Approve to be enabled for the present's preview")
        finally:
            browser.close()


@pytest.mark.parametrize("role", ["app", "recorder", "observer"])
def test_only_the_app_gets_the_present(late, role):
    stack = late[0]
    with open_session(stack.endpoints(role)) as session:
        replies = {key: list(session.get(key, timeout=2.0)) for key in (stack.keys.reach, stack.keys.plan)}
    answered = {key: [r for r in rs if r.ok is not None] for key, rs in replies.items()}
    if role == "app":
        assert all(len(rs) == 1 for rs in answered.values()), replies
        assert answered[stack.keys.plan][0].ok.payload.to_bytes()  # the bytes the planner put
    else:
        assert not any(replies.values()), replies  # denied at the router: no reply at all


def test_an_app_restarted_by_up_shows_the_current_map_within_2_s(tmp_path, chromium):
    from playwright.sync_api import sync_playwright

    stack = Stack(tmp_path, up=())
    frames: list = []
    try:
        wait_for(lambda: stack.maps, 60, "the planner's first reach map")
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=chromium, headless=True, args=FLAGS)
            try:
                page = _page(browser, up_login(stack.logs["up"]), frames)
                _until(page, lambda: _shown(frames), 10, "the reach map in the page before the restart")
                pid = stack.pid("app")
                killed = time.monotonic()
                os.kill(pid, signal.SIGKILL)
                _until(page, lambda: not stack.alive.get("app"), 10, "the app's token to go")
                back = _until(page, lambda: stack.alive.get("app") and time.monotonic(), 60, "up to start the app again")
                shown = _until(page, lambda: _shown(frames, since=back), 10 + RESTART_MAP_S, "the map in the page again")
            finally:
                browser.close()
        print(f"app killed -> its token back {back - killed:.2f} s -> the map in the page {shown - killed:.2f} s")
        assert "app started again" in stack.log("up")
        assert len(stack.maps) == 1  # the map in the page is map 1, from the planner's answer: no put came meanwhile
        assert shown - back <= RESTART_MAP_S, f"the map reached the page {shown - back:.2f} s after the app was back"
    finally:
        stack.close()
