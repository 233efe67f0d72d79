"""The grasp: the configuration that holds the bar at its start pose, and the hold it keeps.

The paper starts "with the robot grasping the bar at both ends" and gives no
configuration; we find it by inverse kinematics, nearest the scene's rough posture:
    minimise ‖q − q_posture‖²  s.t.  grasp point i = bar end i,  and the NLP's
    geometric constraints (φ ≥ 0 or resting, contact on the link, wall, joint limits).

For spatial arms (Valkyrie) the start also fixes how the hands hold the bar, which the
NLP's 6-D weld then keeps (`Grasp`): each grasp frame's z (the axis its fingers curl
about) along the bar, which is level and lateral (along x); the forearms through their
ports resting on the rims (φ = 0, unloaded), as a glovebox worker's do; and Eq. 10's
torques within the effort limits with no support (the start must hold the bar unaided).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin

from planner.errors import SceneError
from planner.model import Kinematics, Robot
from planner.nlp import constraints
from planner.physics import arm_chains, contact, statics
from planner.scene import Scene

#: clearance kept at the start between a link and each port edge it does not rest on (m)
START_CLEARANCE = 0.005


def initial_configuration(robot: Robot, scene: Scene, candidates: list | None = None) -> np.ndarray:
    """The start grasp (module docstring). Spatial arms need their rim `candidates`."""
    posture = np.concatenate([arm.posture for arm in scene.arms])
    if posture.size != robot.nq:
        raise SceneError(f"{scene.path.name}: the arms' postures give {posture.size} angles, the URDF has {robot.nq} joints")
    if not robot.planar:
        return _spatial(robot, scene, candidates, posture)
    # the sides of the edges are read at the rough posture, which must already thread the ports
    candidates = contact.candidates(robot, scene, posture)
    chains = arm_chains(robot, scene, candidates)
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


def _spatial(robot: Robot, scene: Scene, candidates: list, posture: np.ndarray) -> np.ndarray:
    """The start grasp of spatial arms: IPOPT over (q, ψ), the rim rows and Eq. 10 at γ = 0."""
    if scene.object_height is None or scene.object_radius is None:
        raise SceneError(f"{scene.path.name}: a spatial robot needs object.height and object.radius")
    chains = arm_chains(robot, scene, candidates)
    n, k = robot.nq, len(candidates)
    q, psi = ca.SX.sym("q", n), ca.SX.sym("psi", k)
    kin = Kinematics(robot, q)
    cons = constraints.Constraint()
    center = np.array([*scene.object_start, scene.object_height])
    half = np.array([scene.object_length / 2, 0.0, 0.0])
    for chain, end in zip(chains, (center - half, center + half)):
        frame = kin.frame(chain.palm)
        for i in range(3):
            cons.add(frame.p[i] - end[i], 0.0, 0.0, "grasp point at the bar's end")
        # the grip axis (the frame's z) along the bar: no forward and no vertical part
        cons.add(frame.R[1, 2], 0.0, 0.0, "grip axis along the bar")
        cons.add(frame.R[2, 2], 0.0, 0.0, "grip axis level")
    rests = {f"{a.name}_arm/{a.port}_port.{a.rests_on}" for a in scene.arms if a.rests_on}
    geos = constraints.contact_rows(kin, candidates, cons, psi)
    for c in candidates:
        phi_row = cons.names.index(f"phi {c.name}")
        if c.name in rests:
            cons.ub[phi_row] = 0.0  # resting: touching, unloaded
        else:
            cons.lb[phi_row] = START_CLEARANCE
    constraints.wall_rows(robot, scene, kin, chains, cons)
    hands = [kin.frame(chain.palm).p for chain in chains]
    h_c = statics.hand_wrenches(hands, (hands[0] + hands[1]) / 2, scene.object_wrench)
    unloaded = ca.DM.zeros(k)
    tau = constraints.eq10_symbolic(kin, robot, chains, candidates, geos, unloaded, h_c, unloaded, scene.gravity)["tau"]
    limit = robot.effort_limit
    for j in range(n):
        cons.add(tau[j] / limit[j], -1.0, 1.0, f"torque limit {robot.joint_names[j]}")
    solver = ca.nlpsol(
        "grasp_ik",
        "ipopt",
        {"x": ca.vertcat(q, psi), "f": ca.sumsqr(q - posture), "g": ca.vertcat(*cons.rows)},
        {
            "print_time": False,
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "ipopt.tol": 1e-12,
            "ipopt.bound_relax_factor": 0.0,
            "ipopt.max_iter": 3000,
        },
    )
    # ψ starts at the rim points nearest the forearms in the posture
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, posture)
    psi0 = [float(c.geometry(data.oMi[c.joint].rotation, data.oMi[c.joint].translation).psi) for c in candidates]
    lbx = np.concatenate([robot.q_min, np.full(k, -np.inf)])
    ubx = np.concatenate([robot.q_max, np.full(k, np.inf)])
    sol = solver(x0=np.concatenate([posture, psi0]), lbx=lbx, ubx=ubx, lbg=cons.lb, ubg=cons.ub)
    if not solver.stats()["success"]:
        raise SceneError(
            f"{scene.path.name}: no configuration holds the bar at object.start {scene.object_start.tolist()}, "
            f"height {scene.object_height} m, with both forearms through their ports and every torque within its "
            f"limit ({solver.stats()['return_status']}); move the bar, lighten it, or change the arms' posture"
        )
    return np.asarray(sol["x"]).ravel()[:n]
