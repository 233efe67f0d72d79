"""The one interface between the bridge and a robot.

The bridge's safety logic talks only to a Backend: the quasi-static model
(`bridge.sim.SimRobot`) or MuJoCo's dynamics (`bridge.engine.robot.EngineRobot`). A real
Valkyrie backend would implement the same four methods on IHMC's controller API
(whole-body joint-space messages in, robot configuration data and foot force/torque
sensors out).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np


@dataclass(frozen=True)
class Measurement:
    """What the robot reports, in the plan's world frame and SI units."""

    q: np.ndarray  # (n,) rad
    tau: np.ndarray  # (n,) N·m, as applied
    gamma: np.ndarray  # (k,) N, support force magnitude per candidate
    contact_forces: np.ndarray  # (k, 3) N, force on the robot
    contact_points: np.ndarray  # (k, 3) m
    zmp: np.ndarray  # (2,) m
    fzmp: np.ndarray  # (2,) m
    object: np.ndarray  # (3,) m, the bar's centre
    hands: np.ndarray  # (2, 3) m, the palms
    #: rad, ≥ 0: the angle between the base's z axis now and at the start; 0 for a base that cannot move (bridge.sim's)
    tilt: float = 0.0


@dataclass
class FailAfter:
    """A simulated fault of the robot's interface (--fail-after): from command `after` on, every call raises."""

    after: int | None = None
    commands: int = 0

    def command(self) -> None:
        """Count a command, then check."""
        self.commands += 1
        self.check()

    def check(self) -> None:
        if self.after is not None and self.commands >= self.after:
            raise ConnectionError(f"simulated: the robot's interface stopped answering after {self.after} commands")


class Backend(Protocol):
    joint_names: list[str]
    #: the robot's state advances only with the commands (an engine in lock-step): the bridge checks the
    #: measured ZMP after each command, so where it faults is the stream's, not where its loop happened to be
    lockstep: bool

    def command(self, q_des: np.ndarray, tau: np.ndarray, t: float | None = None) -> None:
        """Track q_des with feed-forward torque tau (already checked and clamped by the bridge); t, the
        command's stream time (s), for a backend in lock-step."""

    def hold(self, tau: np.ndarray) -> None:
        """Hold the current configuration with this torque (the bridge's own: the equilibrium of the plan's
        support); no motion until the next command."""

    def measure(self) -> Measurement: ...

    def close(self) -> None: ...
