"""Valkyrie reduced from rtb-data's val_description (planner.model.reduced): every number from the URDF."""

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from assets import ROBOTS
from planner.errors import ModelError
from planner.model import Kinematics, load_robot
from planner.scene import centroid, inscribed_radius

pytest.importorskip("rtbdata", reason="Valkyrie's URDF comes with the optional extra: pip install '.[valkyrie]'")

ARM = ["ShoulderPitch", "ShoulderRoll", "ShoulderYaw", "ElbowPitch", "ForearmYaw", "WristRoll", "WristPitch"]


@pytest.fixture(scope="module")
def valkyrie(valkyrie_world):
    """The reduction as the world loads it (`load_robot` of assets/robots/valkyrie.toml)."""
    return valkyrie_world.robot


def test_the_reduced_robot_keeps_the_arms_and_the_whole_mass(valkyrie):
    assert valkyrie.joint_names == [f"{s}{j}" for s in ("left", "right") for j in ARM]
    assert not valkyrie.planar
    assert valkyrie.mass == pytest.approx(135.8996, abs=1e-4)  # the full URDF's, locked bodies in the universe
    assert valkyrie.effort_limit.tolist() == [190, 190, 65, 65, 26, 14, 14] * 2


def test_the_soles_lie_flat_and_centred(valkyrie):
    poly = valkyrie.support_polygon
    np.testing.assert_allclose(centroid(poly), [0.0, 0.0], atol=1e-12)
    # one sole's length deep (y: forward), both feet wide (x: to the right)
    np.testing.assert_allclose(np.ptp(poly, axis=0), [0.4354, 0.27], atol=1e-4)
    assert inscribed_radius(poly, np.zeros(2)) == pytest.approx(0.135)


def test_forearm_capsule_from_the_axis_and_the_mesh(valkyrie):
    for side in ("left", "right"):
        link = f"{side}ForearmLink"
        a, b = valkyrie.link_segment_local(link)
        assert np.linalg.norm(b - a) == pytest.approx(0.2871)
        # the WristRoll origin lies on the ForearmYaw axis (y): the forearm rolls about its own axis
        np.testing.assert_allclose(np.abs(b / np.linalg.norm(b)), [0, 1, 0], atol=1e-12)
        assert valkyrie.radius(link) == pytest.approx(0.0691, abs=1e-4)
        np.testing.assert_allclose(valkyrie.span(link), [0.0567, 0.2698], atol=1e-4)


def test_facing_forward_left_arm_on_the_left(valkyrie):
    data = valkyrie.model.createData()
    q = np.zeros(valkyrie.nq)
    # shoulder roll to its limit (the arms down at the sides), then pitch −90°
    q[valkyrie.joint_names.index("leftShoulderRoll")], q[valkyrie.joint_names.index("rightShoulderRoll")] = -1.5, 1.5
    q[valkyrie.joint_names.index("leftShoulderPitch")] = q[valkyrie.joint_names.index("rightShoulderPitch")] = -np.pi / 2
    pin.framesForwardKinematics(valkyrie.model, data, q)
    left, right = (data.oMf[valkyrie.frame_id(f"{s}Grasp")].translation for s in ("left", "right"))
    assert left[0] < -0.2 and right[0] > 0.2  # x to the robot's right
    assert left[1] > 0.5 and right[1] > 0.5  # the arms point forward, +y


def test_casadi_kinematics_match_pinocchio_to_1e_10(valkyrie):
    model, data = valkyrie.model, valkyrie.model.createData()
    q = ca.SX.sym("q", valkyrie.nq)
    kin = Kinematics(valkyrie, q)
    frames = [valkyrie.frame_id(f"{s}{f}") for s in ("left", "right") for f in ("Grasp", "ForearmLink")]
    outs = []
    for f in frames:
        M = kin.frame(f)
        outs += [M.p, M.R, kin.jacobian(model.frames[f].parentJoint, M.p)]
    fun = ca.Function("fk", [q], [*outs, kin.com(), kin.gravity_torque([0, 0, -9.81])])
    rng = np.random.default_rng(0)
    for _ in range(20):
        qn = rng.uniform(valkyrie.q_min, valkyrie.q_max)
        values = [np.asarray(v) for v in fun(qn)]
        pin.framesForwardKinematics(model, data, qn)
        pin.computeJointJacobians(model, data, qn)
        for i, f in enumerate(frames):
            p, R, J = values[3 * i : 3 * i + 3]
            np.testing.assert_allclose(p.ravel(), data.oMf[f].translation, atol=1e-10)
            np.testing.assert_allclose(R, data.oMf[f].rotation, atol=1e-10)
            np.testing.assert_allclose(J, pin.getFrameJacobian(model, data, f, pin.LOCAL_WORLD_ALIGNED), atol=1e-10)
        np.testing.assert_allclose(values[-2].ravel(), valkyrie.com(data, qn), atol=1e-10)
        np.testing.assert_allclose(values[-1].ravel(), pin.computeGeneralizedGravity(model, data, qn), atol=1e-10)


def test_a_missing_package_says_what_to_install(tmp_path):
    spec = (ROBOTS / "valkyrie.toml").read_text().replace('package = "rtbdata"', 'package = "no_such_package"')
    path = tmp_path / "v.toml"
    path.write_text(spec)
    with pytest.raises(ModelError, match=r"pip install '\.\[valkyrie\]'"):
        load_robot(path)
