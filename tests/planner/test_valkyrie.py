"""Valkyrie's scene (assets/scenes/valkyrie.toml), planned in 3D and checked from plan.json's numbers with Pinocchio.

The first run compiles the 3D NLPs' derivatives (~3 min each on two cores; planner.nlp.compiled caches them).
"""

import dataclasses
import json

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from planner.errors import SceneError
from planner.physics import ACTIVE_FORCE, statics, torque
from planner.planning import Phase
from planner.report import plan_document
from tests.planners import fresh

pytestmark = pytest.mark.valkyrie

pytest.importorskip("rtbdata", reason="Valkyrie's URDF comes with the optional extra: pip install '.[valkyrie]'")

from planner.scene import load_scene  # noqa: E402
from planner.world import load_world  # noqa: E402


@pytest.fixture(scope="module")
def path_doc(valkyrie_planner):
    planner = fresh(valkyrie_planner)
    return plan_document(planner.world, planner.options, planner.plan())


def _dist(a, b):
    return float(np.linalg.norm(np.asarray(a) - np.asarray(b)))


def _rim_phi(c, q, robot, data):
    """φ from scratch: the rim's 20 000 points against the forearm's axis at q, less ρ."""
    pin.forwardKinematics(robot.model, data, np.asarray(q))
    M = data.oMi[c.joint]
    a, b = M.act(c.segment_local[0]), M.act(c.segment_local[1])
    u = (b - a) / np.linalg.norm(b - a)
    ang = np.linspace(0, 2 * np.pi, 20_000, endpoint=False)
    w = c.center + c.port_radius * (np.outer(np.cos(ang), c.e1) + np.outer(np.sin(ang), c.e2)) - a
    return float(np.sqrt(np.min(np.einsum("ij,ij->i", w, w) - (w @ u) ** 2))) - c.radius, u


def test_the_scene_is_valkyries_own(valkyrie):
    scene, robot = valkyrie.scene, valkyrie.robot
    assert robot.nq == 14 and not robot.planar
    assert [c.name for c in valkyrie.candidates] == ["left_arm/left_port.rim", "right_arm/right_port.rim"]
    np.testing.assert_allclose(scene.support_polygon, robot.support_polygon)  # from the soles, not the scene file
    assert all(p.radius == pytest.approx(8 * 0.0254 / 2) for p in scene.ports.values())


def test_every_waypoint_of_the_path_is_solved_by_sqp(path_doc):
    assert path_doc["feasible"] and len(path_doc["joint_names"]) == 14
    assert [w["status"] for w in path_doc["waypoints"]] == ["solved"] * 9
    assert [w["solver"] for w in path_doc["waypoints"]] == ["sqp"] * 9


def test_the_fzmp_leaves_the_safe_circle_and_the_zmp_never_does(path_doc, valkyrie):
    robot, data = valkyrie.robot, valkyrie.robot.model.createData()
    c, r = np.array(path_doc["zmp_desired"]), path_doc["safe_radius"]
    g = np.array(path_doc["gravity"])
    fzmp = []
    for w in path_doc["waypoints"]:
        com = robot.com(data, np.array(w["q"]))  # Pinocchio's CoM, the locked body included
        terms = [(h["point"], -np.array(h["force"]), -np.array(h["moment"])) for h in w["hands"]]
        zmp = statics.zmp(com, path_doc["robot_mass"], g, terms + [(k["point"], k["force"], np.zeros(3)) for k in w["contacts"]])
        free = statics.zmp(com, path_doc["robot_mass"], g, terms)
        np.testing.assert_allclose(zmp, w["zmp"], atol=1e-9)
        np.testing.assert_allclose(free, w["fzmp"], atol=1e-9)
        assert _dist(zmp, c) <= r - path_doc["zmp_margin"] + 1e-6
        fzmp.append(_dist(free, c))
    assert fzmp[0] < r and max(fzmp) > r  # partway along, the bar alone would tip the robot over


