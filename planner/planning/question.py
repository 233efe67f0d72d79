"""The question a plan answers, and its digest: the same question gets the same plan, bit for bit.

A goal's plan is a function of the scene (its file's values and its robot's URDF), the
start configuration and support, the goal, the planner's options and, where the plan
follows a reach map's route, the configuration that map was built from. Nothing else
enters it: every solve starts from a fresh solver or from the previous waypoint of the
same plan (`Problems.reset`, `ContactNLP.instance`), and the map's budget counts solves,
not seconds. The digest names that question, so a plan's record, its review and its
replay can say which question it answered.
"""

from __future__ import annotations

import dataclasses
import enum
import hashlib
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np

from planner.nlp import Options
from planner.scene import Scene


@dataclass(frozen=True)
class Question:
    """What a goal's plan answers.

    Attributes:
        scene: the scene (`Scene`), its robot's URDF included by content.
        start: (n,) rad, the configuration planned from.
        start_gamma: (k,) N, the support measured there; None when not given.
        goal: (2,) m, the bar centre's target (x, y); or (W, 2), a path's desired points.
        options: the planner's options.
        reach_start: (n,) rad, the configuration of the reach map the plan may follow; None: no map.
    """

    scene: Scene
    start: np.ndarray
    start_gamma: np.ndarray | None
    goal: np.ndarray
    options: Options
    reach_start: np.ndarray | None = None

    def digest(self) -> str:
        """SHA-256, in hex, of the question's canonical bytes (`canonical`)."""
        return hashlib.sha256(canonical(self)).hexdigest()


@cache
def _file_digest(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def canonical(value) -> bytes:
    """Bytes that are equal exactly when the values are: floats by their bits, arrays with dtype and
    shape, dataclasses field by field, mappings by sorted key, a file path by its file's content
    (a clone elsewhere asks the same question)."""
    if value is None or isinstance(value, bool | int | str | enum.Enum):
        return repr(value).encode()
    if isinstance(value, float):
        return float(value).hex().encode()
    if isinstance(value, np.ndarray):
        a = np.ascontiguousarray(value)
        return f"array{a.dtype.str}{a.shape}".encode() + a.tobytes()
    if isinstance(value, np.generic):
        return canonical(value.item())
    if isinstance(value, Path):
        return f"file:{_file_digest(value) if value.is_file() else value.name}".encode()
    if dataclasses.is_dataclass(value):
        parts = [f.name.encode() + b"=" + canonical(getattr(value, f.name)) for f in dataclasses.fields(value)]
        return type(value).__name__.encode() + b"(" + b",".join(parts) + b")"
    if isinstance(value, dict):
        return b"{" + b",".join(canonical(k) + b":" + canonical(value[k]) for k in sorted(value)) + b"}"
    if isinstance(value, list | tuple):
        return b"[" + b",".join(canonical(v) for v in value) + b"]"
    raise TypeError(f"no canonical bytes for a {type(value).__name__} in a plan's question")
