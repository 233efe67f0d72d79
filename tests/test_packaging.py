"""A non-editable install carries everything it needs: `glovebox plan` works from outside the clone."""

import json
import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.slow  # ~7 s: builds and installs the wheel
def test_an_installed_glovebox_plans_from_any_directory(tmp_path):
    source, site, out = tmp_path / "source", tmp_path / "site", tmp_path / "out"
    # built from a copy: setuptools writes build/ and *.egg-info beside the sources
    packages = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"]
    for name in {p.split(".")[0] for p in packages}:
        shutil.copytree(REPO / name, source / name, ignore=shutil.ignore_patterns("__pycache__"))
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(REPO / name, source)
    pip = [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(site), str(source)]
    subprocess.run(pip, check=True, capture_output=True, timeout=300)
    env = dict(os.environ, PYTHONPATH=str(site))
    where = subprocess.run(
        [sys.executable, "-c", "import assets, planner; print(assets.ROOT); print(planner.__file__)"],
        cwd="/",
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    assert all(line.startswith(str(site)) for line in where.stdout.split()), where.stdout  # not the clone's
    plan = [sys.executable, "-m", "glovebox.cli", "plan", "--out", str(out)]
    done = subprocess.run(plan, cwd="/", env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    doc = json.loads((out / "plan.json").read_text())
    assert doc["feasible"] and doc["urdf"] == "assets/robots/valkyrie_planar.urdf"
