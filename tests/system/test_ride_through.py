"""The bridge rides through a stall of the planner, and still holds at once when it must.

Real bridge and planner processes on 127.0.0.1, with the product's watchdog (20 ms) and
ride-through (100 ms). The planner is stalled with SIGSTOP, which keeps its liveliness
token (a lease outlasts the stall), so only the stream's silence tells the bridge.
"""

import re
import signal
import time

import numpy as np
import pytest

from glovebox.harness import Stack, wait_for
from wire import schema

TARGET = [0.0, 1.02]  # the paper's path: out to the far end, leaning on both rims
RIDE_MS, WATCHDOG_MS = 100.0, 20.0  # the product's (bridge.safety.Rules): these tests are of them
#: the rules a genuine command may be refused by around a stall: the one stamped before it and put
#: after it is stale (stamped 50 ms ago) or behind where the ride took the robot; never jump or path
STALL_REFUSALS = {"stale", "behind"}


@pytest.fixture
def stack(tmp_path):
    s = Stack(tmp_path, watchdog_ms=None, ride_through_ms=None)
    yield s
    s.procs["planner"].send_signal(signal.SIGCONT)  # a test that failed mid-stall leaves no stopped process
    s.close()


def _approve(stack: Stack) -> schema.Plan:
    plan = stack.goal(int(time.time_ns() % 2**31), TARGET)
    assert plan.feasible, plan.reason
    reply = stack.approve(plan.plan_id)
    assert reply.accepted, reply.reason
    stack.wait_mode("EXECUTING")
    return plan


def _stall(stack: Stack, at_phase: float, ms: float) -> tuple[int, schema.State]:
    """SIGSTOP the planner once the stream passes at_phase, for `ms`; (the wall ns it stopped, the state then)."""
    before = wait_for(lambda: stack.state if stack.state.phase >= at_phase else None, 15, f"the stream past {at_phase}")
    t0 = time.time_ns()
    stack.kill("planner", signal.SIGSTOP)
    time.sleep(ms / 1e3)
    stack.procs["planner"].send_signal(signal.SIGCONT)
    return t0, before


def _switch(plan: schema.Plan) -> float:
    """The first phase at which a support engages: the path's point where a candidate's γ first rises from 0."""
    k = len(plan.contact_names)
    gammas = [schema.unpack(plan.start_gamma, k)] + [schema.unpack(w.gamma, k) for w in plan.waypoints]
    i = next(i for i in range(1, len(gammas)) if np.any((gammas[i] > 1.0) & (gammas[i - 1] <= 1.0)))
    return float(i)


def _rides_through(stack: Stack, plan: schema.Plan, at_phase: float, scene) -> None:
    first = len(stack.states)
    _, before = _stall(stack, at_phase, 50.0)
    end = stack.wait_done(20)
    during = stack.states[first:]
    assert end.mode == "IDLE", (end.mode, end.fault)
    np.testing.assert_allclose(schema.unpack(end.q, 8), schema.unpack(plan.waypoints[-1].q, 8), atol=1e-12)
    assert np.linalg.norm(schema.unpack(end.object, 3)[:2] - TARGET) <= plan.final_error + 1e-9
    # the ride is in the state stream, as long as the stall, give or take the margin and a period
    ridden = [s for s in during if s.riding]
    assert ridden, "no state said the bridge was riding through"
    # the stall's ride is the longest: on a loaded machine a late tick of the stream may add a ride of a
    # few ms after it (CI: 4 rides, the last 0.0 ms), so the last ride is not always the stall's
    longest = max(s.ridden_ms for s in during)
    assert end.rides > before.rides and 30.0 <= longest <= RIDE_MS, (end.rides, [s.ridden_ms for s in ridden])
    assert max(s.zmp_distance for s in during) <= scene.safe_radius
    # the genuine stream is accepted again after it (no jump lock-out), counted on the bridge's refusals
    refused = {r: n - before.refusals.get(r, 0) for r, n in end.refusals.items() if n > before.refusals.get(r, 0)}
    assert set(refused) <= STALL_REFUSALS and sum(refused.values()) <= 2, refused
    # the planner went on at the tick due, not in a burst of the ticks it missed
    skips = [int(ms) for ms in re.findall(r"ticks skipped after a stall of (\d+) ms", stack.log("planner"))]
    assert any(ms >= 40 for ms in skips), skips
    after = [s for s in during if s.seq > ridden[-1].seq]
    assert after and after[-1].accepted > ridden[-1].accepted + 10  # and the stream goes on to its final command


