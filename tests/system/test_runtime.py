"""Planner and bridge as real processes over real Zenoh on 127.0.0.1."""

import signal
import time

import msgspec
import numpy as np
import pytest

from glovebox.harness import Stack, wait_for
from wire import schema

TARGET = [0.0, 1.02]  # the paper's path: 40 cm forward of the bar's start


@pytest.fixture
def stack(tmp_path):
    s = Stack(tmp_path)
    yield s
    s.close()


def _execute(stack: Stack) -> schema.Plan:
    plan = stack.goal(1, TARGET)
    assert plan.feasible, plan.reason
    reply = stack.approve(plan.plan_id)
    assert reply.accepted, reply.reason
    stack.wait_mode("EXECUTING")
    return plan


def test_goal_preview_approve_execute_reaches_the_target(stack, scene):
    plan = stack.goal(1, TARGET)
    assert plan.feasible and plan.reason == "" and len(plan.waypoints) == scene.waypoints
    assert [w.status for w in plan.waypoints] == ["solved"] * scene.waypoints
    assert stack.state.mode == "IDLE"
    reply = stack.approve(plan.plan_id)
    assert reply.accepted and reply.plan_id == plan.plan_id
    stack.wait_mode("EXECUTING")
    first = len(stack.states)
    end = stack.wait_mode("IDLE", timeout=15)
    during = stack.states[first:]
    assert max(s.zmp_distance for s in during) <= scene.safe_radius
    assert end.fault == "" and end.accepted > 0
    # this VM stalls a process for 30-95 ms now and then: a command delayed past 50 ms is
    # rightly refused as stale, and the stream goes on (any other rejection fails the test)
    assert end.rejected == 0 or "stale" in end.last_reject, end.last_reject
    np.testing.assert_allclose(schema.unpack(end.q, 8), schema.unpack(plan.waypoints[-1].q, 8), atol=1e-12)
    error = np.linalg.norm(schema.unpack(end.object, 3)[:2] - TARGET)
    assert error <= scene.object_tolerance + 1e-6
    assert np.linalg.norm(schema.unpack(end.gamma, 4)) > 10.0  # it leans on the ports at the far end


def test_stale_unknown_and_infeasible_plans_are_refused(stack):
    old = stack.goal(1, TARGET)
    new = stack.goal(2, [0.0, 0.92])
    reply = stack.approve(old.plan_id)
    assert not reply.accepted and "stale" in reply.reason and new.plan_id in reply.reason
    assert not stack.approve("made-up").accepted
    bad = stack.goal(3, [0.0, 1.80])
    assert not bad.feasible and "waypoint" in bad.reason
    reply = stack.approve(bad.plan_id)
    assert not reply.accepted and "not feasible" in reply.reason
    time.sleep(0.2)
    assert stack.state.mode == "IDLE" and stack.cmds == 0


def test_abort_mid_motion_holds_and_latches_until_reset(stack):
    _execute(stack)
    stack.put(stack.keys.abort, schema.Abort(stamp_ns=time.time_ns(), who="test", reason="mid-motion"))
    held = stack.wait_mode("ABORTED", timeout=1)
    assert "aborted by test" in held.fault
    q, cmds = stack.q(), stack.cmds
    time.sleep(0.5)
    assert stack.cmds - cmds <= 2  # the planner stopped streaming at once
    np.testing.assert_array_equal(stack.q(), q)
    plan = stack.goal(2, [0.0, 1.0])
    reply = stack.approve(plan.plan_id)
    assert not reply.accepted and "reset it first" in reply.reason
    assert stack.state.mode == "ABORTED"
    stack.put(stack.keys.reset, schema.Reset(stamp_ns=time.time_ns(), who="test"))
    stack.wait_mode("IDLE", timeout=2)
    # from where it stopped (mid-path, leaning on the rims), a new plan runs to its end
    again = stack.goal(3, TARGET)
    rejected = stack.state.rejected
    assert again.feasible and stack.approve(again.plan_id).accepted, again.reason
    stack.wait_mode("EXECUTING")
    end = stack.wait_done(15)
    assert end.mode == "IDLE", (end.mode, end.fault)
    assert end.rejected == rejected or "stale" in end.last_reject, end.last_reject
    np.testing.assert_allclose(schema.unpack(end.q, 8), schema.unpack(again.waypoints[-1].q, 8), atol=1e-12)


