import numpy as np
import pytest

from planner.errors import ModelError
from planner.model import load_robot


def test_urdf_is_the_papers_robot(robot):
    assert robot.nq == 8
    assert robot.mass == pytest.approx(54.0)
    assert robot.effort_limit.tolist() == [190, 65, 26, 14, 190, 65, 26, 14]


def test_arms_are_mirror_images(robot):
    import pinocchio as pin

    data = robot.model.createData()
    rng = np.random.default_rng(3)
    for _ in range(5):
        right = rng.uniform(robot.q_min[4:], robot.q_max[4:])
        q = np.concatenate([-right, right])
        pin.framesForwardKinematics(robot.model, data, q)
        left_palm = data.oMf[robot.frame_id("left_palm")].translation
        right_palm = data.oMf[robot.frame_id("right_palm")].translation
        np.testing.assert_allclose(left_palm * [-1, 1, 1], right_palm, atol=1e-12)
    assert robot.radius("left_forearm") == robot.radius("right_forearm")


def test_missing_urdf_is_a_clear_error(tmp_path):
    with pytest.raises(ModelError, match="does not exist"):
        load_robot(tmp_path / "nope.urdf")


def test_prismatic_joint_is_refused(tmp_path):
    urdf = tmp_path / "p.urdf"
    urdf.write_text(
        '<robot name="p"><link name="a"/><link name="b"/>'
        '<joint name="j" type="prismatic"><parent link="a"/><child link="b"/><axis xyz="1 0 0"/>'
        '<limit lower="0" upper="1" effort="1" velocity="1"/></joint></robot>'
    )
    with pytest.raises(ModelError, match="revolute joints only"):
        load_robot(urdf)
