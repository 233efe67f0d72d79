"""Scene files (TOML): the glovebox, the feet, the object, the arms and the task.

Every number of the experiment that is not in the URDF lives in the scene file,
with its reason beside it. `load_scene` checks each value and names the key to fix.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from assets import ROBOTS, SCENES
from planner.errors import SceneError
from planner.scene.polygon import centroid as polygon_centroid

#: the scene every command runs when none is named: the paper's experiment
DEFAULT_SCENE = "paper"


@dataclass(frozen=True)
class Port:
    """A glove port in the wall plane y = wall_y.

    Attributes:
        name: e.g. "left".
        center_x: m, its centre's x.
        radius: m.
        center_z: m, its centre's height: a round port, whose rim a spatial arm leans
            on (planner.physics.rim). None for the paper's 2.5D model, where a planar arm sees
            the port as its two edges in the arm plane (planner.physics.contact).
    """

    name: str
    center_x: float
    radius: float
    center_z: float | None = None

    @property
    def round(self) -> bool:
        return self.center_z is not None

    def edges(self) -> dict[str, float]:
        """x of the port's two edges in the arm plane, by name."""
        return {"left_edge": self.center_x - self.radius, "right_edge": self.center_x + self.radius}

    def contacts(self) -> tuple[str, ...]:
        """What of the port an arm may rest on: its rim, or its two edges."""
        return ("rim",) if self.round else tuple(self.edges())


@dataclass(frozen=True)
class Arm:
    name: str
    palm: str
    support_link: str
    port: str
    posture: np.ndarray
    rests_on: str | None


@dataclass(frozen=True)
class Weights:
    object: float
    motion: float
    slack: float
    force: float
    balance: float
    axis: float = 0.0  # w_a, on the bar's ends' offset from level and lateral (planner.nlp); 0: the paper's cost


