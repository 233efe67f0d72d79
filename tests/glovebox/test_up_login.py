"""`glovebox up`'s login line (glovebox.up.login_line): a fresh link at every start on loopback, none beyond it."""

import re

import pytest

from app.users import FILE, Users
from glovebox.up import login_line, loopback

LINK = re.compile(r"^glovebox: log in at (http://\S+/login\?token=\S+)$", re.M)


@pytest.fixture
def home(tmp_path, monkeypatch):
    d = tmp_path / "home"
    d.mkdir(mode=0o700)
    monkeypatch.setenv("GLOVEBOX_HOME", str(d))
    return d


def test_every_start_on_loopback_prints_a_fresh_link(home):
    first, second = (LINK.search(login_line("127.0.0.1", 8080)) for _ in range(2))
    assert first and second and first.group(1) != second.group(1)
    assert first.group(1).startswith("http://127.0.0.1:8080/login?token=")
    assert LINK.search(login_line("::1", 8081)).group(1).startswith("http://[::1]:8081/login?token=")


@pytest.mark.parametrize("host", ["0.0.0.0", "::", "192.168.1.20", "glovebox.lab.internal"])
def test_beyond_loopback_no_link_is_printed_or_even_made(home, host):
    line = login_line(host, 8080)
    assert "token=" not in line and "beyond loopback" in line and "glovebox users login" in line
    assert not (home / FILE).exists() and Users(home).list() == []  # no first user, no token, nothing to leak later


@pytest.mark.parametrize(("host", "ok"), [("127.0.0.1", True), ("127.0.0.2", True), ("::1", True), ("localhost", True),
                                          ("0.0.0.0", False), ("10.0.0.1", False), ("example.org", False)])  # fmt: skip
def test_loopback(host, ok):
    assert loopback(host) == ok