def test_support_forces_only_where_phi_is_zero_and_normal_to_the_forearm(path_doc, valkyrie):
    robot, data = valkyrie.robot, valkyrie.robot.model.createData()
    leaning = 0
    for w in path_doc["waypoints"]:
        for c, k in zip(valkyrie.candidates, w["contacts"]):
            phi, u = _rim_phi(c, w["q"], robot, data)
            assert phi >= -1e-6 and k["gamma"] >= 0.0
            assert phi == pytest.approx(k["phi"], abs=1e-8)
            f = np.array(k["force"])
            assert np.linalg.norm(f) == pytest.approx(k["gamma"], abs=1e-9)
            if k["gamma"] > ACTIVE_FORCE:
                leaning += 1
                assert abs(phi) <= 1e-6
                assert abs(f @ u) <= 1e-9 * k["gamma"]  # frictionless: normal to the forearm's axis
                assert f @ (c.center - np.array(k["env_point"])) > 0  # from the rim, towards the port's centre
    assert leaning >= 2


def test_torque_limits_hold_and_tau_is_the_equilibrium_with_gravity(path_doc, valkyrie):
    """plan.json's τ = τ_g + τ_S + τ_h from its own numbers: the equilibrium, the default."""
    assert path_doc["controller"] == "equilibrium"
    robot = valkyrie.robot
    model, data = robot.model, robot.model.createData()
    for w in path_doc["waypoints"]:
        q = np.array(w["q"])
        pin.computeJointJacobians(model, data, q)
        pin.framesForwardKinematics(model, data, q)
        J_hands = [pin.getFrameJacobian(model, data, robot.frame_id(h["frame"]), pin.LOCAL_WORLD_ALIGNED) for h in w["hands"]]
        tau_h = torque.object_torque(J_hands, [np.array(h["force"] + h["moment"]) for h in w["hands"]])
        tau_s = np.zeros(robot.nq)
        for k in w["contacts"]:
            joint = robot.link_joint(k["link"])
            J6 = pin.getJointJacobian(model, data, joint, pin.LOCAL_WORLD_ALIGNED)
            J = J6[:3] - pin.skew(np.array(k["point"]) - data.oMi[joint].translation) @ J6[3:]
            tau_s += J.T @ (-np.array(k["force"]))
        tau_g = pin.computeGeneralizedGravity(model, data, q)
        np.testing.assert_allclose(w["tau_gravity"], tau_g, atol=1e-9)
        np.testing.assert_allclose(w["tau"], tau_g + tau_s + tau_h, atol=1e-9)
        assert np.all(np.abs(w["tau"]) <= np.array(path_doc["effort_limit"]) + 1e-6)


def test_the_nlps_torque_rows_are_the_streamed_torque_exactly(path_doc, valkyrie):
    """The solver's own torque (casadi) is the check's (Pinocchio) to 1e-9 N·m."""
    nlp = valkyrie.nlp
    lay = nlp.layout
    rows = [i for i, name in enumerate(nlp.row_names) if name.startswith("torque limit")]
    limit = valkyrie.robot.effort_limit
    for w in path_doc["waypoints"]:
        q, gamma = np.array(w["q"]), np.array([k["gamma"] for k in w["contacts"]])
        x = nlp.start_x(q, gamma)  # δθ = 0 at θ = q, each ψ at its rim point nearest the forearm
        mode = tuple(bool(g > ACTIVE_FORCE) for g in gamma)
        g = nlp.rows(x, q, np.array(w["object"]["desired"][:2]), mode=mode)
        np.testing.assert_allclose(g[rows] * limit, w["tau"], atol=1e-9)
        assert x[lay.own].shape == (2,)


