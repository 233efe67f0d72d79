"""The bridge derives a plan with its own model: a genuine plan passes, and each lie is named."""

import dataclasses

import msgspec
import numpy as np
import pytest

from bridge.verify import PlanRefused, Verifier
from planner.physics import Controller
from planner.planning import interpolate, stream_length, stream_phase
from planner_service.config import PlannerConfig
from planner_service.service import preview
from tests.bridge.lies import assert_tipping_lies_refused, stream_with_lies
from tests.planners import fresh
from wire import schema


@pytest.fixture(scope="module")
def genuine(paper_planner):
    """The paper path as the planner service sends it: from the initial grasp, in no support."""
    planner = fresh(paper_planner)
    plan = planner.plan()
    return preview("p1", 1, plan, np.zeros(len(planner.candidates)), planner, PlannerConfig())


@pytest.fixture(scope="module")
def verifier(world):
    return Verifier(world)


def _with(msg: schema.Plan, index: int, **arrays) -> schema.Plan:
    """msg with waypoint `index`'s arrays replaced (numpy, packed here)."""
    wps = list(msg.waypoints)
    wps[index] = msgspec.structs.replace(wps[index], **{k: schema.pack(v) for k, v in arrays.items()})
    return msgspec.structs.replace(msg, waypoints=wps)


def test_a_genuine_plan_is_derived_as_planned(genuine, verifier, planner):
    v = verifier.verify(genuine, "d" * 64)
    assert v.path.shape == (10, 8) and v.max_zmp <= planner.scene.safe_radius
    assert 0.0 < v.peak_velocity < 1.0  # rad/s; Valkyrie's limits are 5-11.5
    # the reference the stream is held to, against Eq. 10 at the stream's own (q, γ), tick by tick
    ctrl = Controller(planner.robot, planner.scene, planner.candidates)
    worst = 0.0
    for seq in range(0, stream_length(genuine.rate_hz, v.durations) + 1, 7):
        phase = stream_phase(seq, genuine.rate_hz, v.durations)
        tau = ctrl(interpolate(v.path, phase), interpolate(v.gamma, phase))
        worst = max(worst, float(np.max(np.abs(tau - v.tau_at(phase)))))
    assert worst < 0.01, worst  # N·m; the command tolerance is 10% + 1 N·m


def _refused(verifier, msg) -> PlanRefused:
    with pytest.raises(PlanRefused) as info:
        verifier.verify(msg, "d" * 64)
    return info.value


def test_a_plan_whose_zmp_leaves_the_circle_is_refused(genuine, verifier, planner):
    # the far waypoint without its support: as its own forces say, the FZMP is the ZMP, outside r_s
    k = len(planner.candidates)
    lie = _with(genuine, 8, gamma=np.zeros(k), contact_forces=np.zeros((k, 3)))
    assert lie.feasible and lie.waypoints[8].status == "solved"
    err = _refused(verifier, lie)
    assert err.rule == "zmp" and "waypoint 8" in str(err) and "outside the safe circle r_s = 0.15" in str(err)


def test_a_plan_whose_torques_exceed_the_limits_is_refused(genuine, verifier, world):
    g = schema.unpack(genuine.waypoints[8].gamma, 4) * 30.0
    assert _refused(verifier, _with(genuine, 8, gamma=g)).rule == "support-force"  # 1234 N, over the scene's 300
    # with edges rated for it, what 30 times the force asks of the joints is refused
    rated = dataclasses.replace(world, scene=dataclasses.replace(world.scene, max_support_force=1e4))
    err = _refused(Verifier(rated), _with(genuine, 8, gamma=g))
    assert err.rule in ("torque", "zmp") and "waypoint 8" in str(err)


def test_a_support_away_from_its_edge_is_refused(genuine, verifier):
    g = np.zeros(4)
    g[0] = 10.0  # waypoint 0: the left arm is 5 mm clear of this edge
    err = _refused(verifier, _with(genuine, 0, gamma=g))
    assert err.rule == "support" and "from its edge" in str(err)


def test_a_plan_faster_than_the_urdf_allows_is_refused(genuine, verifier):
    err = _refused(verifier, msgspec.structs.replace(genuine, segment_s=0.005))
    assert err.rule == "velocity" and "exceeds its limit" in str(err)


