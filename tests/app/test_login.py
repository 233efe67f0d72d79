"""The login in front of a real viser server, by real HTTP requests and websocket handshakes.

Each test would fail if the gate stopped being called: a request without a login gets 403
here, and viser alone answers every request with 200 or opens every websocket.
"""

import http.client
import socket

import pytest
import viser
import websockets.asyncio.server
import websockets.exceptions
import websockets.sync.client

from app import login
from app.errors import AppError
from app.login import Gate, same_origin, serve
from app.users import COOKIE, SESSION_TTL_S, Role, User, Users, login_url
from glovebox.harness import wait_for
from wire.errors import SessionError

SUBPROTOCOL = f"viser-v{viser.__version__}"  # what viser's own page asks for


@pytest.fixture
def home(tmp_path):
    home = tmp_path / "home"
    home.mkdir(mode=0o700)
    return home


@pytest.fixture
def gated(home):
    """A gated viser server, its gate, and its base URL."""
    gate = Gate(Users(home), log=lambda _text: None)
    server = serve("127.0.0.1", 0, gate)
    try:
        yield server, gate, f"http://127.0.0.1:{server.get_port()}"
    finally:
        server.stop()


def _get(base: str, path: str, headers: dict | None = None) -> http.client.HTTPResponse:
    host, port = base.removeprefix("http://").split(":")
    conn = http.client.HTTPConnection(host, int(port), timeout=10)
    conn.request("GET", path, headers=headers or {})
    resp = conn.getresponse()
    resp.body = resp.read()
    conn.close()
    return resp


def _log_in(base: str, users: Users, name: str, role: str) -> str:
    """A session cookie for a new user, through the real /login."""
    url = login_url(base, users.add(name, role))
    resp = _get(base, url.removeprefix(base))
    assert resp.status == 303, resp.body
    return resp.getheader("Set-Cookie").split(";")[0].removeprefix(f"{COOKIE}=")


def _ws(base: str, cookie: str | None = None, origin: str | None = None):
    headers = {"Cookie": f"{COOKIE}={cookie}"} if cookie else {}
    return websockets.sync.client.connect(
        base.replace("http://", "ws://"),
        origin=origin,
        additional_headers=headers,
        subprotocols=[SUBPROTOCOL],
        open_timeout=10,
    )


def _refused(base: str, **kw) -> int:
    with pytest.raises(websockets.exceptions.InvalidStatus) as err:
        _ws(base, **kw).close()
    return err.value.response.status_code


def test_the_page_is_refused_without_a_login_and_served_with_one(gated):
    server, gate, base = gated
    for path in ("/", "/index.html", "/?fixedDpr=0.5", "/../index.html"):
        resp = _get(base, path)
        assert resp.status == 403 and b"Not logged in" in resp.body, (path, resp.status)
    cookie = _log_in(base, gate.users, "alice", "observer")
    resp = _get(base, "/", {"Cookie": f"other=1; {COOKIE}={cookie}"})
    assert resp.status == 200 and b"<html" in resp.body
    assert _get(base, "/", {"Cookie": f"{COOKIE}={cookie[:-1]}X"}).status == 403  # a forged cookie


def test_the_login_sets_a_strict_httponly_cookie_once(gated):
    server, gate, base = gated
    url = login_url(base, gate.users.add("alice", "supervisor"))
    resp = _get(base, url.removeprefix(base))
    assert resp.status == 303 and resp.getheader("Location") == "/"
    assert resp.getheader("Referrer-Policy") == "no-referrer" and resp.getheader("Cache-Control") == "no-store"
    name_value, *attributes = [a.strip() for a in resp.getheader("Set-Cookie").split(";")]
    assert name_value.startswith(f"{COOKIE}=")
    (max_age,) = [a for a in attributes if a.startswith("Max-Age=")]
    assert SESSION_TTL_S - 5 <= int(max_age.removeprefix("Max-Age=")) <= SESSION_TTL_S  # no later than the session's end
    assert set(attributes) - {max_age} == {"Path=/", "HttpOnly", "SameSite=Strict"}
    again = _get(base, url.removeprefix(base))
    assert again.status == 403 and b"used already" in again.body
    assert _get(base, "/login").status == 403
    # behind a TLS proxy the cookie is Secure too
    url = login_url(base, gate.users.new_token("alice"))
    resp = _get(base, url.removeprefix(base), {"X-Forwarded-Proto": "https"})
    assert "Secure" in [a.strip() for a in resp.getheader("Set-Cookie").split(";")]


