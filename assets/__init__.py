"""The packaged robot and scene files: every number of geometry, mass and limit.

They are package data (pyproject.toml), found through importlib.resources, so an
installed `glovebox` finds them from any directory, not only from a clone.
"""

from __future__ import annotations

import os
from importlib.resources import files
from pathlib import Path

ROOT = Path(str(files(__name__)))
ROBOTS = ROOT / "robots"
SCENES = ROOT / "scenes"


def shown(path: Path) -> str:
    """A packaged file as `assets/…` (the same in a clone and in an install); any other path whole."""
    try:
        return str(Path(ROOT.name) / Path(path).resolve().relative_to(ROOT.resolve()))
    except ValueError:
        return str(path)


def cache_dir() -> Path:
    """Where what is derived from these files is kept (compiled NLPs, converted meshes):
    $GLOVEBOX_CACHE, else $XDG_CACHE_HOME/glovebox, else ~/.cache/glovebox."""
    if "GLOVEBOX_CACHE" in os.environ:
        return Path(os.environ["GLOVEBOX_CACHE"])
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "glovebox"