def test_a_plan_outside_the_joint_limits_is_refused(genuine, verifier, robot):
    q = schema.unpack(genuine.waypoints[3].q, 8).copy()
    q[3] = robot.q_max[3] + 0.01
    err = _refused(verifier, _with(genuine, 3, q=q))
    assert err.rule == "joint-limit" and robot.joint_names[3] in str(err)


def test_a_plan_that_drops_the_bar_is_refused(genuine, verifier):
    q = schema.unpack(genuine.waypoints[3].q, 8).copy()
    q[0] += 0.01  # the left shoulder alone: the palms leave the bar's length
    err = _refused(verifier, _with(genuine, 3, q=q))
    assert err.rule in ("grasp", "support") and "waypoint 3" in str(err)


def test_a_plan_whose_torque_does_not_hold_its_supports_is_refused(genuine, verifier, world):
    """The paper's Eq. 10 in place of the equilibrium: N_S takes out of τ_h what a frictionless edge
    cannot carry, so the torque leans on the edges with other forces than the plan's γ."""
    paper = Controller(world.robot, world.scene, list(world.candidates), law="paper")
    n, k = world.robot.nq, len(world.candidates)
    wps = list(genuine.waypoints)
    i = max(range(len(wps)), key=lambda j: schema.unpack(wps[j].gamma, k).max())  # the most loaded
    q, gamma = schema.unpack(wps[i].q, n), schema.unpack(wps[i].gamma, k)
    wps[i] = msgspec.structs.replace(wps[i], tau=schema.pack(paper(q, gamma)))
    err = _refused(verifier, msgspec.structs.replace(genuine, waypoints=wps))
    assert err.rule == "statics" and f"waypoint {i}" in str(err) and "off the equilibrium" in str(err)
    # a squeeze of the bar between the hands holds the same supports: it is no lie
    B = Controller(world.robot, world.scene, list(world.candidates)).squeeze(q)
    squeezed = schema.unpack(genuine.waypoints[i].tau, n) + B @ np.array([5.0, 0.0, 0.0, 0.0, 0.0, 0.2])
    wps[i] = msgspec.structs.replace(wps[i], tau=schema.pack(squeezed))
    verifier.verify(msgspec.structs.replace(genuine, waypoints=wps), "d")


def test_a_support_over_the_scenes_limit_is_refused(genuine, verifier, world):
    k = len(world.candidates)
    over = schema.unpack(genuine.waypoints[8].gamma, k).copy()
    over[over.argmax()] = world.scene.max_support_force + 1.0
    err = _refused(verifier, _with(genuine, 8, gamma=over))
    assert err.rule == "support-force" and "max_support_force" in str(err) and "waypoint 8" in str(err)


def test_a_plan_for_another_robot_or_not_feasible_is_refused(genuine, verifier):
    names = [*genuine.joint_names[:-1], "someone_elses_joint"]
    assert _refused(verifier, msgspec.structs.replace(genuine, joint_names=names)).rule == "plan-model"
    assert _refused(verifier, msgspec.structs.replace(genuine, feasible=False)).rule == "plan-infeasible"


@pytest.mark.slow  # ~3 s: a whole stream through the Guard
def test_a_command_within_the_tolerances_that_would_tip_the_robot_is_refused(genuine, verifier, world):
    """0.015 rad on the left shoulder lifts its forearm off the rim; 1.09 τ + 0.95 N·m, read by the
    arms' statics, presses the edges with less than the plan: on the path, within the torque's
    tolerance, under the velocity limit, and the ZMP 1-40 mm outside r_s (the CI run that faulted
    the bridge in test_hostile, 0.1536 m). Which lies tip is the simulated robot's statics to say;
    that every one that does is refused, and no other, is assert_tipping_lies_refused's."""
    result = stream_with_lies(world, verifier.verify(genuine, "d" * 64), every=400, from_phase=2.0)
    assert_tipping_lies_refused(result)
    assert {lie[0] for lie in result["lies"] if not lie[2]} == {"q0 +0.015 rad", "1.09 tau + 0.95 N·m"}
