"""The bridge on Valkyrie's 3D model: the simulated robot reads the planned rim forces back, and every check holds."""

import msgspec
import numpy as np
import pytest

pytestmark = pytest.mark.valkyrie

pytest.importorskip("rtbdata", reason="Valkyrie's URDF comes with the optional extra: pip install '.[valkyrie]'")

from bridge.sim import SimRobot  # noqa: E402
from bridge.verify import PlanRefused, Verifier  # noqa: E402
from planner.nlp import Options  # noqa: E402
from planner.physics import Controller  # noqa: E402
from planner.planning import Planner, interpolate, stream_length, stream_phase  # noqa: E402
from planner_service.config import PlannerConfig  # noqa: E402
from planner_service.service import preview  # noqa: E402
from tests.bridge.lies import assert_tipping_lies_refused, stream_with_lies  # noqa: E402
from tests.planners import fresh  # noqa: E402
from wire import schema  # noqa: E402


@pytest.fixture(scope="module")
def goal_plan(valkyrie_planner):
    """A plan to a goal 10 cm forward and 5 cm to the right: path and settle, leaning on the rims."""
    valkyrie = fresh(valkyrie_planner)
    plan = valkyrie.plan_goal(valkyrie.scene.object_start + [0.05, 0.10])
    assert plan.feasible and max(w.gamma.max() for w in plan.waypoints) > 1.0
    return plan


@pytest.fixture(scope="module")
def genuine(valkyrie_planner, goal_plan):
    return preview("v1", 1, goal_plan, np.zeros(len(valkyrie_planner.candidates)), valkyrie_planner, PlannerConfig())


def test_the_simulated_robot_reads_the_planned_rim_forces_back(valkyrie, goal_plan):
    ctrl = Controller(valkyrie.robot, valkyrie.scene, valkyrie.candidates)
    sim = SimRobot(valkyrie.robot, valkyrie.scene, valkyrie.candidates, valkyrie.q_start)
    for w in goal_plan.waypoints:
        sim.command(w.q, ctrl(w.q, w.gamma))
        m = sim.measure()
        # NNLS on Eq. 10 backwards, τ − τ_g − N_S τ_h = J_Sᵀ f_S, over the forearms on their rims
        np.testing.assert_allclose(m.gamma, w.gamma, atol=1e-6)
        np.testing.assert_allclose(m.zmp, w.evaluation.zmp, atol=1e-6)
        np.testing.assert_allclose(m.fzmp, w.evaluation.fzmp, atol=1e-9)
        assert m.contact_points.shape == (2, 3) and m.hands.shape == (2, 3)


def test_a_heavier_bar_than_planned_pushes_the_zmp_out(valkyrie, goal_plan):
    ctrl = Controller(valkyrie.robot, valkyrie.scene, valkyrie.candidates)
    sim = SimRobot(valkyrie.robot, valkyrie.scene, valkyrie.candidates, valkyrie.q_start, bar_mass=40.0)
    w = goal_plan.waypoints[-1]
    sim.command(w.q, ctrl(w.q, w.gamma))
    assert np.linalg.norm(sim.measure().zmp - valkyrie.scene.zmp_desired) > valkyrie.scene.safe_radius


def test_a_genuine_valkyrie_plan_is_derived_as_planned(genuine, valkyrie):
    verifier = Verifier(valkyrie.world)
    v = verifier.verify(genuine, "d" * 64)
    assert v.path.shape == (len(genuine.waypoints) + 1, 14) and v.max_zmp <= valkyrie.scene.safe_radius
    # the wrists' 1 rad/s is Valkyrie's slowest limit; at 0.5 s a segment the plan keeps under it
    assert 0.0 < v.peak_velocity < 1.0
    ctrl = Controller(valkyrie.robot, valkyrie.scene, valkyrie.candidates)
    worst = 0.0
    for seq in range(0, stream_length(genuine.rate_hz, v.durations) + 1, 7):
        phase = stream_phase(seq, genuine.rate_hz, v.durations)
        tau = ctrl(interpolate(v.path, phase), interpolate(v.gamma, phase))
        worst = max(worst, float(np.max(np.abs(tau - v.tau_at(phase)))))
    # N·m between the bridge's samples and Eq. 10 at the stream's own (q, γ); the command tolerance is 10% + 1 N·m
    assert worst < 1.0, worst


def _with(msg, index, **arrays):
    wps = list(msg.waypoints)
    wps[index] = msgspec.structs.replace(wps[index], **{k: schema.pack(v) for k, v in arrays.items()})
    return msgspec.structs.replace(msg, waypoints=wps)


def _refused(valkyrie, msg) -> PlanRefused:
    with pytest.raises(PlanRefused) as info:
        Verifier(valkyrie.world).verify(msg, "d" * 64)
    return info.value


def test_a_plan_whose_zmp_leaves_the_circle_is_refused(genuine, valkyrie):
    last = len(genuine.waypoints) - 1
    err = _refused(valkyrie, _with(genuine, last, gamma=np.zeros(2), contact_forces=np.zeros((2, 3))))
    assert err.rule == "zmp" and f"waypoint {genuine.waypoints[last].index}" in str(err)


