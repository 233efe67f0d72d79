"""Loading a robot file: a URDF as it is, or a reduction of one (planner.model.reduced)."""

from __future__ import annotations

from pathlib import Path

import pinocchio as pin

from planner.errors import ModelError
from planner.model.reduced import load_reduced
from planner.model.robot import Robot, capsules, checked


def load_robot(path: str | Path) -> Robot:
    """Load a robot file, a .urdf or a reduction .toml, and check that the planner handles it."""
    path = Path(path)
    if not path.is_file():
        raise ModelError(f"robot file {path} does not exist")
    if path.suffix == ".toml":
        return load_reduced(path)
    try:
        model = pin.buildModelFromUrdf(str(path))
        geometry = pin.buildGeomFromUrdf(model, str(path), pin.COLLISION)
    except (RuntimeError, ValueError) as exc:
        raise ModelError(f"Pinocchio could not read {path}: {exc}") from exc
    radii, spans = capsules(model, geometry)
    return checked(Robot(model=model, urdf=path, link_radius=radii, link_span=spans, description=path))
