"""The robot in its scene at the start of the job: what every process builds once.

`load_world` is the one start-up: the scene file, its robot (the URDF, or a reduction
of one), the initial grasp (an IPOPT solve, planner.nlp.start) and the contact candidates
read at that grasp. The planner, the bridge, the app and the records all start from
it, so they agree on the start and on every candidate.

The scene names its robot, and the robot decides the model: the paper's planar arms
see each port as two edges in their plane (planner.physics.contact); spatial arms lean on a
round port's rim (planner.physics.rim) and weld the bar in 6-D.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from planner.errors import SceneError
from planner.model import Grasp, Robot, grasp_at, load_robot
from planner.nlp import initial_configuration
from planner.physics import SupportCandidate, contact, rim
from planner.scene import DEFAULT_SCENE, Scene, load_scene


@dataclass(frozen=True)
class World:
    """A scene, its robot, the configuration that grasps the bar at the start, and the candidates.

    Attributes:
        scene: the scene file's values (its support polygon the robot's soles', when it has feet).
        robot: the URDF, through Pinocchio.
        q_start: (n,) rad, the initial grasp.
        candidates: every support candidate: (link, port edge) pairs with their sides
            read at q_start (planar arms), or one (forearm, port rim) per arm.
        grasp: the hold at q_start, which the NLP's grasp rows keep.
    """

    scene: Scene
    robot: Robot
    q_start: np.ndarray
    candidates: tuple[SupportCandidate, ...]
    grasp: Grasp

    @property
    def work_height(self) -> float:
        """m, the height of the plane the bar's centre moves in: the scene's working height, or
        the planar arms' plane."""
        return self.robot.arm_height if self.scene.object_height is None else self.scene.object_height


def load_world(scene: str | Path | Scene = DEFAULT_SCENE) -> World:
    """The world of a scene (by name, by .toml path, or already loaded)."""
    scene = scene if isinstance(scene, Scene) else load_scene(scene)
    robot = load_robot(scene.robot)
    scene = _fitted(scene, robot)
    if robot.planar:
        q_start = initial_configuration(robot, scene)
        cands = contact.candidates(robot, scene, q_start)
    else:
        cands = rim.candidates(robot, scene)
        q_start = initial_configuration(robot, scene, cands)
    return World(scene, robot, q_start, tuple(cands), grasp_at(robot, scene, q_start))


def _fitted(scene: Scene, robot: Robot) -> Scene:
    """The scene with what its robot says: the support polygon from the soles; ports of the robot's kind."""
    where = scene.path.name
    round_ports = all(p.round for p in scene.ports.values())
    if robot.planar and round_ports:
        raise SceneError(f"{where}: {robot.urdf.name} has planar arms, which see ports as edges: drop the ports' center_z")
    if not robot.planar and not round_ports:
        raise SceneError(f"{where}: {robot.urdf.name} has spatial arms, which lean on round ports: give each port a center_z")
    if robot.support_polygon is not None:
        if scene.support_polygon is not None:
            raise SceneError(f"{where}: the robot's soles give the support polygon; remove [support_polygon] from the scene")
        return dataclasses.replace(scene, support_polygon=robot.support_polygon)
    if scene.support_polygon is None:
        raise SceneError(f"{where}: {robot.urdf.name} has no soles in its URDF: give the scene a [support_polygon]")
    return scene
