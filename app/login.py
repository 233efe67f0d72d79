"""The login in front of viser: every HTTP request to the GUI's port passes the Gate first.

The API:

    gate = Gate(Users(home))
    server = serve(host, port, gate)   # a viser server on exactly host:port, behind the gate
    gate.person(client_id) -> User | None
        # who a connected browser is logged in as now: None once its session expired or its user was removed

What the gate does with each request (the page, its assets, the websocket's handshake):
- `GET /login?token=T` (users.LOGIN_PATH): a valid one-time token is used up for a session:
  303 to `/`, setting the cookie `glovebox_session` (HttpOnly, SameSite=Strict, Path=/,
  Max-Age of the session, 12 h; Secure too behind a TLS proxy that says
  `X-Forwarded-Proto: https`). Any other token: 403, saying why.
- A websocket handshake whose Origin is not the page's own (its scheme://host:port naming
  what the Host header names) is refused with 403, logged in or not: a page of another site,
  open in the supervisor's browser, must not drive the GUI (cross-site websocket hijacking).
- Anything else without a live session cookie: 403.
- The rest goes on: to viser's own HTTP server (the page, its assets), or to the websocket.

How it is put in front of viser. viser 1.1.1 (pinned in pyproject.toml) serves HTTP and its
websocket on one port through `websockets.asyncio.server.serve(..., process_request=
viser_http_server)` (viser/infra/_infra.py), called on viser's own thread while
`viser.ViserServer()` waits for it, and it gives no way in. So `serve()` replaces that
module attribute, once for the process, by `_serve`: while a gated server is being made
(one at a time), `_serve` puts the gate in front of the process_request viser passes; at
any other time it passes everything through unchanged (a replay's server, a test's). A
server whose making did not go through `_serve` is stopped and refused (AppError): a
viser that stops calling it this way fails loudly, it does not serve the GUI open.
tests/app/test_login.py checks this with real requests.

A connected browser's user: the gate remembers each accepted websocket connection's cookie;
viser 1.1.1 keeps its connections by client id in `WebsockServer._live_connections`
(private, hence the pin), so a client id leads to its cookie, checked again at every look-up.
"""

from __future__ import annotations

import asyncio
import http
import threading
import weakref
from collections.abc import Awaitable, Callable
from urllib.parse import parse_qs, urlsplit

import viser
import websockets.asyncio.server
from websockets.datastructures import Headers
from websockets.http11 import Request, Response

from app.errors import AppError, LoginError, UserError
from app.users import COOKIE, LOGIN_PATH, User, Users
from wire.errors import SessionError
from wire.log import Log
from wire.session import check_free

#: viser's own HTTP server, as it gives it to websockets: a response, or None for a websocket
ProcessRequest = Callable[[websockets.asyncio.server.ServerConnection, Request], Response | None]

NOT_LOGGED_IN = (
    "Not logged in: open the login link you were given (http://HOST:PORT/login?token=...), once; "
    "`glovebox up` prints the first supervisor's, `glovebox users add NAME --role supervisor|observer` makes others."
)


def same_origin(origin: str | None, host: str | None) -> bool:
    """Whether a websocket's Origin is the page's own: http(s)://H:P where the Host header says H:P
    (the scheme's default port when either leaves it out)."""
    if not origin or not host:
        return False
    o, h = urlsplit(origin), urlsplit(f"//{host}")
    if o.scheme not in ("http", "https") or not o.hostname or not h.hostname or o.path or o.query or o.username:
        return False
    default = 443 if o.scheme == "https" else 80
    try:
        return o.hostname == h.hostname and (o.port or default) == (h.port or default)
    except ValueError:  # a port that is not a number
        return False


def header(request: Request, name: str) -> str | None:
    """A header's one value; None when it is absent or given more than once (which is it?)."""
    values = request.headers.get_all(name)
    return values[0] if len(values) == 1 else None


def cookies(request: Request, name: str = COOKIE) -> list[str]:
    """Every value the request's Cookie headers give `name` (a browser may send several)."""
    out = []
    for line in request.headers.get_all("Cookie"):
        for part in line.split(";"):
            key, eq, value = part.strip().partition("=")
            if eq and key == name:
                out.append(value.strip())
    return out


