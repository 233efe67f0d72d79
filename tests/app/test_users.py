"""The users file: tokens and sessions kept hashed, used once, expiring; the file private; names checked."""

import os
import stat
import threading
from urllib.parse import parse_qs, urlsplit

import pytest

from app.errors import LoginError, UserError
from app.users import FILE, SESSION_TTL_S, TOKEN_TTL_S, Role, User, Users, first_supervisor, login_url


class Clock:
    """A wall clock the test moves."""

    def __init__(self):
        self.ns = 1_700_000_000 * 10**9

    def __call__(self) -> int:
        return self.ns

    def advance(self, s: float) -> None:
        self.ns += int(s * 1e9)


@pytest.fixture
def clock():
    return Clock()


@pytest.fixture
def users(tmp_path, clock):
    home = tmp_path / "home"
    home.mkdir(mode=0o700)
    return Users(home, clock=clock)


def _file(users: Users) -> bytes:
    return users.path.read_bytes()


def test_the_file_never_holds_a_token_or_a_session_secret(users):
    token = users.add("alice", "supervisor")
    ident, secret = token.split(".")
    assert len(ident) == 16 and len(secret) >= 43  # 32 random bytes, base64url
    assert secret.encode() not in _file(users) and token.encode() not in _file(users)
    cookie, login = users.redeem(token)
    assert login.user == User("alice", Role.SUPERVISOR)
    assert cookie.split(".")[1].encode() not in _file(users)
    for name in os.listdir(users.home):  # the lock file, and no temporary file left holding anything
        assert secret.encode() not in (users.home / name).read_bytes()
    assert sorted(os.listdir(users.home)) == ["users.json", "users.lock"]


def test_the_files_are_0600(users):
    users.add("alice", "observer")
    for name in ("users.json", "users.lock"):
        assert stat.S_IMODE(os.stat(users.home / name).st_mode) == 0o600, name


def test_a_readable_users_file_is_refused_with_the_fix(users):
    users.add("alice", "observer")
    os.chmod(users.path, 0o644)
    with pytest.raises(UserError, match=f"mode 644.*chmod 600 {users.path}"):
        users.list()


def test_a_token_works_once(users):
    token = users.add("alice", "supervisor")
    cookie, _ = users.redeem(token)
    with pytest.raises(LoginError, match="used already"):
        users.redeem(token)
    assert users.session(cookie).user.name == "alice"  # the first login stands


def test_a_wrong_secret_is_refused_and_does_not_use_the_token_up(users):
    token = users.add("alice", "supervisor")
    ident, secret = token.split(".")
    with pytest.raises(LoginError):
        users.redeem(f"{ident}.{'A' * len(secret)}")
    with pytest.raises(LoginError, match="not of a login link"):
        users.redeem("not-a-token")
    assert users.redeem(token)[1].user.name == "alice"


def test_tokens_and_sessions_expire(users, clock):
    early, late = users.add("alice", "supervisor"), users.new_token("alice")
    clock.advance(TOKEN_TTL_S - 1)
    cookie, login = users.redeem(early)
    assert login.expires_ns == clock() + SESSION_TTL_S * 10**9
    clock.advance(2)
    with pytest.raises(LoginError, match="expired"):
        users.redeem(late)
    clock.advance(SESSION_TTL_S - 10)
    assert users.session(cookie) is not None
    clock.advance(10)
    assert users.session(cookie) is None


def test_a_session_survives_a_restart_and_ends_with_its_user(users, clock):
    cookie, _ = users.redeem(users.add("alice", "supervisor"))
    token = users.new_token("alice")
    again = Users(users.home, clock=clock)  # the app restarted
    assert again.session(cookie).user == User("alice", Role.SUPERVISOR)
    again.remove("alice")
    assert users.session(cookie) is None
    with pytest.raises(LoginError):
        users.redeem(token)
    assert users.list() == []


