"""The paper's experiment, checked from plan.json's numbers with Pinocchio."""

import json

import numpy as np
import pinocchio as pin
import pytest

from glovebox.cli import main
from planner.nlp import Options
from planner.physics import ACTIVE_FORCE, statics, torque
from planner.planning import Planner


def _dist(a, b):
    return float(np.linalg.norm(np.asarray(a) - np.asarray(b)))


def test_every_waypoint_is_solved(paper_plan):
    assert paper_plan["feasible"]
    assert [w["status"] for w in paper_plan["waypoints"]] == ["solved"] * 9


def test_sqp_solves_the_paper_path_without_the_fallback(paper_plan):
    assert paper_plan["solver"] == "sqp"
    assert [w["solver"] for w in paper_plan["waypoints"]] == ["sqp"] * 9


def test_sqp_and_ipopt_agree_on_the_paper_path(paper_plan, planner):
    # IPOPT solves the full NLP, where γᵀφ is only penalised, to its own tolerance:
    # the same motion (q within 1e-3 rad), and forces within 0.25 N (measured: 0.21 N
    # at waypoint 2, under 0.08 N elsewhere)
    ipopt = Planner(planner.world, Options(solver="ipopt")).plan().waypoints
    for w, v in zip(paper_plan["waypoints"], ipopt):
        np.testing.assert_allclose(w["q"], v.q, atol=1e-3)
        np.testing.assert_allclose([c["gamma"] for c in w["contacts"]], v.gamma, rtol=0.01, atol=0.25)


def test_zmp_recomputed_from_reported_forces_is_in_the_safe_circle(paper_plan, robot):
    data = robot.model.createData()
    g = np.array(paper_plan["gravity"])
    for w in paper_plan["waypoints"]:
        com = robot.com(data, np.array(w["q"]))
        terms = [(h["point"], -np.array(h["force"]), -np.array(h["moment"])) for h in w["hands"]]
        terms += [(c["point"], c["force"], np.zeros(3)) for c in w["contacts"]]
        zmp = statics.to_numpy(statics.zmp(com, paper_plan["robot_mass"], g, terms))
        np.testing.assert_allclose(zmp, w["zmp"], atol=1e-9)
        assert _dist(zmp, paper_plan["zmp_desired"]) <= paper_plan["safe_radius"] + 1e-6


def test_fzmp_leaves_the_circle_from_the_second_step(paper_plan):
    r = paper_plan["safe_radius"]
    dists = [_dist(w["fzmp"], paper_plan["zmp_desired"]) for w in paper_plan["waypoints"]]
    assert dists[0] <= r
    assert all(d > r for d in dists[1:])


def test_contacts_are_made_only_when_needed(paper_plan):
    """A waypoint leans exactly when its FZMP is outside the circle the planner keeps the ZMP in."""
    radius = paper_plan["safe_radius"] - paper_plan["zmp_margin"]
    centre = np.array(paper_plan["zmp_desired"])
    for w in paper_plan["waypoints"]:
        outside = np.linalg.norm(np.array(w["fzmp"]) - centre) > radius + 1e-6
        assert any(c["gamma"] > ACTIVE_FORCE for c in w["contacts"]) == outside, w["index"]
    arms = {c["arm"] for w in paper_plan["waypoints"] for c in w["contacts"] if c["gamma"] > 1.0}
    assert arms == {"left", "right"}


def test_object_error_within_tolerance(paper_plan):
    for w in paper_plan["waypoints"]:
        assert _dist(w["object"]["desired"], w["object"]["actual"]) <= paper_plan["object_tolerance"] + 1e-6


def test_complementarity_and_frictionless_normals(paper_plan):
    for w in paper_plan["waypoints"]:
        for c in w["contacts"]:
            assert c["phi"] >= -1e-6
            assert c["gamma"] >= 0.0
            assert c["gamma"] * c["phi"] <= 1e-4
            a, b = np.array(c["link_segment"])
            assert abs(np.dot(c["force"], (b - a) / np.linalg.norm(b - a))) <= 1e-9 * max(1.0, c["gamma"])
            assert np.linalg.norm(c["force"]) == pytest.approx(c["gamma"], abs=1e-9)


def test_torque_is_its_law_with_pinocchio_jacobians(paper_plan, robot):
    """τ = τ_S + N_S τ_h (Eq. 10, --controller paper) or τ_S + τ_h (the equilibrium), from plan.json's numbers."""
    model, data = robot.model, robot.model.createData()
    for w in paper_plan["waypoints"]:
        q = np.array(w["q"])
        pin.computeJointJacobians(model, data, q)
        pin.framesForwardKinematics(model, data, q)
        J_hands = [pin.getFrameJacobian(model, data, robot.frame_id(h["frame"]), pin.LOCAL_WORLD_ALIGNED) for h in w["hands"]]
        tau_h = torque.object_torque(J_hands, [np.array(h["force"] + h["moment"]) for h in w["hands"]])
        J_active, tau_s = [], np.zeros(robot.nq)
        for c in w["contacts"]:
            joint = robot.link_joint(c["link"])
            J6 = pin.getJointJacobian(model, data, joint, pin.LOCAL_WORLD_ALIGNED)
            J = J6[:3] - pin.skew(np.array(c["point"]) - data.oMi[joint].translation) @ J6[3:]
            tau_s += J.T @ (-np.array(c["force"]))
            if c["gamma"] > ACTIVE_FORCE:
                J_active.append(J)
        N = np.eye(robot.nq)
        if J_active and paper_plan["controller"] == "paper":
            JT = np.vstack(J_active).T
            N = N - JT @ np.linalg.pinv(JT)
        np.testing.assert_allclose(w["tau_object"], tau_h, atol=1e-9)
        np.testing.assert_allclose(w["tau_support"], tau_s, atol=1e-9)
        np.testing.assert_allclose(w["tau"], tau_s + N @ tau_h, atol=1e-9)
        assert np.all(np.abs(w["tau"]) <= np.array(paper_plan["effort_limit"]) + 1e-6)


