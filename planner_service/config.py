"""`glovebox planner`'s settings, apart from the process so the CLI reads its defaults cheaply."""

from __future__ import annotations

from dataclasses import dataclass

from planner.nlp import Options
from planner.scene import DEFAULT_SCENE
from planner_service.errors import PlannerServiceError
from wire.keys import DEFAULT_PREFIX
from wire.schema import MAX_RATE_HZ
from wire.session import Endpoints

CMD_QOS = ("realtime", "default")


@dataclass(frozen=True)
class PlannerConfig:
    """`glovebox planner`'s settings. These defaults are the product's: the CLI's flags read them here."""

    endpoints: Endpoints = Endpoints.client("planner")
    prefix: str = DEFAULT_PREFIX
    scene: str = DEFAULT_SCENE
    rate_hz: float = 500.0  # command rate, up to MAX_RATE_HZ
    segment_s: float = 0.5  # execution time per waypoint segment
    options: Options = Options()
    cmd_qos: str = "realtime"  # "default": Zenoh's defaults, the baseline of benchmarks.runtime
    cpus_awake: bool = True  # hold the PM QoS request that idle CPUs poll (wire.realtime)

    def __post_init__(self):
        if self.cmd_qos not in CMD_QOS:
            raise PlannerServiceError(f"--cmd-qos {self.cmd_qos!r} must be one of {', '.join(CMD_QOS)}")
        if not 0 < self.rate_hz <= MAX_RATE_HZ:
            raise PlannerServiceError(f"--rate {self.rate_hz} Hz must be in (0, {MAX_RATE_HZ:.0f}]")
        if not self.segment_s > 0:
            raise PlannerServiceError(f"--segment-time {self.segment_s} s must be > 0")
