import numpy as np
import pytest

from planner.errors import SceneError
from planner.nlp import initial_configuration
from planner.scene import load_scene

PAPER = load_scene("paper").path.read_text()


def _write(tmp_path, text):
    path = tmp_path / "s.toml"
    path.write_text(text)
    return path


def test_paper_scene_values(scene):
    assert scene.object_mass == 12.0
    np.testing.assert_allclose(scene.object_wrench, [0, 10, 117.72, 0, 0, 0])
    assert scene.safe_radius == 0.15 and scene.object_tolerance == 0.1
    assert (scene.weights.object, scene.weights.motion, scene.weights.slack) == (1e3, 1e2, 1e6)
    path = scene.path_xy()
    assert len(path) == 9
    np.testing.assert_allclose(path[-1] - path[0], [0, 0.4])


def test_unknown_scene_names_the_known_ones():
    with pytest.raises(SceneError, match="known scenes: paper"):
        load_scene("nope")


def test_bad_toml(tmp_path):
    with pytest.raises(SceneError, match="not valid TOML"):
        load_scene(_write(tmp_path, "robot = ["))


def test_missing_key_is_named(tmp_path):
    with pytest.raises(SceneError, match="missing key 'safe_radius'"):
        load_scene(_write(tmp_path, PAPER.replace("safe_radius = 0.15", "")))


def test_nan_and_negative_are_refused(tmp_path):
    with pytest.raises(SceneError, match="object.mass must be a finite number"):
        load_scene(_write(tmp_path, PAPER.replace("mass = 12.0", "mass = nan")))
    with pytest.raises(SceneError, match="safe_radius must be > 0"):
        load_scene(_write(tmp_path, PAPER.replace("safe_radius = 0.15", "safe_radius = -0.15")))


def test_clockwise_polygon_is_refused(tmp_path):
    text = PAPER.replace(
        "[[-0.23, -0.16], [0.23, -0.16], [0.23, 0.16], [-0.23, 0.16]]",
        "[[-0.23, 0.16], [0.23, 0.16], [0.23, -0.16], [-0.23, -0.16]]",
    )
    with pytest.raises(SceneError, match="counter-clockwise"):
        load_scene(_write(tmp_path, text))


def test_unreachable_start_is_a_scene_error(tmp_path, robot):
    scene = load_scene(_write(tmp_path, PAPER.replace("start = [0.0, 0.62]", "start = [0.0, 1.60]")))
    with pytest.raises(SceneError, match="no configuration holds the bar"):
        initial_configuration(robot, scene)


def test_margin_must_leave_a_circle(tmp_path):
    with pytest.raises(SceneError, match=r"zmp_margin \(0.2\) must be smaller than safe_radius \(0.15\)"):
        load_scene(_write(tmp_path, PAPER.replace("zmp_margin = 0.005", "zmp_margin = 0.2")))
