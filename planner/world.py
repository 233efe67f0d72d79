"""The robot in its scene at the start of the job: what every process builds once.

`load_world` is the one start-up: the scene file, its URDF, the initial grasp (an
IPOPT solve, planner.grasp) and the contact candidates with their sides read at
that grasp. The planner, the bridge, the app and the records all start from it,
so they agree on the start and on every candidate.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from planner.contact import Candidate, candidates
from planner.grasp import initial_configuration
from planner.model import Robot, load_robot
from planner.scene import DEFAULT_SCENE, Scene, load_scene


@dataclass(frozen=True)
class World:
    """A scene, its robot, the configuration that grasps the bar at the start, and the candidates.

    Attributes:
        scene: the scene file's values.
        robot: the URDF, through Pinocchio.
        q_start: (n,) rad, the initial grasp.
        candidates: every (support link, port edge) pair, sides read at q_start.
    """

    scene: Scene
    robot: Robot
    q_start: np.ndarray
    candidates: tuple[Candidate, ...]


def load_world(scene: str | Path | Scene = DEFAULT_SCENE) -> World:
    """The world of a scene (by name, by .toml path, or already loaded)."""
    scene = scene if isinstance(scene, Scene) else load_scene(scene)
    robot = load_robot(scene.robot)
    q_start = initial_configuration(robot, scene)
    return World(scene, robot, q_start, tuple(candidates(robot, scene, q_start)))
