"""The GUI's users and their logins, kept in `$GLOVEBOX_HOME/users.json`.

The API (the command line and the app call these; nothing else):

    users = Users(home)                    # home: wire.home.home(), or a test's directory
    token = users.add(name, role)          # a new user, and its one-time login token
    token = users.new_token(name)          # another one-time token for a user (a lost or expired link)
    users.remove(name)                     # the user, with its tokens and its sessions
    users.list() -> list[User]             # by name
    cookie, login = users.redeem(token)    # the token, used up, for a session (LoginError when it is not valid)
    users.session(cookie) -> Login | None  # the live session a cookie value names
    login_url(base_url, token) -> str      # "http://127.0.0.1:8080/login?token=<token>"
    first_supervisor(home, base_url) -> str | None
        # a fresh one-time login URL for the first supervisor, at every `glovebox up`; on the first
        # run (no users yet) the user "supervisor" is made for it; None when no supervisor is left

Every error is a UserError or a LoginError (app.errors), its message saying what to fix.

Roles: a `supervisor` commands the robot while holding control; an `observer` sees
everything and commands nothing but Abort and E-STOP (app.supervisor holds the rules).
Names: 1 to 64 of `A-Z a-z 0-9 . _ - @`, the first a letter or a digit. ASCII only: a
name goes into the record of who approved a motion, where a Cyrillic "а" must not pass
for a Latin "a".

The secrets, and why they are kept as they are:
- A login token is `<id>.<secret>`: the id (16 hex digits) says which token it is, so a
  login attempt costs one scrypt; the secret is 32 random bytes (base64url). Kept: the
  id, a per-token salt and scrypt(secret, salt); never the secret. A token works once,
  within TOKEN_TTL_S of being made.
- A session (the value of the cookie `glovebox_session`) is `<id>.<secret>` likewise,
  kept as its SHA-256, with its user and its expiry (SESSION_TTL_S). SHA-256, not
  scrypt: it is checked on every request (the page, each asset, the websocket), and a
  slow hash protects guessable secrets, which 256 random bits are not.
- users.json is written whole, mode 0600, atomically (a 0600 temporary file, fsynced,
  renamed over it), under an exclusive lock on users.lock: `glovebox users add` and a
  running app may write it at once. Sessions live in it too, so a restarted app keeps
  its logins.
"""

from __future__ import annotations

import enum
import hashlib
import hmac
import os
import secrets
import time
from collections.abc import Callable, Iterator
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import quote, urlsplit

import msgspec

from app.errors import LoginError, UserError
from wire.home import locked, write_private
from wire.schema import MAX_NAME  # a user name travels as `who`

#: the files in $GLOVEBOX_HOME
FILE = "users.json"
LOCK = "users.lock"
VERSION = 1
#: where a login token is exchanged for a session
LOGIN_PATH = "/login"
#: the session cookie's name
COOKIE = "glovebox_session"
TOKEN_TTL_S = 24 * 3600
SESSION_TTL_S = 12 * 3600
#: a user's sessions beyond this many are ended, the oldest first: the file stays small
MAX_SESSIONS = 16
#: scrypt's cost: about 50 ms a token on this machine kind, within its 32 MiB default memory
SCRYPT_N, SCRYPT_R, SCRYPT_P = 2**14, 8, 1
#: the first supervisor's name, made by `glovebox up` on first run
FIRST = "supervisor"
NAME_CHARS = "._-@"
INVALID_LINK = (
    "this login link is not valid: it was used already (a link works once), it expired "
    f"(a link lasts {TOKEN_TTL_S // 3600} h), or its user was removed. Ask for a new link"
)


class Role(enum.StrEnum):
    """What a user may do in the GUI."""

    SUPERVISOR = "supervisor"  # commands the robot while holding control
    OBSERVER = "observer"  # sees everything; commands only Abort and E-STOP


@dataclass(frozen=True)
class User:
    name: str
    role: Role


@dataclass(frozen=True)
class Login:
    """A live session: who, and until when (wall clock, ns)."""

    user: User
    expires_ns: int


class _UserRecord(msgspec.Struct):
    role: Role
    created_ns: int


class _Secret(msgspec.Struct):
    """A token (scrypt digest, with its salt) or a session (SHA-256 digest, no salt), as kept."""

    user: str
    expires_ns: int
    digest: str  # hex
    salt: str = ""  # hex


class _File(msgspec.Struct):
    version: int = VERSION
    users: dict[str, _UserRecord] = {}
    tokens: dict[str, _Secret] = {}
    sessions: dict[str, _Secret] = {}


