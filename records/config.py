"""`glovebox record`'s settings, apart from the process so the CLI reads its defaults cheaply."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from planner.scene import DEFAULT_SCENE
from wire.keys import DEFAULT_PREFIX
from wire.session import Endpoints


@dataclass(frozen=True)
class RecordConfig:
    """`glovebox record`'s settings. These defaults are the product's: the CLI's flags read them here."""

    endpoints: Endpoints = Endpoints.client("recorder")
    prefix: str = DEFAULT_PREFIX
    out: Path = Path("recordings")
    flush_s: float = 0.5  # at most this much is lost when any process, the recorder included, crashes
    scene: str = DEFAULT_SCENE  # attached to the file as it is now, for replay and report
