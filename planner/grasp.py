"""The initial grasp: the configuration that holds the bar at its start pose.

The paper starts "with the robot grasping the bar at both ends" and gives no
configuration; we find it by inverse kinematics, nearest the scene's rough posture:
    minimise ‖q − q_posture‖²  s.t.  palm_i = bar end i,  and the NLP's geometric
    constraints (φ ≥ 0, contact on link, wall, joint limits).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from planner import contact
from planner.errors import SceneError
from planner.kinematics import Kinematics
from planner.model import Robot
from planner.nlp import constraints
from planner.scene import Scene

#: clearance kept at the start between a link and each port edge it does not rest on (m)
START_CLEARANCE = 0.005


def initial_configuration(robot: Robot, scene: Scene) -> np.ndarray:
    posture = np.concatenate([arm.posture for arm in scene.arms])
    if posture.size != robot.nq:
        raise SceneError(f"{scene.path.name}: the arms' postures give {posture.size} angles, the URDF has {robot.nq} joints")
    # the sides of the edges are read at the rough posture, which must already thread the ports
    candidates = contact.candidates(robot, scene, posture)
    chains = constraints.arm_chains(robot, scene, candidates)
    q = ca.SX.sym("q", robot.nq)
    kin = Kinematics(robot, q)
    cons = constraints.Constraint()
    z = robot.arm_height
    center = np.array([*scene.object_start, z])
    half = np.array([scene.object_length / 2, 0.0, 0.0])
    for chain, end in zip(chains, (center - half, center + half)):
        palm = kin.frame(chain.palm).p
        for i in range(2):
            cons.add(palm[i] - end[i], 0.0, 0.0, "grasp")
    rests = {f"{a.name}_arm/{a.port}_port.{a.rests_on}" for a in scene.arms if a.rests_on}
    for c, geo in zip(candidates, constraints.contact_rows(kin, candidates, None)):
        if c.name in rests:
            cons.add(geo.phi, 0.0, 0.0, f"{c.name} rests on its edge")
        else:
            cons.add(geo.phi, START_CLEARANCE, ca.inf, "clearance")
        cons.add(geo.t, 0.0, 1.0, "contact on link")
    constraints.wall_rows(robot, scene, kin, chains, cons)
    solver = ca.nlpsol(
        "grasp_ik",
        "ipopt",
        {"x": q, "f": ca.sumsqr(q - posture), "g": ca.vertcat(*cons.rows)},
        {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes", "ipopt.tol": 1e-12, "ipopt.bound_relax_factor": 0.0},
    )
    sol = solver(x0=posture, lbx=robot.q_min, ubx=robot.q_max, lbg=cons.lb, ubg=cons.ub)
    if not solver.stats()["success"]:
        raise SceneError(
            f"{scene.path.name}: no configuration holds the bar at object.start {scene.object_start.tolist()} "
            f"with both forearms through their ports ({solver.stats()['return_status']}); move the bar or "
            "change the arms' posture"
        )
    return np.asarray(sol["x"]).ravel()