def test_a_websocket_needs_a_login_and_the_pages_own_origin(gated):
    server, gate, base = gated
    cookie = _log_in(base, gate.users, "alice", "supervisor")
    assert _refused(base, origin=base) == 403  # no login
    assert _refused(base, cookie=cookie, origin="http://evil.example") == 403  # logged in, another site
    assert _refused(base, cookie=cookie, origin=base.replace("127.0.0.1", "localhost")) == 403
    assert _refused(base, cookie=cookie) == 403  # no Origin at all: not the page's
    with _ws(base, cookie=cookie, origin=base) as ws:
        assert ws.subprotocol == SUBPROTOCOL  # viser took it


def test_each_connection_is_its_users_until_the_session_ends(gated):
    server, gate, base = gated
    alice = _log_in(base, gate.users, "alice", "supervisor")
    olive = _log_in(base, gate.users, "olive", "observer")
    with _ws(base, cookie=alice, origin=base), _ws(base, cookie=olive, origin=base):
        live = server._websock_server._live_connections
        # the handshake's answer can reach us before viser's handler has registered the connection
        wait_for(lambda: sorted(live) == [0, 1], 10, "viser to register both connections")
        assert {gate.person(0), gate.person(1)} == {User("alice", Role.SUPERVISOR), User("olive", Role.OBSERVER)}
        gate.users.remove("olive")  # another process may do this: the file is read again
        assert [gate.person(i) for i in (0, 1)].count(None) == 1
    assert gate.person(5) is None and gate.person("") is None  # no such browser; nobody holding control


def test_a_viser_that_bypasses_the_hook_is_not_served(home, monkeypatch):
    gate = Gate(Users(home), log=lambda _text: None)
    serve("127.0.0.1", 0, gate).stop()  # installs the hook
    monkeypatch.setattr(websockets.asyncio.server, "serve", login._original)  # as if viser called websockets another way
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with pytest.raises(AppError, match="the GUI is not served"):
        serve("127.0.0.1", port, Gate(Users(home), log=lambda _text: None))
    with socket.socket() as s:
        s.bind(("127.0.0.1", port))  # nothing was left listening


def test_a_busy_port_is_an_error_not_a_move(home):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        with pytest.raises(SessionError, match=f"cannot listen on tcp/127.0.0.1:{port}"):
            serve("127.0.0.1", port, Gate(Users(home)))


@pytest.mark.parametrize(
    "origin, host, same",
    [
        ("http://127.0.0.1:8080", "127.0.0.1:8080", True),
        ("https://gui.example", "gui.example", True),
        ("https://gui.example", "gui.example:443", True),
        ("http://[::1]:8080", "[::1]:8080", True),
        ("http://127.0.0.1:8081", "127.0.0.1:8080", False),
        ("http://evil.example", "127.0.0.1:8080", False),
        ("null", "127.0.0.1:8080", False),
        ("http://127.0.0.1:8080/x", "127.0.0.1:8080", False),
        ("http://u@127.0.0.1:8080", "127.0.0.1:8080", False),
        ("http://127.0.0.1:x", "127.0.0.1:x", False),
        (None, "127.0.0.1:8080", False),
        ("http://127.0.0.1:8080", None, False),
    ],
)
def test_same_origin(origin, host, same):
    assert same_origin(origin, host) is same
