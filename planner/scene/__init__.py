"""The glovebox scene, as data: the scene file (the ports, the bar, the path, the balance limits) and the
support polygon's geometry. No kinematics: the GUI and the records read it as it is.

- `Scene`, `load_scene`, `parse_scene`, `DEFAULT_SCENE`: assets/scenes/*.toml, checked as it is read;
- `hull`, `centroid`, `inscribed_radius`: the support polygon.
"""

from planner.scene.polygon import centroid, hull, inscribed_radius
from planner.scene.scene import DEFAULT_SCENE, Arm, Port, Scene, Weights, load_scene, parse_scene

__all__ = [
    "DEFAULT_SCENE",
    "Arm",
    "Port",
    "Scene",
    "Weights",
    "centroid",
    "hull",
    "inscribed_radius",
    "load_scene",
    "parse_scene",
]
