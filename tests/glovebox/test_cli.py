"""`glovebox plan` as a user runs it: the installed command, its exit code, plan.json and its words."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

GLOVEBOX = shutil.which("glovebox", path=str(Path(sys.executable).parent))


def _plan(tmp_path, *args) -> tuple[subprocess.CompletedProcess, dict]:
    out = tmp_path / "out"
    run = subprocess.run([GLOVEBOX, "plan", *args, "--out", str(out)], capture_output=True, text=True, timeout=300)
    return run, (json.loads((out / "plan.json").read_text()) if (out / "plan.json").exists() else {})


def test_the_papers_path_is_planned_as_the_paper_does(tmp_path):
    run, doc = _plan(tmp_path)
    assert run.returncode == 0, run.stderr
    assert len(doc["waypoints"]) == 9 and {w["phase"] for w in doc["waypoints"]} == {"path"}
    assert doc["final_error"] == pytest.approx(0.1, abs=1e-6)  # the paper's r_o lag, untouched


def test_a_goal_beyond_the_reach_ends_at_its_closest_point_and_names_what_binds(tmp_path):
    run, doc = _plan(tmp_path, "--goal", "0", "1.02")
    assert run.returncode == 0, run.stderr  # safe, though short: feasible
    assert doc["goal"] == [0.0, 1.02] and doc["final_error"] == pytest.approx(0.0345, abs=1e-3) and not doc["reached"]
    assert [b["rule"] for b in doc["binding"]] == ["reach"] and len(doc["closest"]) == 2
    phases = [w["phase"] for w in doc["waypoints"]]
    assert phases[:9] == ["path"] * 9 and phases[9:] and set(phases[9:]) == {"settle"}
    assert "3.4 cm from the goal" in run.stdout


def test_a_goal_the_straight_path_cannot_settle_into_is_reached_along_the_reach_map(tmp_path):
    # 20 cm sideways: straight there, the right wrist and the left elbow stop at their limits 3 cm short
    run, doc = _plan(tmp_path, "--goal", "0.2", "0.62")
    assert run.returncode == 0, run.stderr
    assert doc["reached"] and doc["final_error"] <= doc["goal_tolerance"] and doc["binding"] == []
    assert "reached" in run.stdout


def test_a_bad_goal_is_refused_with_its_reason_and_nothing_written(tmp_path):
    run, doc = _plan(tmp_path, "--goal", "nan", "1.0")
    assert run.returncode == 2 and "two finite numbers" in run.stderr and doc == {}
