import casadi as ca
import numpy as np
import pinocchio as pin

from planner.model import Kinematics


def test_frames_jacobians_and_com_match_pinocchio(robot):
    q = ca.SX.sym("q", robot.nq)
    kin = Kinematics(robot, q)
    model = robot.model
    data = model.createData()
    frames = [f for f in range(model.nframes) if model.frames[f].parentJoint > 0]
    outs = []
    for f in frames:
        placement = kin.frame(f)
        outs += [placement.p, placement.R, kin.jacobian(model.frames[f].parentJoint, placement.p)]
    fun = ca.Function("fk", [q], outs + [kin.com()])
    rng = np.random.default_rng(0)
    for _ in range(20):
        qn = rng.uniform(robot.q_min, robot.q_max)
        values = [np.asarray(v) for v in fun(qn)]
        pin.framesForwardKinematics(model, data, qn)
        pin.computeJointJacobians(model, data, qn)
        for i, f in enumerate(frames):
            p, R, J = values[3 * i : 3 * i + 3]
            np.testing.assert_allclose(p.ravel(), data.oMf[f].translation, atol=1e-10)
            np.testing.assert_allclose(R, data.oMf[f].rotation, atol=1e-10)
            np.testing.assert_allclose(J, pin.getFrameJacobian(model, data, f, pin.LOCAL_WORLD_ALIGNED), atol=1e-10)
        np.testing.assert_allclose(values[-1].ravel(), robot.com(data, qn), atol=1e-10)