def test_support_force_grows_with_distance(paper_plan):
    total = [sum(c["gamma"] for c in w["contacts"]) for w in paper_plan["waypoints"]]
    assert all(b >= a for a, b in zip(total[1:], total[2:]))


def test_unreachable_target_is_reported_failed(planner):
    path = np.array([planner.scene.object_start, planner.scene.object_start + [0.0, 0.8]])
    waypoints = planner.plan(path).waypoints
    assert waypoints[0].status == "solved"
    assert waypoints[1].status == "failed"
    assert "r_o" in waypoints[1].reason or "did not converge" in waypoints[1].reason


def test_nan_target_is_refused(planner):
    from planner.errors import PlanningError

    with pytest.raises(PlanningError, match="finite"):
        planner.plan(np.array([[0.0, np.nan]]))


def test_cli_writes_plan_and_figures(tmp_path, capsys):
    assert main(["plan", "--scene", "paper", "--solver", "ipopt", "--balance", "uniform", "--out", str(tmp_path)]) == 0
    doc = json.loads((tmp_path / "plan.json").read_text())
    assert doc["balance"] == "uniform" and doc["solver"] == "ipopt"
    assert doc["urdf"] == "assets/robots/valkyrie_planar.urdf"
    for name in ("configurations.png", "zmp.png", "forces.png"):
        assert (tmp_path / name).stat().st_size > 10_000
    assert "FZMP" in capsys.readouterr().out


def test_cli_bad_scene_is_a_clear_error(tmp_path, capsys):
    assert main(["plan", "--scene", "missing", "--out", str(tmp_path)]) == 2
    assert "known scenes" in capsys.readouterr().err


def _heavier(tmp_path, mass: float):
    """The paper scene with a heavier bar, as a scene file the CLI can read too."""
    from assets import SCENES

    text = (SCENES / "paper.toml").read_text()
    assert "\nmass = 12.0 " in text
    path = tmp_path / f"heavy{mass:g}.toml"
    path.write_text(text.replace("\nmass = 12.0 ", f"\nmass = {mass} "))
    return path


def _rest_zmp(world) -> float:
    """m from the centre: the ZMP of the start at rest, from the forces alone, without the planner's
    statics. Leaning on nothing, the robot feels its weight at its centre of mass and −h_o (the scene's
    drive force less the bar's weight) at the bar, the palms' midpoint from Pinocchio; the floor's
    reaction has no moment about the ZMP: p = Σ (r_xy F_z − r_z F_xy) / Σ F_z."""
    robot, scene = world.robot, world.scene
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, world.q_start)
    bar = np.mean([data.oMf[robot.model.getFrameId(arm.palm)].translation for arm in scene.arms], axis=0)
    com = robot.com(robot.model.createData(), world.q_start)
    forces = [(com, robot.mass * np.asarray(scene.gravity)), (bar, -scene.wrench_for(scene.object_mass)[:3])]
    fz = sum(f[2] for _, f in forces)
    zmp = sum(r[:2] * f[2] - r[2] * f[:2] for r, f in forces) / fz
    return float(np.linalg.norm(zmp - np.asarray(scene.zmp_desired)[:2]))


@pytest.mark.parametrize("mass, lean", [(24.0, True), (250.0, False)])
def test_a_start_outside_the_safe_circle_is_refused_with_the_lean_it_needs(tmp_path, capsys, mass, lean):
    from planner.errors import StartUnsafe
    from planner.world import load_world

    path = _heavier(tmp_path, mass)
    world = load_world(path)
    at_rest = _rest_zmp(world)
    assert at_rest > world.scene.safe_radius  # the case itself: the start tips before any lean
    planner = Planner(world)
    for ask in (lambda: planner.plan(), lambda: planner.plan_goal(world.scene.object_start + [0.1, 0.2])):
        with pytest.raises(StartUnsafe) as err:
            ask()
        said = str(err.value)
        assert "\n" not in said
        assert f"its ZMP is {at_rest:.4f} m from the centre" in said
        if lean:  # the lean the paper's path itself takes first: both inner edges
            assert "a lean at the start holds it (left_arm/left_port.right_edge" in said
            assert "right_arm/right_port.left_edge" in said
        else:
            assert "no lean at the start holds it" in said and "lighten the bar" in said
    assert main(["plan", "--scene", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "the start is unsafe" in err[0]
    assert not (tmp_path / "out" / "plan.json").exists()  # no plan of copies to misread
