"""Planner and bridge as real processes over real Zenoh on 127.0.0.1."""

import signal
import time

import msgspec
import numpy as np
import pytest

from glovebox.harness import ProbePlanner, Stack, wait_for
from wire import schema

TARGET = [0.0, 1.02]  # the paper's path: 40 cm forward of the bar's start (3.4 cm beyond the reach)
REACHABLE = [0.0, 0.92]  # 30 cm forward: within it


def _stall_refusal(reason: str) -> bool:
    """A genuine command refused around a stall of this VM: stale, or behind where the bridge's ride-through
    took the robot meanwhile (CI at c1c19fc: "6.2 ms behind", after a 1.3 ms ride)."""
    return "stale" in reason or "behind where the bridge's ride-through has taken the robot" in reason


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
    plan = stack.goal(1, REACHABLE)
    assert plan.feasible and plan.reason == "" and plan.final_error <= scene.goal_tolerance and not plan.binding
    path = int(np.ceil((REACHABLE[1] - scene.object_start[1]) / scene.waypoint_spacing - 1e-9)) + 1
    phases = [w.phase for w in plan.waypoints]
    assert phases[:path] == ["path"] * path and set(phases[path:]) == {"settle"} and len(phases) > path
    assert [w.status for w in plan.waypoints] == ["solved"] * len(phases)
    assert stack.state.mode == "IDLE"
    reply = stack.approve(plan.plan_id)
    assert reply.accepted and reply.plan_id == plan.plan_id
    stack.wait_mode("EXECUTING")
    first = len(stack.states)
    end = stack.wait_mode("IDLE", timeout=15)
    during = stack.states[first:]
    assert max(s.zmp_distance for s in during) <= scene.safe_radius
    assert end.fault == "" and end.accepted > 0
    # the genuine stream's torque is within every effort limit, between the waypoints too: nothing clamped
    assert not any(s.clamped for s in during), [(s.seq, s.clamped) for s in during if s.clamped][:5]
    # this VM stalls a process for 30-95 ms now and then: a command delayed past 50 ms is
    # rightly refused as stale, or as behind where a ride-through took the robot meanwhile, and
    # the stream goes on (any other rejection fails the test)
    assert end.rejected == 0 or _stall_refusal(end.last_reject), end.last_reject
    np.testing.assert_allclose(schema.unpack(end.q, 8), schema.unpack(plan.waypoints[-1].q, 8), atol=1e-12)
    # where the bridge's own model puts the bar: at the supervisor's target
    assert np.linalg.norm(schema.unpack(end.object, 3)[:2] - REACHABLE) <= scene.goal_tolerance
    assert np.linalg.norm(schema.unpack(end.gamma, 4)) > 10.0  # it leans on the ports at the far end


def test_a_goal_beyond_the_reach_is_a_safe_plan_that_says_how_short_it_ends(stack, scene):
    plan = stack.goal(1, TARGET)
    assert plan.feasible and plan.reason == ""
    assert 0.02 < plan.final_error < scene.object_tolerance
    closest = schema.unpack(plan.closest, 2)
    np.testing.assert_allclose(np.linalg.norm(closest - TARGET), plan.final_error, atol=1e-9)
    assert any("joint limit" in b or "reach" in b or "arms alone" in b for b in plan.binding), plan.binding
    far = stack.goal(2, [0.0, 1.80])  # 1.2 m out: as near as the arms get, and still safe
    assert far.feasible and far.final_error > 0.5 and far.binding


def test_stale_and_unknown_plans_are_refused(stack):
    old = stack.goal(1, TARGET)
    new = stack.goal(2, REACHABLE)
    reply = stack.approve(old.plan_id)
    assert not reply.accepted and "stale" in reply.reason and new.plan_id in reply.reason
    assert not stack.approve("made-up").accepted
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
    assert end.rejected == rejected or _stall_refusal(end.last_reject), end.last_reject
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


def test_bad_commands_are_rejected_and_nothing_moves(tmp_path, world):
    stack = Stack(tmp_path, bridge_args=["--watchdog-ms", "10000"], planner=False)
    try:
        probe = ProbePlanner(world)
        plan = probe.plan("probe-1", stack.state, 0.02)
        stack.put(stack.keys.plan, plan, role="planner")  # as the planner would: the ACL lets no other role
        wait_for(lambda: "probe-1" in stack.digests, 2, "the probe's plan")
        reply = stack.approve("probe-1")
        assert reply.accepted, reply.reason
        good = probe.command(plan, 0)
        stack.put(stack.keys.cmd, good, role="planner")
        wait_for(lambda: stack.state.accepted == 1, 2, "the good command")
        nan = schema.unpack(good.q_des, 8).copy()
        nan[3] = np.nan
        bad = [
            b"\x00\xffnot msgpack at all",
            b"",
            schema.encode(probe.command(plan, 1, q_des=schema.pack(nan))),
            schema.encode(msgspec.structs.replace(probe.command(plan, 2), version=99)),
            schema.encode(probe.command(plan, 0)),  # replayed seq
            schema.encode(probe.command(plan, 3, plan_id="someone-else")),
            schema.encode(probe.command(plan, 4, stamp_ns=time.time_ns() - 10**9)),
            schema.encode(schema.Goal(goal_id=1, stamp_ns=0, target=schema.pack([0, 0]))),
        ]
        for payload in bad:
            stack.put(stack.keys.cmd, payload, role="planner")
        end = wait_for(lambda: stack.state if stack.state.rejected == len(bad) else None, 3, "every bad command rejected")
        assert end.accepted == 1 and end.mode == "EXECUTING"
        np.testing.assert_array_equal(stack.q(), schema.unpack(good.q_des, 8))
        assert stack.procs["bridge"].poll() is None
        log = stack.log("bridge")
        for words in ("not a msgpack message", "NaN", "schema version 99", "replayed", "not the approved plan", "stale"):
            assert words in log, words
    finally:
        stack.close()


def test_without_the_ride_through_a_hung_planner_is_caught_by_the_20_ms_watchdog(tmp_path):
    # SIGSTOP keeps the planner's liveliness token alive for a lease: only the watchdog sees it
    # (with the ride-through, the product's default, tests/system/test_ride_through.py)
    stack = Stack(tmp_path, watchdog_ms=None, ride_through_ms=0)  # the product's watchdog, 20 ms
    try:
        _execute(stack)
        stack.kill("planner", signal.SIGSTOP)
        held = stack.wait_mode("HOLD", timeout=1)
        assert "watchdog: no valid command for" in held.fault and "ridden" not in held.fault
    finally:
        stack.procs["planner"].send_signal(signal.SIGCONT)
        stack.close()