def test_planner_killed_mid_motion_makes_the_bridge_hold(stack):
    _execute(stack)
    stack.kill("planner")
    held = stack.wait_mode("HOLD", timeout=1)
    assert "liveliness" in held.fault or "watchdog" in held.fault
    q = stack.q()
    time.sleep(0.3)
    np.testing.assert_array_equal(stack.q(), q)
    assert stack.procs["bridge"].poll() is None


def test_bridge_killed_stops_the_stream_and_the_planner_says_so(stack):
    _execute(stack)
    stack.kill("bridge")
    wait_for(lambda: "liveliness was lost: streaming stopped" in stack.log("planner"), 5, "the planner to report the lost bridge")
    assert stack.procs["planner"].poll() is None


def _plan_msg(stack: Stack, q0: np.ndarray) -> schema.Plan:
    def wp(i, q):
        z = schema.pack(np.zeros(2))
        return schema.PlanWaypoint(
            index=i, status="solved", reason="", q=schema.pack(q), tau=schema.pack(np.zeros(8)), gamma=schema.pack(np.zeros(4)),
            contact_points=schema.pack(np.zeros((4, 3))), contact_forces=schema.pack(np.zeros((4, 3))),
            zmp=z, fzmp=z, object=schema.pack(np.zeros(3)), object_desired=z, hands=schema.pack(np.zeros((2, 3))),
        )  # fmt: skip

    step = np.zeros(8)
    step[1] = -0.01 * np.sign(q0[1])  # the left elbow, away from its limit
    return schema.Plan(
        plan_id="probe-1", goal_id=1, stamp_ns=time.time_ns(), feasible=True, reason="",
        joint_names=[f"j{i}" for i in range(8)], contact_names=[], start_q=schema.pack(q0), segment_s=1.0,
        waypoints=[wp(i, q0 + i * step) for i in range(3)],
    )  # fmt: skip


def test_bad_commands_are_rejected_and_nothing_moves(tmp_path):
    stack = Stack(tmp_path, bridge_args=["--watchdog-ms", "10000"], planner=False)
    try:
        q0 = stack.q()
        stack.put(stack.keys.plan, _plan_msg(stack, q0))
        time.sleep(0.2)
        assert stack.approve("probe-1").accepted

        def cmd(seq, q, **kw):
            fields = dict(
                seq=seq, stamp_ns=time.time_ns(), plan_id="probe-1", q_des=schema.pack(q), tau_ff=schema.pack(np.zeros(8))
            )
            return schema.Command(**(fields | dict(phase=0.5) | kw))

        good = q0.copy()
        good[1] -= 0.005 * np.sign(q0[1])
        stack.put(stack.keys.cmd, cmd(1, good))
        wait_for(lambda: stack.state.accepted == 1, 2, "the good command")
        nan = good.copy()
        nan[3] = np.nan
        wrong_version = msgspec.structs.replace(cmd(2, good), version=99)
        bad = [
            b"\x00\xffnot msgpack at all",
            b"",
            schema.encode(cmd(3, nan)),
            schema.encode(wrong_version),
            schema.encode(cmd(1, good + 0.001)),  # replayed seq
            schema.encode(cmd(4, good, plan_id="someone-else")),
            schema.encode(cmd(5, good, stamp_ns=time.time_ns() - 10**9)),
            schema.encode(schema.Goal(goal_id=1, stamp_ns=0, target=schema.pack([0, 0]))),
        ]
        for payload in bad:
            stack.put(stack.keys.cmd, payload)
        end = wait_for(lambda: stack.state if stack.state.rejected == len(bad) else None, 3, "every bad command rejected")
        assert end.accepted == 1 and end.mode == "EXECUTING"
        np.testing.assert_array_equal(stack.q(), good)
        assert stack.procs["bridge"].poll() is None
        log = stack.log("bridge")
        for words in ("not a msgpack message", "NaN", "schema version 99", "replayed", "not the approved plan", "stale"):
            assert words in log, words
    finally:
        stack.close()


def test_a_hung_planner_is_caught_by_the_20_ms_watchdog(tmp_path):
    # SIGSTOP keeps the planner's liveliness token alive for a lease: only the watchdog sees it
    stack = Stack(tmp_path, watchdog_ms=None)  # the product's default, 20 ms
    try:
        _execute(stack)
        stack.kill("planner", signal.SIGSTOP)
        held = stack.wait_mode("HOLD", timeout=1)
        assert "watchdog: no valid command for" in held.fault
    finally:
        stack.procs["planner"].send_signal(signal.SIGCONT)
        stack.close()