def check_name(name: str) -> str:
    """The name, if it is one a user may have; UserError naming what is wrong otherwise."""
    allowed = f"1 to {MAX_NAME} of A-Z a-z 0-9 {' '.join(NAME_CHARS)}, the first a letter or a digit"
    if not isinstance(name, str) or not 1 <= len(name) <= MAX_NAME:
        length = len(name) if isinstance(name, str) else type(name).__name__
        raise UserError(f"user name {name!r} ({length} characters): a name is {allowed}")
    for i, c in enumerate(name):
        if not (c.isascii() and (c.isalnum() or c in NAME_CHARS)):
            raise UserError(f"user name {name!r}: {c!r} at {i} is not allowed; a name is {allowed}")
    if not name[0].isalnum():
        raise UserError(f"user name {name!r} starts with {name[0]!r}: a name is {allowed}")
    return name


def check_role(role: str) -> Role:
    try:
        return Role(role)
    except ValueError:
        raise UserError(f"role {role!r}: choose {' or '.join(r.value for r in Role)}") from None


def _scrypt(secret: str, salt: bytes) -> str:
    return hashlib.scrypt(secret.encode(), salt=salt, n=SCRYPT_N, r=SCRYPT_R, p=SCRYPT_P, dklen=32).hex()


def _sha256(secret: str) -> str:
    return hashlib.sha256(secret.encode()).hexdigest()


def _split(value: str) -> tuple[str, str] | None:
    """(id, secret) of a token or a cookie value, or None for anything not of that form."""
    ident, dot, secret = value.partition(".")
    if not dot or len(ident) != 16 or not 32 <= len(secret) <= 64:
        return None
    if any(c not in "0123456789abcdef" for c in ident):
        return None
    return ident, secret


