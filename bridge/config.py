"""`glovebox bridge`'s settings, apart from the process so the CLI reads its defaults cheaply."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from bridge.engine.config import EngineConfig
from bridge.safety import Rules
from planner.scene import DEFAULT_SCENE
from wire.keys import DEFAULT_PREFIX
from wire.session import Endpoints


@dataclass(frozen=True)
class BridgeConfig:
    """`glovebox bridge`'s settings. These defaults are the product's: the CLI's flags read them here."""

    endpoints: Endpoints = Endpoints.router()
    prefix: str = DEFAULT_PREFIX
    scene: str = DEFAULT_SCENE
    state_hz: float = 100.0  # the required minimum: each state costs a measurement, 0.35 ms holding the GIL
    rules: Rules = Rules()
    backend: str = "quasistatic"  # one of bridge.service.BACKENDS
    engine: EngineConfig = EngineConfig()  # the mujoco backend's
    #: TEST ONLY: the measured ZMP outside r_s does not fault (to see a robot tip); honoured only with
    #: GLOVEBOX_UNSAFE_TEST=1 in the environment, so no flag alone can switch the product's last check off
    zmp_fault: bool = True
    bar_mass: float | None = None  # simulated bar, kg; None: the scene's
    q_noise: float = 0.0  # simulated joint sensor noise, rad (std)
    force_noise: float = 0.0  # simulated support-force sensor noise, N (std)
    seed: int | None = None
    fail_after: int | None = None  # simulated: the robot's interface fails at this command, and stays failed
    stats: Path | None = None  # write every command's (seq, stamp, receipt wall ns, ns in the callback) here on exit
    cpus_awake: bool = True  # hold the PM QoS request that idle CPUs poll (wire.realtime)