class Gate:
    """The checks in front of viser's port, and who each connected browser is."""

    def __init__(self, users: Users, log: Callable[[str], None] | None = None):
        self.users = users
        self.log = log or Log("app")
        self.server: viser.ViserServer | None = None  # set by serve()
        self.fronted = False  # set when _serve put the gate in front of viser's requests
        # the cookie each accepted websocket came with; weak, so a closed connection leaves nothing
        self._cookies: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()

    # -- who is connected --------------------------------------------------------------
    def person(self, client_id: int | str) -> User | None:
        """The user a connected browser is logged in as, checked now; None without a live session."""
        if self.server is None or not str(client_id).isdecimal():  # "" is the GUI's "no browser"
            return None
        conn = self.server._websock_server._live_connections.get(int(client_id))  # private: viser 1.1.1, pinned
        cookie = self._cookies.get(conn) if conn is not None else None
        if cookie is None:
            return None
        try:
            login = self.users.session(cookie)
        except UserError as exc:  # a damaged users file: nobody is logged in until it is fixed
            self.log(f"login: {exc}")
            return None
        return None if login is None else login.user

    # -- the checks ------------------------------------------------------------------
    def front(self, viser_http: ProcessRequest | None) -> Callable[..., Awaitable[Response | None]]:
        """viser's process_request, behind the gate."""

        async def process_request(connection: websockets.asyncio.server.ServerConnection, request: Request) -> Response | None:
            return await self.check(connection, request, viser_http)

        return process_request

    async def check(self, connection, request: Request, viser_http: ProcessRequest | None) -> Response | None:
        """The response to send instead of going on (403, the login's redirect), or what viser answers."""
        path, _, query = request.path.partition("?")
        websocket = (header(request, "Upgrade") or "").lower() == "websocket"
        if path == LOGIN_PATH and not websocket:
            return await self._login(connection, request, query)
        origin, host = header(request, "Origin"), header(request, "Host")
        if websocket and not same_origin(origin, host):
            self.log(f"refused a websocket from Origin {origin!r} (the page is at {host!r})")
            # the sender's words stay in the log: the body echoes nothing a page of another site wrote
            return connection.respond(http.HTTPStatus.FORBIDDEN, "Refused: this websocket is not from the GUI's own page.\n")
        cookie = self._live_cookie(request)
        if cookie is None:
            return connection.respond(http.HTTPStatus.FORBIDDEN, NOT_LOGGED_IN + "\n")
        if websocket:
            self._cookies[connection] = cookie
            return None
        return None if viser_http is None else viser_http(connection, request)

    def _live_cookie(self, request: Request) -> str | None:
        for value in cookies(request):
            try:
                if self.users.session(value) is not None:
                    return value
            except UserError as exc:
                self.log(f"login: {exc}")
                return None
        return None

    async def _login(self, connection, request: Request, query: str) -> Response:
        tokens = parse_qs(query).get("token", [])
        if len(tokens) != 1:
            return connection.respond(http.HTTPStatus.FORBIDDEN, "This login link has no token: copy the whole link.\n")
        try:
            # scrypt takes ~50 ms: off viser's loop, which serves every browser
            cookie, login = await asyncio.get_running_loop().run_in_executor(None, self.users.redeem, tokens[0])
        except LoginError as exc:
            if self._live_cookie(request) is not None:  # a used link opened again, logged in already: no harm
                return _redirect(None, 0, secure=False)
            self.log(f"refused a login: {exc}")
            return connection.respond(http.HTTPStatus.FORBIDDEN, f"{exc}.\n")
        except UserError as exc:
            self.log(f"login: {exc}")
            return connection.respond(http.HTTPStatus.FORBIDDEN, f"Cannot log in: {exc}\n")
        self.log(f"{login.user.name} ({login.user.role}) logged in")
        max_age = max(0, (login.expires_ns - self.users.clock()) // 10**9)
        return _redirect(cookie, max_age, secure=(header(request, "X-Forwarded-Proto") or "").lower() == "https")


def _redirect(cookie: str | None, max_age: int, secure: bool) -> Response:
    """303 to the GUI, setting the session cookie (when given); nothing in it for a cache or a referrer."""
    headers = Headers()
    headers["Location"] = "/"
    headers["Content-Length"] = "0"
    headers["Cache-Control"] = "no-store"
    headers["Referrer-Policy"] = "no-referrer"  # the token is in this URL
    if cookie is not None:
        attributes = f"Path=/; Max-Age={max_age}; HttpOnly; SameSite=Strict" + ("; Secure" if secure else "")
        headers["Set-Cookie"] = f"{COOKIE}={cookie}; {attributes}"
    return Response(http.HTTPStatus.SEE_OTHER.value, "See Other", headers, b"")


# -- putting the gate in front of viser ------------------------------------------------
_making = threading.Lock()  # one gated server made at a time: _pending is its gate
_pending: Gate | None = None
_original: Callable | None = None


def _serve(handler, *args, process_request=None, **kwargs):
    """websockets.asyncio.server.serve, with the pending gate (if any) in front of process_request.

    While a gated server is made, every call gets the gate: viser calls this again for the
    next port when one is busy, and that server must not be open either (serve() stops it)."""
    gate = _pending
    if gate is not None:
        process_request = gate.front(process_request)
        gate.fronted = True
    return _original(handler, *args, process_request=process_request, **kwargs)


def _install() -> None:
    global _original
    if _original is None:
        _original = websockets.asyncio.server.serve
        websockets.asyncio.server.serve = _serve


def serve(host: str, port: int, gate: Gate | None) -> viser.ViserServer:
    """A viser server on exactly host:port (0: any free port), every request through `gate`.

    viser would silently take the next free port when this one is busy; a busy port is an
    error here (SessionError), and a server the gate is not in front of is stopped (AppError).
    gate None: no login, for the replay, which commands nothing and has no bus."""
    global _pending
    check_free(f"tcp/{host}:{port}")
    if gate is None:
        return _exact(viser.ViserServer(host=host, port=port, verbose=False), host, port)
    with _making:
        _install()
        gate.fronted, _pending = False, gate
        try:
            server = viser.ViserServer(host=host, port=port, verbose=False)
        finally:
            _pending = None
    if not gate.fronted:
        server.stop()
        raise AppError(
            f"viser {viser.__version__} did not serve through websockets.asyncio.server.serve, so the login could not "
            "be put in front of it: the GUI is not served. Install the viser pinned in pyproject.toml"
        )
    gate.server = _exact(server, host, port)
    return server


def _exact(server: viser.ViserServer, host: str, port: int) -> viser.ViserServer:
    """The server, if it is on the port asked for; stopped and SessionError if viser moved it on."""
    if port and server.get_port() != port:
        server.stop()
        raise SessionError(f"cannot serve the GUI on {host}:{port}: the port is taken; choose another with --port")
    return server
