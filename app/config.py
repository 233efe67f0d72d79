"""`glovebox app`'s settings, apart from the process so the CLI reads its defaults cheaply."""

from __future__ import annotations

from dataclasses import dataclass

from planner.scene import DEFAULT_SCENE
from wire.keys import DEFAULT_PREFIX
from wire.session import Endpoints


@dataclass(frozen=True)
class AppConfig:
    """`glovebox app`'s settings. These defaults are the product's: the CLI's flags read them here."""

    endpoints: Endpoints = Endpoints.client("app")
    prefix: str = DEFAULT_PREFIX
    scene: str = DEFAULT_SCENE
    host: str = "127.0.0.1"  # the GUI's interface; 0.0.0.0 exposes it beyond this machine
    port: int = 8080
    #: send every link's pose at every state, moved or not (viser's own update_cfg): the GUI benchmark's before
    draw_every_pose: bool = False
