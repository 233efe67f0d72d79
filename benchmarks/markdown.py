"""BENCHMARKS.md, one section per benchmark: each run replaces its own section only."""

from __future__ import annotations

import re
from pathlib import Path

FILE = Path(__file__).resolve().parent.parent / "BENCHMARKS.md"
HEADER = "# Benchmarks\n\nMachine: 2 cores, shared and noisy; read ratios, not absolutes.\n"


def write_section(heading: str, body: str, path: Path = FILE) -> None:
    """Replace (or append) the section `## {heading}` with body."""
    text = path.read_text() if path.exists() else HEADER
    section = f"## {heading}\n\n{body.strip()}\n"
    pattern = re.compile(rf"^## {re.escape(heading)}\n.*?(?=^## |\Z)", re.S | re.M)
    if pattern.search(text):
        text = pattern.sub(lambda _: section + "\n", text, count=1)
    else:
        text = text.rstrip() + "\n\n" + section
    path.write_text(text.rstrip() + "\n")
