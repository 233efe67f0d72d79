"""The robot's URDF as MuJoCo reads it: collision meshes converted, visuals and virtual inertias dropped.

MuJoCo reads URDF, STL and OBJ, but not COLLADA (.dae), which Valkyrie's meshes are. At
first use each collision mesh is converted to STL (trimesh + pycollada) into the cache
(assets.cache_dir()/meshes, keyed by the source file's content), never into the
repository or the installed package. The URDF is rewritten beside them:
- every <collision> mesh points at its STL, by absolute path;
- every <visual> is dropped (the engine collides; the GUI draws the original);
- every link lighter than VIRTUAL_MASS loses its <inertial>: Valkyrie's five sensor frames
  (IMU, cameras, foot force sensors: 1e-7 kg, inertia 1e-22 kg·m²) are sensors' frames, not bodies, and MuJoCo refuses an
  inertia that small ("inertia must have positive eigenvalues").
"""

from __future__ import annotations

import hashlib
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from assets import cache_dir
from bridge.errors import BridgeError

#: kg: a link this light is a frame, not a body (Valkyrie's sensor frames are 1e-7 kg; its lightest body, 0.01 kg)
VIRTUAL_MASS = 1e-6


@dataclass(frozen=True)
class Readable:
    """A URDF MuJoCo can read.

    Attributes:
        urdf: the rewritten URDF, in the cache.
        converted: how many COLLADA meshes it needed (each converted once, then read from the cache).
        dropped: the links whose <inertial> was dropped, by name.
    """

    urdf: Path
    converted: int
    dropped: tuple[str, ...]


def _resolve(filename: str, urdf: Path, package_dirs: tuple[Path, ...]) -> Path:
    """A mesh's file: package://pkg/rest under one of package_dirs, or a path relative to the URDF."""
    if filename.startswith("package://"):
        rest = filename[len("package://") :]
        for d in package_dirs:
            if (d / rest).is_file():
                return d / rest
        raise BridgeError(f"{urdf.name}: mesh {filename} is in none of {[str(d) for d in package_dirs]}")
    path = Path(filename.removeprefix("file://"))
    return path if path.is_absolute() else urdf.parent / path


def _stl(source: Path, out: Path) -> Path:
    """source as STL in out (converted once: the name is its content's hash)."""
    digest = hashlib.sha256(source.read_bytes()).hexdigest()[:16]
    target = out / f"{source.stem}_{digest}.stl"
    if not target.is_file():
        import trimesh  # the valkyrie extra's; only a COLLADA robot needs it

        try:
            mesh = trimesh.load(source, force="mesh")
        except Exception as exc:  # trimesh raises whatever its loaders raise
            raise BridgeError(
                f"could not convert {source} to STL ({type(exc).__name__}: {exc}): pip install '.[valkyrie]'"
            ) from exc
        tmp = target.with_suffix(".tmp")
        mesh.export(tmp, file_type="stl")
        tmp.replace(target)  # a half-written file is never taken for a mesh
    return target


def readable(urdf: Path, package_dirs: tuple[Path, ...] = (), out: Path | None = None) -> Readable:
    """The URDF rewritten for MuJoCo (module docstring), into out (default: the cache)."""
    try:
        tree = ET.parse(urdf)
    except (OSError, ET.ParseError) as exc:
        raise BridgeError(f"cannot read the URDF {urdf}: {exc}") from exc
    root = tree.getroot()
    out = out or cache_dir() / "meshes"
    out.mkdir(parents=True, exist_ok=True)
    converted, dropped = 0, []
    for link in root.iter("link"):
        for visual in link.findall("visual"):
            link.remove(visual)
        inertial = link.find("inertial")
        mass = inertial.find("mass") if inertial is not None else None
        if mass is not None and float(mass.get("value", "0")) < VIRTUAL_MASS:
            link.remove(inertial)
            dropped.append(link.get("name", "?"))
        for mesh in link.iter("mesh"):
            path = _resolve(mesh.get("filename", ""), urdf, package_dirs)
            if path.suffix.lower() == ".dae":
                path = _stl(path, out)
                converted += 1
            mesh.set("filename", str(path.resolve()))
    # the engine's own element: mesh paths as written, and no inertia the importer cannot take
    mj = ET.SubElement(root, "mujoco")
    ET.SubElement(mj, "compiler", strippath="false", balanceinertia="true", discardvisual="true")
    text = ET.tostring(root, encoding="unicode")
    target = out / f"{urdf.stem}_{hashlib.sha256(text.encode()).hexdigest()[:16]}.urdf"
    if not target.is_file():
        tmp = target.with_suffix(".tmp")
        tmp.write_text(text)
        tmp.replace(target)
    return Readable(urdf=target, converted=converted, dropped=tuple(dropped))
