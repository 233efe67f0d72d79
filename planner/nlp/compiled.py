"""casadi functions compiled to C once, and cached on disk by their content.

casadi evaluates SX functions in a virtual machine; the exact Hessian of the
waypoint NLP's Lagrangian costs ~100 µs per SQP iteration that way and ~10 µs as
C. casadi's own `jit` recompiles in every process (seconds per planner), so here
the generated source is hashed and the shared library reused while the NLP is
unchanged. Without a C compiler the functions stay as they are.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

from assets import cache_dir

#: optimisation flags; part of the cache key
CFLAGS = ("-O2", "-fPIC", "-shared")


def compiler() -> str | None:
    for cc in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if cc and shutil.which(cc):
            return cc
    return None


def compiled(functions: list[ca.Function], name: str) -> list[ca.Function]:
    """The same functions, evaluated from a cached C library; unchanged if none can be built."""
    cc = compiler()
    if cc is None:
        return functions
    gen = ca.CodeGenerator(f"{name}.c")
    for f in functions:
        gen.add(f)
    source = gen.dump()
    digest = hashlib.sha256((source + " ".join(CFLAGS)).encode()).hexdigest()[:16]
    library = cache_dir() / f"{name}_{digest}.so"
    if not library.exists():
        try:
            _build(cc, source, library)
        except (OSError, subprocess.CalledProcessError):
            # a speed-up only: the virtual machine gives the same numbers
            return functions
    return [ca.external(f.name(), str(library)) for f in functions]


def _build(cc: str, source: str, library: Path) -> None:
    """Compile into a temporary file and move it into place, so readers never see half a library."""
    library.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=library.parent) as tmp:
        c_file, so_file = Path(tmp) / "f.c", Path(tmp) / "f.so"
        c_file.write_text(source)
        subprocess.run([cc, *CFLAGS, str(c_file), "-o", str(so_file)], check=True, capture_output=True)
        os.replace(so_file, library)