@dataclass(frozen=True)
class Scene:
    name: str
    path: Path
    robot: Path  # the URDF
    gravity: np.ndarray
    wall_y: float
    wall_x: np.ndarray  # (2,) m, the glovebox front's left and right ends (drawn; the planner sees the plane y = wall_y)
    wall_z: np.ndarray  # (2,) m, its bottom and top
    ports: dict[str, Port]
    support_polygon: np.ndarray | None  # None: the robot's soles give it (planner.world)
    object_mass: float
    object_length: float
    object_start: np.ndarray
    object_height: float | None  # m, the bar centre's working height; None: the planar arms' plane
    object_radius: float | None  # m, how far each grasp point stays in front of the wall (round ports)
    drive_force: np.ndarray
    max_support_force: float  # N, the most one support (a port's edge or rim) may carry
    #: m, the radius of a port ring's lip, as the physics engine builds it (bridge.engine): the planner's
    #: edge or rim is the lip's inner side, a point or a circle
    port_lip: float
    arms: tuple[Arm, ...]
    safe_radius: float
    zmp_margin: float
    object_tolerance: float
    goal_tolerance: float  # m: a plan to the supervisor's goal reaches it when the bar ends within this
    weights: Weights
    path_displacement: np.ndarray
    waypoints: int

    @property
    def planning_radius(self) -> float:
        """The radius the planner keeps the ZMP within: r_s less the margin."""
        return self.safe_radius - self.zmp_margin

    @cached_property
    def zmp_desired(self) -> np.ndarray:
        """p_R^d: the centroid of the support polygon (computed once: every check reads it)."""
        if self.support_polygon is None:
            raise SceneError(f"{self.path.name}: no support polygon; planner.world.load_world takes it from the robot's soles")
        return polygon_centroid(self.support_polygon)

    def port_center(self, name: str) -> np.ndarray:
        """(3,) m, a round port's centre, in the wall plane."""
        port = self.ports[name]
        return np.array([port.center_x, self.wall_y, port.center_z])

    @property
    def object_wrench(self) -> np.ndarray:
        """h_o, applied by the hands on the object: carry its weight, plus the drive force."""
        return self.wrench_for(self.object_mass)

    def wrench_for(self, mass: float) -> np.ndarray:
        """h_o for a bar of this mass (the simulator's may differ from the planned one)."""
        return np.concatenate([self.drive_force - mass * self.gravity, np.zeros(3)])

    def path_xy(self) -> np.ndarray:
        """The desired object centre (x, y) at each waypoint: a straight, evenly spaced path."""
        s = np.linspace(0.0, 1.0, self.waypoints)[:, None]
        return self.object_start[None, :] + s * self.path_displacement[None, :]

    @property
    def waypoint_spacing(self) -> float:
        """The distance between waypoints of the scene's path; goals are planned at this spacing."""
        return float(np.linalg.norm(self.path_displacement)) / (self.waypoints - 1)

    def path_between(self, start: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """A straight path from start to goal (x, y), evenly spaced at no more than waypoint_spacing."""
        start, goal = np.asarray(start, float), np.asarray(goal, float)
        steps = max(1, int(np.ceil(np.linalg.norm(goal - start) / self.waypoint_spacing - 1e-9)))
        s = np.linspace(0.0, 1.0, steps + 1)[:, None]
        return start[None, :] + s * (goal - start)[None, :]


def _get(table: dict, key: str, where: str):
    if key not in table:
        raise SceneError(f"{where}: missing key '{key}'")
    return table[key]


def _number(table: dict, key: str, where: str, *, positive: bool = False, nonneg: bool = False) -> float:
    value = _get(table, key, where)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise SceneError(f"{where}.{key} must be a finite number, got {value!r}")
    if positive and value <= 0:
        raise SceneError(f"{where}.{key} must be > 0, got {value}")
    if nonneg and value < 0:
        raise SceneError(f"{where}.{key} must be >= 0, got {value}")
    return float(value)


def _margin(plan: dict, where: str) -> float:
    margin, radius = _number(plan, "zmp_margin", where, nonneg=True), _number(plan, "safe_radius", where, positive=True)
    if margin >= radius:
        raise SceneError(f"{where}.zmp_margin ({margin}) must be smaller than safe_radius ({radius})")
    return margin


def _vector(table: dict, key: str, where: str, size: int | None = None) -> np.ndarray:
    value = _get(table, key, where)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise SceneError(f"{where}.{key} must be a list of numbers, got {value!r}") from None
    if arr.ndim != 1 or (size is not None and arr.size != size):
        raise SceneError(f"{where}.{key} must be a list of {size} numbers, got {value!r}")
    if not np.all(np.isfinite(arr)):
        raise SceneError(f"{where}.{key} must be finite, got {value!r}")
    return arr


def _polygon(value, where: str) -> np.ndarray:
    try:
        poly = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise SceneError(f"{where} must be a list of [x, y] pairs") from None
    if poly.ndim != 2 or poly.shape[1] != 2 or len(poly) < 3 or not np.all(np.isfinite(poly)):
        raise SceneError(f"{where} must be at least 3 finite [x, y] pairs")
    edges = np.roll(poly, -1, axis=0) - poly
    turns = edges[:, 0] * np.roll(edges[:, 1], -1) - edges[:, 1] * np.roll(edges[:, 0], -1)
    if np.any(turns <= 0):
        raise SceneError(f"{where} must be convex and counter-clockwise (seen from +z)")
    return poly


def _interval(table: dict, key: str, where: str) -> np.ndarray:
    lo, hi = _vector(table, key, where, 2)
    if not lo < hi:
        raise SceneError(f"{where}.{key} must be [low, high] with low < high, got {[lo, hi]}")
    return np.array([lo, hi])


def _robot(value, scene_file: Path, where: str) -> Path:
    """A packaged robot by name (assets/robots/<name>.urdf or .toml), or a .urdf/.toml path relative to the scene file."""
    if not isinstance(value, str) or not value:
        raise SceneError(f"{where}.robot must be a robot name or a .urdf or .toml path, got {value!r}")
    if value.endswith((".urdf", ".toml")):
        path = Path(value) if Path(value).is_absolute() else scene_file.parent / value
    else:
        found = [p for p in (ROBOTS / f"{value}.urdf", ROBOTS / f"{value}.toml") if p.is_file()]
        path = found[0] if found else ROBOTS / f"{value}.urdf"
    if not path.is_file():
        known = sorted({p.stem for p in (*ROBOTS.glob("*.urdf"), *ROBOTS.glob("*.toml"))})
        raise SceneError(f"{where}.robot {value!r}: no URDF at {path}; packaged robots: {', '.join(known)}")
    return path


def load_scene(name_or_path: str | Path = DEFAULT_SCENE) -> Scene:
    """Load `assets/scenes/<name>.toml`, or a path to a TOML file."""
    path = Path(name_or_path)
    if path.suffix != ".toml":
        path = SCENES / f"{name_or_path}.toml"
    if not path.is_file():
        known = sorted(p.stem for p in SCENES.glob("*.toml"))
        raise SceneError(f"scene {name_or_path!r} not found (no {path}); known scenes: {', '.join(known)}")
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(f"{path.name} is not valid TOML: {exc}") from exc
    return parse_scene(data, path)


def parse_scene(data: dict, path: Path) -> Scene:
    where = path.name
    world = _get(data, "world", where)
    box = _get(data, "glovebox", where)
    ports = {}
    for i, p in enumerate(_get(box, "ports", f"{where}.glovebox")):
        w = f"{where}.glovebox.ports[{i}]"
        z = _number(p, "center_z", w) if "center_z" in p else None
        port = Port(str(_get(p, "name", w)), _number(p, "center_x", w), _number(p, "radius", w, positive=True), z)
        ports[port.name] = port
    if len({p.round for p in ports.values()}) > 1:
        raise SceneError(f"{where}.glovebox.ports: give every port a center_z (round ports) or none (the 2.5D model)")
    obj = _get(data, "object", where)
    arms = []
    for i, a in enumerate(_get(data, "arms", where)):
        w = f"{where}.arms[{i}]"
        arm = Arm(
            name=str(_get(a, "name", w)),
            palm=str(_get(a, "palm", w)),
            support_link=str(_get(a, "support_link", w)),
            port=str(_get(a, "port", w)),
            posture=_vector(a, "posture", w),
            rests_on=a.get("rests_on"),
        )
        if arm.port not in ports:
            raise SceneError(f"{w}.port is {arm.port!r}, which is not one of the ports {sorted(ports)}")
        if arm.rests_on is not None and arm.rests_on not in ports[arm.port].contacts():
            raise SceneError(f"{w}.rests_on must be one of {sorted(ports[arm.port].contacts())}, got {arm.rests_on!r}")
        arms.append(arm)
    if len(arms) != 2:
        raise SceneError(f"{where}: the planner needs exactly two [[arms]], got {len(arms)}")
    plan = _get(data, "planner", where)
    w = _get(plan, "weights", f"{where}.planner")
    ww = f"{where}.planner.weights"
    weights = Weights(
        object=_number(w, "object", ww, positive=True),
        motion=_number(w, "motion", ww, positive=True),
        slack=_number(w, "slack", ww, positive=True),
        force=_number(w, "force", ww, nonneg=True),
        balance=_number(w, "balance", ww, nonneg=True),
        axis=_number(w, "axis", ww, nonneg=True) if "axis" in w else 0.0,
    )
    task = _get(data, "path", where)
    waypoints = _get(task, "waypoints", f"{where}.path")
    if not isinstance(waypoints, int) or isinstance(waypoints, bool) or waypoints < 2:
        raise SceneError(f"{where}.path.waypoints must be an integer >= 2, got {waypoints!r}")
    gravity = _vector(world, "gravity", f"{where}.world", 3)
    if gravity[2] >= 0 or np.any(gravity[:2] != 0):
        raise SceneError(f"{where}.world.gravity must point down along -z, got {gravity.tolist()}")
    return Scene(
        name=path.stem,
        path=path,
        robot=_robot(_get(data, "robot", where), path, where),
        gravity=gravity,
        wall_y=_number(box, "wall_y", f"{where}.glovebox"),
        wall_x=_interval(box, "wall_x", f"{where}.glovebox"),
        wall_z=_interval(box, "wall_z", f"{where}.glovebox"),
        max_support_force=_number(box, "max_support_force", f"{where}.glovebox", positive=True),
        port_lip=_number(box, "port_lip", f"{where}.glovebox", positive=True),
        ports=ports,
        support_polygon=(
            _polygon(_get(data["support_polygon"], "vertices", where), f"{where}.support_polygon.vertices")
            if "support_polygon" in data
            else None
        ),
        object_mass=_number(obj, "mass", f"{where}.object", positive=True),
        object_length=_number(obj, "length", f"{where}.object", positive=True),
        object_start=_vector(obj, "start", f"{where}.object", 2),
        object_height=_number(obj, "height", f"{where}.object", positive=True) if "height" in obj else None,
        object_radius=_number(obj, "radius", f"{where}.object", positive=True) if "radius" in obj else None,
        drive_force=_vector(obj, "drive_force", f"{where}.object", 3),
        arms=tuple(arms),
        safe_radius=_number(plan, "safe_radius", f"{where}.planner", positive=True),
        zmp_margin=_margin(plan, f"{where}.planner"),
        object_tolerance=_number(plan, "object_tolerance", f"{where}.planner", positive=True),
        goal_tolerance=_number(plan, "goal_tolerance", f"{where}.planner", positive=True),
        weights=weights,
        path_displacement=_vector(task, "displacement", f"{where}.path", 2),
        waypoints=waypoints,
    )