def test_a_goal_within_reach_is_reached(valkyrie):
    plan = valkyrie.plan_goal(valkyrie.scene.object_start + [0.0, 0.15])
    assert plan.feasible and plan.reached and plan.final_error <= valkyrie.scene.goal_tolerance
    assert Phase.SETTLE in [w.phase for w in plan.waypoints] and plan.binding == ()
    assert max(w.gamma.max() for w in plan.waypoints) > 1.0  # it leans to get there


def test_the_40_cm_goal_ends_at_its_closest_point_with_the_limit_named(valkyrie):
    """As `glovebox plan --goal 0 0.8` plans it: a planner fresh from start-up."""
    planner = valkyrie
    plan = planner.plan_goal(planner.scene.object_start + [0.0, 0.40])
    assert plan.feasible and not plan.reached
    assert 0.23 <= plan.final_error <= 0.26 and 0.54 <= plan.closest[1] <= 0.57  # ~15 cm of the 40
    assert plan.binding and plan.binding[0].rule != "reach"  # the arms alone would go on: the ports hold it back
    assert "rim" in plan.shortfall
    errors = [w.evaluation.object_error for w in plan.waypoints if w.phase == Phase.SETTLE]
    assert all(b < a for a, b in zip(errors, errors[1:]))


def test_after_other_plans_the_40_cm_goal_still_ends_safe_and_names_its_limit(valkyrie):
    # qpOASES hot-starts each QP from the last, and the mode-fixed QPs are not convex: the
    # same goal after other plans may take another branch (measured: one forearm engages
    # first, and the bar ends at y = 0.50 instead of 0.55). It is still safe and says why.
    valkyrie.plan_goal(valkyrie.scene.object_start + [0.0, 0.15])
    plan = valkyrie.plan_goal(valkyrie.scene.object_start + [0.0, 0.40])
    assert plan.feasible and not plan.reached and plan.final_error <= 0.31
    assert plan.binding and plan.binding[0].rule != "reach"


def test_the_40_cm_path_has_no_solution_past_the_reach(valkyrie):
    path = valkyrie.scene.object_start + np.linspace(0, 1, 9)[:, None] * np.array([0.0, 0.40])
    plan = valkyrie.plan(path)
    assert [w.solved for w in plan.waypoints] == [True] * 6 + [False] * 3


def test_cli_plans_the_valkyrie_scene(tmp_path, capsys):
    from glovebox.cli import main

    assert main(["plan", "--scene", "valkyrie", "--out", str(tmp_path)]) == 0
    doc = json.loads((tmp_path / "plan.json").read_text())
    assert doc["robot"] == "assets/robots/valkyrie.toml" and len(doc["joint_names"]) == 14
    assert len(doc["waypoints"][0]["q"]) == 14 and len(doc["waypoints"][0]["contacts"]) == 2
    for name in ("configurations.png", "zmp.png", "forces.png"):
        assert (tmp_path / name).stat().st_size > 10_000
    assert "FZMP" in capsys.readouterr().out


def test_the_standard_standing_port_height_has_no_start_grasp():
    scene = load_scene("valkyrie")
    ports = {k: dataclasses.replace(p, center_z=1.32) for k, p in scene.ports.items()}
    with pytest.raises(SceneError, match="no configuration holds the bar"):
        load_world(dataclasses.replace(scene, ports=ports, object_height=1.34))


def test_the_kinematics_and_phi_of_the_nlp_are_pinocchios(valkyrie):
    """φ of the NLP's casadi chain, at random configurations near the start, against the rim's points from Pinocchio."""
    robot, nlp = valkyrie.robot, valkyrie.nlp
    data = robot.model.createData()
    rng = np.random.default_rng(2)
    for _ in range(10):
        q = np.clip(valkyrie.q_start + rng.normal(0, 0.05, robot.nq), robot.q_min, robot.q_max)
        phi = nlp.phi(nlp.start_x(q), q)
        for k, c in enumerate(valkyrie.candidates):
            assert phi[k] == pytest.approx(_rim_phi(c, q, robot, data)[0], abs=1e-8)
    assert isinstance(nlp.x, ca.SX)