def test_a_cookie_that_is_not_a_session_is_nobody(users):
    cookie, _ = users.redeem(users.add("alice", "supervisor"))
    ident, secret = cookie.split(".")
    for forged in ("", "x", f"{ident}.{'B' * len(secret)}", f"{'0' * 16}.{secret}", cookie + "x"):
        assert users.session(forged) is None, forged


@pytest.mark.parametrize(
    "name, why",
    [
        ("", "0 characters"),
        ("a" * 65, "65 characters"),
        ("al ice", "' ' at 2"),
        ("alice\n", r"'\\n' at 5"),
        ("al\x00ice", r"'\\x00' at 2"),
        ("al\x1b[31mice", r"'\\x1b' at 2"),
        ("аlice", "at 0"),  # a Cyrillic а
        ("-alice", "starts with '-'"),
        ("alice*", r"'\*' at 5"),
    ],
)
def test_bad_names_are_refused_saying_what_a_name_is(users, name, why):
    with pytest.raises(UserError, match=why) as err:
        users.add(name, "observer")
    assert "A-Z a-z 0-9" in str(err.value)
    assert users.list() == []


def test_bad_roles_and_taken_names_are_refused(users):
    with pytest.raises(UserError, match="role 'admin': choose supervisor or observer"):
        users.add("alice", "admin")
    users.add("alice.b-c_d@site", "observer")
    with pytest.raises(UserError, match="exists"):
        users.add("alice.b-c_d@site", "supervisor")
    with pytest.raises(UserError, match=r"no user 'bob' \(users: alice.b-c_d@site\)"):
        users.new_token("bob")
    assert users.list() == [User("alice.b-c_d@site", Role.OBSERVER)]


def _token(url: str) -> str:
    u = urlsplit(url)
    assert (u.scheme, u.netloc, u.path) == ("http", "127.0.0.1:8080", "/login")
    (token,) = parse_qs(u.query)["token"]
    return token


def test_the_first_supervisor_is_made_once_and_gets_a_fresh_link_at_every_start(tmp_path):
    home = tmp_path / "home"
    home.mkdir(mode=0o700)
    first = _token(first_supervisor(home, "http://127.0.0.1:8080"))
    again = _token(first_supervisor(home, "http://127.0.0.1:8080"))  # the next `glovebox up`
    assert again != first and Users(home).list() == [User("supervisor", Role.SUPERVISOR)]
    assert Users(home).redeem(again)[1].user == User("supervisor", Role.SUPERVISOR)
    assert Users(home).redeem(first)[1].user.name == "supervisor"  # each link works once, within its 24 h


def test_the_first_supervisor_is_the_earliest_made_and_no_observer_gets_a_link(users, clock):
    users.add("olive", "observer")
    assert users.first_token() is None  # observers only: nobody to print a link for, and none is made
    clock.advance(1.0)
    users.add("zoe", "supervisor")
    clock.advance(1.0)
    users.add("alice", "supervisor")
    name, token = users.first_token()
    assert name == "zoe" and users.redeem(token)[1].user == User("zoe", Role.SUPERVISOR)
    users.remove("zoe")
    assert users.first_token()[0] == "alice"


def test_login_urls(users):
    assert login_url("http://127.0.0.1:8080/", "ab.cd") == "http://127.0.0.1:8080/login?token=ab.cd"
    assert login_url("https://gui.example", "ab.cd") == "https://gui.example/login?token=ab.cd"
    with pytest.raises(UserError, match="http://HOST:PORT"):
        login_url("127.0.0.1:8080", "ab.cd")


def test_a_damaged_file_names_itself(users):
    users.add("alice", "observer")
    users.path.write_bytes(b"{not json")
    with pytest.raises(UserError, match=f"{users.path} is not a users file"):
        users.add("bob", "observer")


def test_writers_at_once_lose_nothing(users):
    names = [f"user{i}" for i in range(6)]
    threads = [threading.Thread(target=users.add, args=(n, "observer")) for n in names]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert [u.name for u in users.list()] == names
    assert FILE in os.listdir(users.home)
