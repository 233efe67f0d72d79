"""Logins in the GUI, against the real app: bridge, planner and app processes, real HTTP requests,
real websocket handshakes, and a real headless Chromium.

- Without a login, the page and its websocket are refused (403).
- A websocket from another site's page is refused (403), even with a valid login.
- In Chromium: the login URL opens the GUI; an observer's Take control and Approve are refused
  by the server, saying why, and nothing goes out; the supervisor's approval goes out under
  their name; another supervisor's override is confirmed, and recorded on `status`.
"""

import http.client
import time
from urllib.parse import urlsplit

import numpy as np
import pytest
import viser
import websockets.exceptions
import websockets.sync.client

from app.gui import GIZMO_SCALE
from app.users import COOKIE, Users, login_url
from glovebox.harness import FLAGS, VIEW, NoBrowser, Stack, drag, free_port, log_in, new_login, pixel, wait_for
from glovebox.harness import chromium as find_chromium
from wire import schema

SUBPROTOCOL = f"viser-v{viser.__version__}"


@pytest.fixture(scope="module")
def app(tmp_path_factory):
    """A stack with the app on its own port, and every Approval the bridge publishes."""
    port = free_port()
    stack = Stack(tmp_path_factory.mktemp("login"), app_port=port)
    approvals: list[schema.Approval] = []

    def on_approval(sample) -> None:
        approvals.append(schema.decode(schema.Approval, sample.payload.to_bytes()))

    stack.owned.enter_context(stack.session.declare_subscriber(stack.keys.approved, on_approval))
    try:
        yield stack, port, approvals
    finally:
        stack.close()


def _get(port: int, path: str, headers: dict | None = None) -> tuple[int, dict, bytes]:
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    try:
        conn.request("GET", path, headers=headers or {})
        resp = conn.getresponse()
        return resp.status, dict(resp.getheaders()), resp.read()
    finally:
        conn.close()


def _cookie(stack: Stack, port: int, name: str, role: str) -> str:
    """A session cookie for a new user, through the app's own /login."""
    url = urlsplit(login_url(f"http://127.0.0.1:{port}", Users(stack.home).add(name, role)))
    status, headers, body = _get(port, f"{url.path}?{url.query}")
    assert status == 303, body
    return headers["Set-Cookie"].split(";")[0].removeprefix(f"{COOKIE}=")


def _ws_status(port: int, origin: str | None, cookie: str | None) -> int:
    """The HTTP status of a websocket handshake with the app (101 when it opens)."""
    headers = {"Cookie": f"{COOKIE}={cookie}"} if cookie else {}
    try:
        with websockets.sync.client.connect(
            f"ws://127.0.0.1:{port}", origin=origin, additional_headers=headers, subprotocols=[SUBPROTOCOL], open_timeout=10
        ):
            return 101
    except websockets.exceptions.InvalidStatus as exc:
        return exc.response.status_code


def test_without_a_login_the_page_and_its_websocket_are_refused(app):
    stack, port, _ = app
    status, _, body = _get(port, "/")
    assert status == 403 and b"Not logged in" in body
    assert _ws_status(port, f"http://127.0.0.1:{port}", None) == 403
    cookie = _cookie(stack, port, "carol", "observer")
    assert _get(port, "/", {"Cookie": f"{COOKIE}={cookie}"})[0] == 200  # the same request, logged in


def test_a_cross_origin_websocket_is_refused_even_with_a_login(app):
    stack, port, _ = app
    cookie = _cookie(stack, port, "dave", "supervisor")
    assert _ws_status(port, "http://evil.example", cookie) == 403
    assert _ws_status(port, f"http://127.0.0.1:{port}", cookie) == 101  # the page's own origin opens


def chromium() -> str:
    try:
        return find_chromium()
    except NoBrowser as exc:
        pytest.fail(str(exc))


def test_in_chromium_an_observer_is_refused_and_the_supervisors_approval_is_theirs(app, world):
    from playwright.sync_api import sync_playwright

    stack, port, approvals = app
    urls = {name: new_login(stack.home, port, name, role) for name, role in (("alice", "supervisor"), ("olive", "observer"))}
    urls["bob"] = new_login(stack.home, port, "bob", "supervisor")
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium(), headless=True, args=FLAGS)
        try:
            _flow(browser, stack, urls, approvals, world)
        finally:
            browser.close()


def _page(browser, url: str):
    """A browser of its own (its own cookies), logged in with url, the GUI loaded."""
    page = browser.new_context(viewport=VIEW).new_page()
    log_in(page, url)
    page.get_by_text("planner alive · bridge alive").wait_for(timeout=30_000)
    return page


def _flow(browser, stack: Stack, urls: dict, approvals: list, world) -> None:
    scene = world.scene
    # the supervisor's login opens the GUI, and gives her browser control (nobody held it)
    alice = _page(browser, urls["alice"])
    alice.get_by_text("Control: alice (browser").wait_for(timeout=10_000)
    olive = _page(browser, urls["olive"])
    olive.get_by_text("observer: you see everything, and command only Abort and E-STOP").wait_for(timeout=10_000)

    # the observer's Take control: refused by the server, the reason shown to her
    olive.get_by_role("button", name="Take control", exact=True).click()
    olive.get_by_text("olive is an observer: observers command nothing but Abort and E-STOP").wait_for(timeout=10_000)
    assert "Control: alice (browser" in olive.inner_text("body")

    # a preview of alice's drag: Approve is enabled (for the holder), in every browser
    time.sleep(1.5)  # alice's client has sent its camera, and drawn
    z, off = world.work_height, GIZMO_SCALE / 4
    start = np.array([*scene.object_start, z])
    n = len(stack.plans)
    drag(alice, pixel(start + [off, off, 0.0], world), pixel(start + [off, off + 0.30, 0.0], world))
    wait_for(lambda: len(stack.plans) > n and stack.plans[-1].feasible, 30, "the preview of alice's drag")
    approve = olive.get_by_role("button", name="Approve")
    wait_for(approve.is_enabled, 10, "Approve to be enabled in the observer's page")

    # the observer's Approve: refused by the server, the reason shown, nothing on the wire
    approve.click()
    olive.get_by_text("Not approved").wait_for(timeout=10_000)
    time.sleep(1.0)
    assert approvals == [] and stack.state.mode == "IDLE"

    # the supervisor's Approve: the Approval is hers, by name
    mark = stack.mark()
    alice.get_by_role("button", name="Approve").click()
    wait_for(lambda: approvals, 10, "the bridge's Approval")
    assert approvals[-1].accepted and approvals[-1].who == "alice", approvals[-1]
    stack.wait_mode("EXECUTING", since=mark)
    olive.context.close()

    # another supervisor takes control without alice's release: confirmed, and recorded naming both
    bob = _page(browser, urls["bob"])
    bob.get_by_role("button", name="Take control", exact=True).click()
    bob.get_by_role("button", name="Override: take control from alice").click()

    def overrides() -> list[str]:
        return [s.text for s in stack.statuses if s.process == "app" and s.text.startswith("override:")]

    wait_for(overrides, 10, "the override on `status`")
    assert overrides()[-1].startswith("override: bob took control from alice"), overrides()
    bob.get_by_text("Control: bob (browser").wait_for(timeout=10_000)
    alice.get_by_text("bob took control from you").wait_for(timeout=10_000)