class Users:
    """The users file in `home`. Every change reads, changes and writes it under the lock;
    a lookup reads it again only when it changed (its inode, mtime and size)."""

    def __init__(self, home: Path, clock: Callable[[], int] = time.time_ns):
        self.home = Path(home)
        self.path = self.home / FILE
        self.clock = clock  # wall clock, ns: an expiry outlives the process
        self._cache: tuple[tuple[int, int, int], _File] | None = None

    # -- users ---------------------------------------------------------------------
    def add(self, name: str, role: Role | str) -> str:
        """A new user; its one-time login token. UserError when the name is bad or taken."""
        name, role = check_name(name), check_role(role)
        with self._change() as f:
            if name in f.users:
                raise UserError(
                    f"user {name!r} exists (a {f.users[name].role}): choose another name, or give {name} a new login link"
                )
            f.users[name] = _UserRecord(role=role, created_ns=self.clock())
            return self._issue(f, name)

    def new_token(self, name: str) -> str:
        """Another one-time login token for an existing user; the ones before stay valid until used or expired."""
        with self._change() as f:
            self._known(f, name)
            return self._issue(f, name)

    def remove(self, name: str) -> None:
        """The user, its login tokens and its sessions: its open browsers can command nothing more."""
        with self._change() as f:
            self._known(f, name)
            del f.users[name]
            f.tokens = {k: t for k, t in f.tokens.items() if t.user != name}
            f.sessions = {k: s for k, s in f.sessions.items() if s.user != name}

    def list(self) -> list[User]:
        f = self._read()
        return [User(name, rec.role) for name, rec in sorted(f.users.items())]

    def first_token(self) -> tuple[str, str] | None:
        """(name, a new one-time token) of the first supervisor: the earliest made, or FIRST, made now when
        there are no users at all; None when every user is an observer. Under the lock: two `glovebox up`
        started at once make one first user."""
        with self._change() as f:
            if not f.users:
                f.users[FIRST] = _UserRecord(role=Role.SUPERVISOR, created_ns=self.clock())
            supervisors = sorted((rec.created_ns, name) for name, rec in f.users.items() if rec.role is Role.SUPERVISOR)
            if not supervisors:
                return None
            name = supervisors[0][1]
            return name, self._issue(f, name)

    # -- logins ----------------------------------------------------------------------
    def redeem(self, token: str) -> tuple[str, Login]:
        """Use up a one-time token: the new session's cookie value and its Login. LoginError when
        the token is not valid (unknown, used, expired, of a removed user): the same words for
        each, so a guess learns nothing."""
        parts = _split(token) if isinstance(token, str) else None
        if parts is None:
            raise LoginError(f"{INVALID_LINK} (the token is not of a login link: was the link cut short?)")
        ident, secret = parts
        with self._change() as f:
            rec = f.tokens.get(ident)
            if rec is None or self.clock() >= rec.expires_ns or rec.user not in f.users:
                raise LoginError(INVALID_LINK)
            if not hmac.compare_digest(_scrypt(secret, bytes.fromhex(rec.salt)), rec.digest):
                raise LoginError(INVALID_LINK)
            del f.tokens[ident]  # once: from here it is used, whatever follows
            return self._open_session(f, rec.user)

    def session(self, cookie: str) -> Login | None:
        """The live session a cookie value names; None when it names none (unknown, expired, of a
        removed user, or not a session at all)."""
        parts = _split(cookie) if isinstance(cookie, str) else None
        if parts is None:
            return None
        ident, secret = parts
        f = self._read()
        rec = f.sessions.get(ident)
        if rec is None or self.clock() >= rec.expires_ns or rec.user not in f.users:
            return None
        if not hmac.compare_digest(_sha256(secret), rec.digest):
            return None
        return Login(User(rec.user, f.users[rec.user].role), rec.expires_ns)

    # -- inside --------------------------------------------------------------------
    @staticmethod
    def _known(f: _File, name: str) -> None:
        if name not in f.users:
            known = ", ".join(sorted(f.users)) or "none yet"
            raise UserError(f"no user {name!r} (users: {known}): add one first")

    def _issue(self, f: _File, name: str) -> str:
        ident, secret, salt = secrets.token_hex(8), secrets.token_urlsafe(32), os.urandom(16)
        expires = self.clock() + TOKEN_TTL_S * 10**9
        f.tokens[ident] = _Secret(user=name, expires_ns=expires, digest=_scrypt(secret, salt), salt=salt.hex())
        return f"{ident}.{secret}"

    def _open_session(self, f: _File, name: str) -> tuple[str, Login]:
        ident, secret = secrets.token_hex(8), secrets.token_urlsafe(32)
        expires = self.clock() + SESSION_TTL_S * 10**9
        f.sessions[ident] = _Secret(user=name, expires_ns=expires, digest=_sha256(secret))
        mine = sorted((s.expires_ns, k) for k, s in f.sessions.items() if s.user == name)
        for _, k in mine[:-MAX_SESSIONS]:
            del f.sessions[k]
        return f"{ident}.{secret}", Login(User(name, f.users[name].role), expires)

    def _prune(self, f: _File) -> None:
        """Forget what has expired: it could never be used again."""
        now = self.clock()
        f.tokens = {k: t for k, t in f.tokens.items() if t.expires_ns > now}
        f.sessions = {k: s for k, s in f.sessions.items() if s.expires_ns > now}

    def _read(self) -> _File:
        try:
            st = os.stat(self.path)
        except FileNotFoundError:
            return _File()
        except OSError as exc:
            raise UserError(f"{self.path}: {exc.strerror}; check $GLOVEBOX_HOME") from None
        mode = st.st_mode & 0o777
        if mode & 0o077:
            raise UserError(f"{self.path} is mode {mode:o}: others may read its digests; chmod 600 {self.path}")
        key = (st.st_ino, st.st_mtime_ns, st.st_size)
        if self._cache is not None and self._cache[0] == key:
            return self._cache[1]
        f = self._parse(self.path.read_bytes())
        self._cache = (key, f)
        return f

    def _parse(self, data: bytes) -> _File:
        try:
            f = msgspec.json.decode(data, type=_File)
        except msgspec.DecodeError as exc:
            raise UserError(
                f"{self.path} is not a users file ({exc}): restore it, or move it away to start again with no users"
            ) from None
        if f.version != VERSION:
            raise UserError(f"{self.path} is of version {f.version}; this glovebox reads {VERSION}: use the one that wrote it")
        return f

    @contextmanager
    def _change(self) -> Iterator[_File]:
        """The file, read under the lock, to change; written back when the block ends without an error."""
        with ExitStack() as held:
            try:
                held.enter_context(locked(self.home / LOCK))
            except OSError as exc:
                raise UserError(f"{self.home / LOCK}: {exc.strerror}; set $GLOVEBOX_HOME to a directory you own") from None
            try:
                f = self._parse(self.path.read_bytes())
            except FileNotFoundError:
                f = _File()
            yield f
            self._prune(f)
            try:
                write_private(self.path, msgspec.json.encode(f))
            except OSError as exc:
                raise UserError(f"cannot write {self.path}: {exc.strerror}") from None


def login_url(base_url: str, token: str) -> str:
    """The URL that logs a browser in with a one-time token: `<base_url>/login?token=<token>`."""
    u = urlsplit(base_url)
    if u.scheme not in ("http", "https") or not u.netloc:
        raise UserError(f"GUI address {base_url!r}: give it as http://HOST:PORT (or https:// behind a TLS proxy)")
    return f"{u.scheme}://{u.netloc}{u.path.rstrip('/')}{LOGIN_PATH}?token={quote(token, safe='')}"


def first_supervisor(home: Path, base_url: str) -> str | None:
    """A fresh one-time login URL for the first supervisor in `home` (on first run, FIRST, made now), as
    Jupyter prints its token at every start; None when there is no supervisor. Whoever reads the
    terminal this goes to may run `glovebox users login` anyway: it gives them nothing new."""
    made = Users(home).first_token()
    return None if made is None else login_url(base_url, made[1])
