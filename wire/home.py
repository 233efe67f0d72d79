"""$GLOVEBOX_HOME: where a machine's credentials, users and logins live, and how its files are written.

Default `~/.local/state/glovebox` (XDG's state directory). The directory is made
0700 on first use: what is in it (private keys, hashed tokens) is for this user alone.
The PKI (wire.pki) and the users file (app.users) write and lock their files with the
helpers below, so both are 0600 from their first byte and never half-written.
"""

from __future__ import annotations

import fcntl
import os
import secrets
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from wire.errors import WireError

#: the environment variable that moves it
ENV = "GLOVEBOX_HOME"


def home() -> Path:
    """The directory, made (0700) if it is not there; WireError when it cannot be, or others may read it."""
    path = Path(os.environ.get(ENV) or Path.home() / ".local" / "state" / "glovebox").expanduser()
    try:
        path.mkdir(mode=0o700, parents=True, exist_ok=True)
    except OSError as exc:
        raise WireError(f"${ENV} {path}: cannot make it ({exc.strerror}); set {ENV} to a directory you own") from None
    mode = path.stat().st_mode & 0o777
    if mode & 0o077:
        raise WireError(f"${ENV} {path} is mode {mode:o}: others may read its keys and tokens; chmod 700 {path}")
    return path


def private_dir(d: Path) -> Path:
    """d, made if missing, and 0700 whatever it was."""
    d.mkdir(mode=0o700, parents=True, exist_ok=True)
    os.chmod(d, 0o700)
    return d


def write_private(path: Path, data: bytes) -> Path:
    """path holding data, 0600: written to a file of its own 0600 from its first byte, synced, then
    renamed into place and the rename synced. Never readable by others, never half-written, and
    still there after a crash. OSError when it cannot be; the temporary file does not stay."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        try:
            view = memoryview(data)
            while view:
                view = view[os.write(fd, view) :]
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    dfd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(dfd)
    finally:
        os.close(dfd)
    return path


@contextmanager
def locked(path: Path) -> Iterator[None]:
    """An exclusive lock on the file path (made 0600), held for the block: processes started together
    take turns. OSError when the file cannot be opened."""
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o600)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # the close releases the lock