def test_a_forearm_pushed_through_its_rim_or_the_wall_is_refused(genuine, valkyrie):
    q = schema.unpack(genuine.waypoints[2].q, 14).copy()
    q[valkyrie.robot.joint_names.index("leftShoulderYaw")] += 0.3  # swings the left forearm into its rim
    err = _refused(valkyrie, _with(genuine, 2, q=q))
    assert err.rule in ("support", "grasp") and "waypoint 2" in str(err)


def test_a_plan_that_drops_the_bar_is_refused(genuine, valkyrie):
    q = schema.unpack(genuine.waypoints[1].q, 14).copy()
    q[valkyrie.robot.joint_names.index("leftWristRoll")] += 0.01  # turns the left grasp alone: the weld breaks
    err = _refused(valkyrie, _with(genuine, 1, q=q))
    assert err.rule == "grasp" and "off their grasp" in str(err)


def test_a_support_away_from_its_rim_is_refused(genuine, valkyrie):
    err = _refused(valkyrie, _with(genuine, 1, gamma=np.array([10.0, 0.0])))  # waypoint 1: the forearm 2 mm off its rim
    assert err.rule == "support" and "from its edge" in str(err)


def _streamed_zmp(valkyrie, plan, rate_hz: float = 500.0) -> float:
    """m: the largest ZMP distance the simulated robot measures along the stream of `plan`, command by command."""
    ctrl = Controller(valkyrie.robot, valkyrie.scene, valkyrie.candidates)
    sim = SimRobot(valkyrie.robot, valkyrie.scene, valkyrie.candidates, plan.start)
    qs, gs = plan.points
    durations = np.full(len(qs) - 1, 0.5)
    worst = 0.0
    for seq in range(stream_length(rate_hz, durations)):
        phase = stream_phase(seq, rate_hz, durations)
        q, g = interpolate(qs, phase), interpolate(gs, phase)
        sim.command(q, ctrl(q, g))
        worst = max(worst, float(np.linalg.norm(sim.measure().zmp - valkyrie.scene.zmp_desired)))
    return worst


#: goals (m from the bar's start) that lean on the rims, up to ~700 N, from the wide-goal grid and the 40 cm one
LEANING = [(0.0, 0.12), (0.05, 0.10), (0.0, 0.15), (0.0, 0.225), (0.05, 0.225), (-0.10, 0.3125), (0.0, 0.40)]


@pytest.mark.parametrize("goal", LEANING)
def test_between_waypoints_the_measured_zmp_stays_inside_the_circle(valkyrie, goal):
    """Each waypoint holds; so must the stream between them, command by command through the simulated
    robot, where a forearm not yet on its rim carries nothing (12 cm forward, unbridged, reached
    0.0736 m against r_s = 0.07 and faulted the bridge)."""
    plan = valkyrie.plan_goal(valkyrie.scene.object_start + np.array(goal))
    assert plan.feasible, plan.reason
    assert _streamed_zmp(valkyrie, plan) <= valkyrie.scene.safe_radius


def test_a_plan_that_leans_only_at_its_waypoints_is_refused(valkyrie):
    """The plan the planner made before it checked its stream (12 cm forward): every waypoint holds,
    but the forearms reach their rims only at the waypoint that loads them, and between the two
    the bar's weight is on no rim (the ZMP at 0.0736 m, against r_s = 0.07)."""
    raw = Planner(valkyrie.world, Options(solver="sqp"))
    raw.bridged = lambda plan, truncate=True: plan
    plan = raw.plan_goal(valkyrie.scene.object_start + [0.0, 0.12])
    assert plan.feasible and max(w.gamma.max() for w in plan.waypoints) > 1.0
    msg = preview("v2", 2, plan, np.zeros(len(valkyrie.candidates)), raw, PlannerConfig())
    with pytest.raises(PlanRefused, match="between points .* the ZMP is .* not there") as e:
        Verifier(valkyrie.world).verify(msg, "d")
    assert e.value.rule == "zmp-between"


def test_a_command_within_the_tolerances_that_would_tip_valkyrie_is_refused(valkyrie):
    """22.5 cm forward, leaning on both rims (up to 254 N): 0.015 rad on the left shoulder, within every
    tolerance, shifts the forearms' load and puts the ZMP past r_s = 0.07 (0.0703-0.0719 m, measured)."""
    plan = valkyrie.plan_goal(valkyrie.scene.object_start + np.array([0.0, 0.225]))
    msg = preview("v3", 3, plan, np.zeros(len(valkyrie.candidates)), valkyrie, PlannerConfig())
    result = stream_with_lies(valkyrie.world, Verifier(valkyrie.world).verify(msg, "d" * 64), every=300, from_phase=2.0)
    assert_tipping_lies_refused(result)
    assert max(lie[4] for lie in result["lies"]) > valkyrie.scene.safe_radius  # what one of them would have done
