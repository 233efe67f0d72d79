"""$GLOVEBOX_HOME and its private files: 0600 from the first byte, whole or not at all, locked in turn."""

import fcntl
import os

import pytest

from wire.errors import WireError
from wire.home import ENV, home, locked, private_dir, write_private


def test_home_is_made_0700_and_refused_when_others_may_read_it(tmp_path, monkeypatch):
    monkeypatch.setenv(ENV, str(tmp_path / "a" / "home"))
    made = home()
    assert made == tmp_path / "a" / "home" and made.stat().st_mode & 0o777 == 0o700
    os.chmod(made, 0o755)
    with pytest.raises(WireError, match=f"mode 755: others may read its keys and tokens; chmod 700 {made}"):
        home()


def test_private_dir_is_0700_whatever_it_was(tmp_path):
    d = tmp_path / "d"
    d.mkdir(mode=0o755)
    assert private_dir(d).stat().st_mode & 0o777 == 0o700


def test_write_private_is_0600_and_replaces_the_file_whole(tmp_path):
    path = tmp_path / "secret"
    path.write_text("old")
    os.chmod(path, 0o644)
    data = os.urandom(1 << 20)  # more than one write(2) may take
    assert write_private(path, data) == path
    assert path.read_bytes() == data
    assert path.stat().st_mode & 0o777 == 0o600  # the old file's mode did not carry over
    assert sorted(p.name for p in tmp_path.iterdir()) == ["secret"]  # no temporary file left


def test_a_failed_write_leaves_the_old_file_and_no_temporary_one(tmp_path):
    target = tmp_path / "taken"
    target.mkdir()
    (target / "inside").write_text("kept")
    with pytest.raises(OSError):
        write_private(target, b"new")  # a directory cannot be renamed over
    assert (target / "inside").read_text() == "kept"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["taken"]


def test_locked_excludes_every_other_opener_until_the_block_ends(tmp_path):
    path = tmp_path / ".lock"

    def try_lock() -> bool:
        fd = os.open(path, os.O_RDWR)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return True
        except BlockingIOError:
            return False
        finally:
            os.close(fd)

    with locked(path):
        assert path.stat().st_mode & 0o777 == 0o600
        assert not try_lock()  # flock is per open file: a second open, even in this process, waits
    assert try_lock()
