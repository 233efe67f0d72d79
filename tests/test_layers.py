"""The layering contract (pyproject.toml, [tool.importlinter]) holds, and a broken layer breaks it."""

import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGES = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["importlinter"]["root_packages"]
LINT = Path(sys.executable).with_name("lint-imports")


def _lint(root: Path) -> subprocess.CompletedProcess:
    env = {"PYTHONPATH": str(root), "PATH": "/usr/bin:/bin"}
    return subprocess.run([str(LINT), "--no-cache"], cwd=root, env=env, capture_output=True, text=True, timeout=120)


@pytest.fixture
def tree(tmp_path):
    """A copy of the packages and their contract, to break."""
    for name in PACKAGES:
        shutil.copytree(REPO / name, tmp_path / name, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(REPO / "pyproject.toml", tmp_path)
    return tmp_path


def test_the_tree_keeps_every_contract(tree):
    done = _lint(tree)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "0 broken" in done.stdout


@pytest.mark.parametrize(
    "module, line, broken",
    [
        ("planner/physics/statics.py", "import wire.schema", "planner is not allowed to import wire"),
        ("wire/schema.py", "import records.recording", "wire is not allowed to import records"),
        ("bridge/safety.py", "import app.supervisor", "bridge is not allowed to import app"),
        ("planner/physics/contact.py", "import zenoh", "planner is not allowed to import zenoh"),
        # the planner's own floors
        ("planner/physics/statics.py", "import planner.nlp", "planner.physics is not allowed to import planner.nlp"),
        ("planner/model/robot.py", "import planner.physics", "planner.model is not allowed to import planner.physics"),
        ("planner/nlp/modes.py", "import planner.planning", "planner.nlp is not allowed to import planner.planning"),
        ("planner/planning/settle.py", "import planner.report", "planner.planning is not allowed to import planner.report"),
        ("planner/scene/scene.py", "import planner.model", "planner.scene is not allowed to import planner.model"),
    ],
)
def test_an_import_up_or_across_a_layer_fails(tree, module, line, broken):
    path = tree / module
    path.write_text(path.read_text() + f"\n{line}  # noqa\n")
    done = _lint(tree)
    assert done.returncode != 0
    assert broken in " ".join(done.stdout.split()), done.stdout