def test_a_50_ms_stall_mid_motion_is_ridden_through_to_the_goal(stack, scene):
    plan = _approve(stack)
    _rides_through(stack, plan, 4.0, scene)


def test_a_50_ms_stall_at_a_support_switch_is_ridden_through(stack, scene):
    plan = _approve(stack)
    switch = _switch(plan)
    assert 0 < switch < len(plan.waypoints)
    _rides_through(stack, plan, switch - 0.05, scene)  # the stall spans the point where the rim takes load


def test_a_50_ms_stall_in_the_last_segment_is_ridden_through(stack, scene):
    plan = _approve(stack)
    _rides_through(stack, plan, len(plan.waypoints) - 0.3, scene)


def test_a_500_ms_stall_holds_after_the_ride_through(stack):
    _approve(stack)
    t0, _ = _stall(stack, 3.0, 500.0)
    held = stack.wait_mode("HOLD", timeout=2)
    after_ms = (held.mode_since_ns - t0) / 1e6
    print(f"SIGSTOP -> HOLD {after_ms:.1f} ms: {held.fault}")
    assert "watchdog: no valid command for" in held.fault and "ridden through" in held.fault, held.fault
    # measured 104-108 ms here: the stream's period (2 ms), the margin (4 ms) and the ride (100 ms), less
    # the time since the last command before the stop
    assert RIDE_MS <= after_ms <= RIDE_MS + WATCHDOG_MS, after_ms
    q = stack.q()
    time.sleep(0.5)  # the planner streams again meanwhile: nothing it sends moves the robot now
    np.testing.assert_array_equal(stack.q(), q)
    assert stack.state.mode == "HOLD"


def test_a_killed_planner_holds_on_its_lost_token_at_once(stack):
    _approve(stack)
    time.sleep(0.3)
    t0 = time.time_ns()
    stack.kill("planner")
    held = stack.wait_mode("HOLD", timeout=1)
    after_ms = (held.mode_since_ns - t0) / 1e6
    print(f"SIGKILL -> HOLD {after_ms:.1f} ms: {held.fault}")
    # as before the ride-through (7-19 ms measured): the token's loss holds at once, though the stream
    # went quiet first and the bridge may already ride (it starts 6 ms after the last command)
    assert "liveliness" in held.fault and after_ms < RIDE_MS / 2, (after_ms, held.fault)


def test_a_50_ms_stall_is_ridden_through_in_physics(tmp_path, scene):
    """The same on MuJoCo (--backend mujoco --lockstep: the engine steps with the stream and the ride's
    references), which shares none of the planner's statics: the ride's torque holds the lean in dynamics."""
    stack = Stack(tmp_path, watchdog_ms=None, ride_through_ms=None, bridge_args=["--backend", "mujoco", "--lockstep"])
    try:
        plan = stack.goal(1, list(scene.path_xy()[-1]))
        assert plan.feasible, plan.reason
        assert stack.approve(plan.plan_id).accepted
        stack.wait_mode("EXECUTING")
        first = len(stack.states)
        _stall(stack, 4.0, 50.0)  # both rims loaded
        end = stack.wait_done(30)
        during = stack.states[first:]
        bar = np.linalg.norm(schema.unpack(end.object, 3) - schema.unpack(plan.waypoints[-1].object, 3))
        print(f"in physics: {end.mode}, {end.rides} rides ({end.ridden_ms:.1f} ms), ZMP at most "
              f"{max(s.zmp_distance for s in during):.4f} m, bar {bar * 1e3:.1f} mm from the plan's end")  # fmt: skip
        assert end.mode == "IDLE", (end.mode, end.fault)
        assert any(s.riding for s in during) and end.rides >= 1
        assert max(s.zmp_distance for s in during) <= scene.safe_radius
        assert bar <= 0.01  # as the paper path without a stall (tests/system/test_engine.py)
    finally:
        stack.procs["planner"].send_signal(signal.SIGCONT)
        stack.close()
