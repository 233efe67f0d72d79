"""$GLOVEBOX_HOME: where a machine's credentials, users and logins live.

Default `~/.local/state/glovebox` (XDG's state directory). The directory is made
0700 on first use: what is in it (private keys, hashed tokens) is for this user alone.
"""

from __future__ import annotations

import os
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
