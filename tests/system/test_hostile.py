"""A genuine approved execution over Zenoh, and a second client that lies beside it.

Real bridge, planner and recorder processes on 127.0.0.1. Each test runs the paper's
40 cm path (the arms lean on the rims from the second waypoint) while `Liar`, a second
client, sends well-formed lies and garbage. Each asserts what the bridge refused, by
the rule it names, and that the genuine motion went on unaffected to its last waypoint.

The bus here is plain tcp (--insecure), without the router's access control: these
tests are of what the bridge refuses by itself, from any sender, had the ACL let it
through (a planner's certificate may put `plan` and `cmd`; a buggy planner is the first
liar). tests/system/test_bus.py tests the ACL.
"""

import os
import re
import signal
import time
from collections import Counter

import msgspec
import numpy as np
import pytest

from glovebox.harness import Liar, Stack, wait_for
from planner.planning import interpolate
from wire import schema

FAR, NEAR = [0.0, 1.02], [0.0, 0.62]  # the paper path's end, and its start


@pytest.fixture(scope="module")
def stack(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("hostile")
    s = Stack(tmp, secure=False, segment_time=0.5)
    s.start("recorder", ["record", "--prefix", s.prefix, "--connect", s.router, "--out", str(tmp / "rec")])
    wait_for(lambda: s.alive.get("recorder"), 30, "the recorder")
    yield s
    s.close()


@pytest.fixture
def liar(stack, world):
    x = Liar(stack, world)
    yield x
    x.close()


def _goal(stack: Stack) -> schema.Plan:
    """The paper path from wherever the robot is: out to its end, or back to its start."""
    # the stack is the module's: a test that left it latched says so here, not as the next one's failure
    assert stack.state.mode == "IDLE", f"the bridge is {stack.state.mode} from an earlier test: {stack.state.fault}"
    here = schema.unpack(stack.state.object, 3)[:2]
    target = NEAR if here[1] > (NEAR[1] + FAR[1]) / 2 else FAR
    plan = stack.goal(int(time.time_ns() % 2**31), target)
    assert plan.feasible, plan.reason
    return plan


def _outbound(stack: Stack) -> schema.Plan:
    """The paper path out to its end, from its start: back there first (genuinely) if an earlier test left the bar out."""
    if schema.unpack(stack.state.object, 3)[1] > (NEAR[1] + FAR[1]) / 2:
        _run(stack, _goal(stack))
    return _goal(stack)


#: where on the path `_run` lies: the rims are loaded, and from here on (to the path's end at 9)
#: 0.015 rad on the left shoulder would put the ZMP outside r_s, on the path out and back
LOADED = 2.6
#: where the torque lie starts: on the path out, 1.09 τ + 0.95 N·m puts the simulated robot's ZMP
#: outside r_s from phase 3.35 to 8.95 (bridge.sim's statics, 0.8 phase apart); on the path back
#: only from 4.95, and 0.91 τ − 0.95 N·m on neither before 11, so the test goes out
PRESSED = 3.5


def _run(stack: Stack, plan: schema.Plan, during=None, lie_from: float = LOADED) -> tuple[schema.State, dict[str, int]]:
    """Approve the genuine plan, call `during` mid-stream; the state it ended in, and what was
    refused meanwhile (but as stale), by rule."""
    before = stack.state
    reply = stack.approve(plan.plan_id)
    assert reply.accepted, reply.reason
    stack.wait_mode("EXECUTING")
    if during is not None:
        wait_for(lambda: stack.state.phase >= lie_from, 10, f"the stream past phase {lie_from}")
        during()
    end = stack.wait_done(20)
    assert end.mode == "IDLE", (end.mode, end.fault)
    np.testing.assert_allclose(schema.unpack(end.q, 8), schema.unpack(plan.waypoints[-1].q, 8), atol=1e-12)
    # the VM stalls a process for 30-95 ms now and then: the bridge rides through, and a genuine command
    # delayed past 50 ms is rightly refused as stale, or behind where the ride took the robot; nothing
    # genuine is refused by any other rule
    return end, _delta(end, before)


#: the rules that refuse a genuine command in a stall of this machine (see _run)
STALLED = {"stale", "behind"}


def _refused(end: schema.State, before: schema.State, rule: str) -> int:
    return end.refusals.get(rule, 0) - before.refusals.get(rule, 0)


#: lies refused by the rule under test before a stream test stops lying; at most MAX_LIES sent
BY_RULE, MAX_LIES = 3, 20


def _lie_until_refused(stack: Stack, liar: Liar, change, rule: str) -> int:
    """Forge commands of the genuine stream through `change`, 50 ms apart, until BY_RULE of them are
    refused by `rule` (or MAX_LIES are sent); how many were sent. A lie forged in this test's process
    may still arrive after the genuine command of its seq (the bridge allows a lie only a few periods
    ahead of the stream, and a loaded machine delays this process by more), and is then refused as a
    replay: refused all the same, but not by the rule under test, so the test lies again."""
    before = stack.state
    for sent in range(1, MAX_LIES + 1):
        liar.command(change)
        time.sleep(0.05)
        if _refused(stack.state, before, rule) >= BY_RULE:
            return sent
    return MAX_LIES


#: a refusal line of the bridge's log: the rule, and the command's seq
REFUSAL = re.compile(r"bridge: rejected \[([\w-]+)\] cmd seq (\d+):")


def _lies_refused(stack: Stack, liar: Liar, since: int) -> dict[str, int]:
    """The liar's own commands the bridge refused, by rule: its log's refusals, from `since` (a length of
    the log), of the seqs the liar forged, as many lines of each seq as lies it sent with it (a genuine
    command of that seq comes after the lie it was forged from, and may be refused too: as stale, in a stall)."""
    left, refused = Counter(liar.seqs), Counter()
    for rule, seq in REFUSAL.findall(stack.log("bridge")[since:]):
        if left[int(seq)] > 0:
            left[int(seq)] -= 1
            refused[rule] += 1
    return dict(refused)


def _stream_lies(refused: dict[str, int], rule: str, sent: int, backstop: str = "") -> None:
    """Every lie refused, by `rule`, as a replay (see _lie_until_refused) or by `backstop`, and BY_RULE by `rule`;
    `refused` counts the liar's own seqs (_lies_refused), not every refusal."""
    allowed = {rule, "seq", backstop} - {""}
    assert sum(refused.values()) == sent and set(refused) <= allowed and refused.get(rule, 0) >= BY_RULE, (refused, sent)


def _delta(end: schema.State, before: schema.State) -> dict[str, int]:
    """What was refused between two states, by rule, but as stale or behind (see _run)."""
    return {r: _refused(end, before, r) for r in end.refusals if r not in STALLED and _refused(end, before, r)}


def test_another_plan_under_the_same_id_is_refused_and_the_genuine_one_executes(stack, liar):
    plan = _goal(stack)
    wait_for(lambda: liar.plan is not None and liar.plan.plan_id == plan.plan_id, 5, "the liar to see the plan")
    wps = list(plan.waypoints)
    wps[-1] = msgspec.structs.replace(wps[-1], q=schema.pack(schema.unpack(wps[-1].q, 8) + 0.01))
    forged = msgspec.structs.replace(plan, waypoints=wps)
    before = stack.state
    liar.put(stack.keys.plan, forged)
    wait_for(lambda: _refused(stack.state, before, "plan-id-reused") == 1, 3, "the forged plan refused")
    reply = stack.approve(plan.plan_id, schema.digest(schema.encode(forged)))
    assert not reply.accepted and "is not the plan the bridge has" in reply.reason
    end, _ = _run(stack, plan)
    assert _delta(end, before) == {"plan-id-reused": 1, "approve-digest": 1}


def _forged_plan_refused(stack, liar, forged: schema.Plan, says: str, rule: str) -> None:
    """Put the forged plan, ask to approve it: refused with `says`, counted under `rule`, and nothing moved."""
    liar.put(stack.keys.plan, forged)
    wait_for(lambda: stack.digests.get(forged.plan_id), 3, "the forged plan")
    time.sleep(0.1)
    before = stack.state
    reply = stack.approve(forged.plan_id)
    assert not reply.accepted and says in reply.reason, reply.reason
    time.sleep(0.2)
    assert stack.state.mode == "IDLE" and _refused(stack.state, before, rule) == 1
    np.testing.assert_array_equal(schema.unpack(stack.state.q, 8), schema.unpack(before.q, 8))


def test_a_plan_claiming_feasible_with_its_zmp_outside_the_circle_is_refused(stack, liar):
    plan = _goal(stack)
    wps = list(plan.waypoints)
    for i in range(2, len(wps)):  # the genuine path without the supports that keep it balanced
        wps[i] = msgspec.structs.replace(wps[i], gamma=schema.pack(np.zeros(4)), contact_forces=schema.pack(np.zeros((4, 3))))
    forged = msgspec.structs.replace(plan, plan_id="liar-1", waypoints=wps)
    assert forged.feasible
    _forged_plan_refused(stack, liar, forged, "outside the safe circle r_s = 0.15", "zmp")


def test_a_plan_its_sender_marks_infeasible_is_refused(stack, liar):
    plan = _goal(stack)
    forged = msgspec.structs.replace(plan, plan_id="liar-infeasible", feasible=False, reason="waypoint 3: made up")
    _forged_plan_refused(stack, liar, forged, "is not feasible: waypoint 3: made up", "plan-infeasible")


@pytest.mark.parametrize("lie", ["2x", "5x", "sign-effort"])
def test_forged_torques_are_refused_and_the_genuine_stream_goes_on(stack, liar, robot, lie):
    plan = _goal(stack)

    def lie_in(c: schema.Command) -> dict:
        tau = schema.unpack(c.tau_ff, 8)
        return {"tau_ff": schema.pack({"2x": 2 * tau, "5x": 5 * tau, "sign-effort": np.sign(tau) * robot.effort_limit}[lie])}

    sent, since = [], len(stack.log("bridge"))
    _run(stack, plan, lambda: sent.append(_lie_until_refused(stack, liar, lie_in, "tau")))
    # where the plan's torque is under ~1 N·m a joint (the planar arms' joints turn about the vertical,
    # so gravity loads none), 2x is within the tolerance (10% + 1 N·m) and only the physics refuses it
    _stream_lies(_lies_refused(stack, liar, since), "tau", sent[0], backstop="zmp")


SHOULDER = np.r_[1.0, np.zeros(7)]  # left_shoulder, 5.89 rad/s at most (the URDF's)


def _unloading(c: schema.Command) -> dict:
    # read by the arms' frictionless statics, this presses the edges with less than planned (see PRESSED)
    tau = schema.unpack(c.tau_ff, 8)
    return {"tau_ff": schema.pack(1.09 * tau + 0.95 * np.sign(tau))}


MOTION_LIES = {
    # (the lie, the rule that refuses it, the rule that refuses it when that one cannot)
    "phase jump": (lambda c: {"phase": min(c.phase + 1.0, 9.0)}, "phase", ""),
    "1 rad in 5 ms": (lambda c: {"q_des": schema.pack(schema.unpack(c.q_des, 8) + 1.0 * SHOULDER)}, "path", ""),
    # 7.5 rad/s or more, within the path's tolerance (0.015 of 0.02 rad) and the step limit (0.02 rad):
    # the speed tells, but not when it arrives more than 2.5 ms after what the robot was last sent (a
    # genuine command, or the ride-through's reference, each ms in a stall). It lifts the left forearm
    # off its rim: the predicted ZMP refuses it then, as it had to in CI, where one got through and the
    # bridge faulted at 0.1536 m.
    "too fast on the path": (lambda c: {"q_des": schema.pack(schema.unpack(c.q_des, 8) + 0.015 * SHOULDER)}, "velocity", "zmp"),
    # within the torque's tolerance (10% + 1 N·m): it unloads both rims, and only the physics tells;
    # on the path out, from PRESSED
    "torque that unloads the rims": (_unloading, "zmp", ""),
    "seq 2^62": (lambda c: {"seq": 2**62}, "seq", ""),
}


@pytest.mark.parametrize("lie", MOTION_LIES)
def test_forged_motion_is_refused_and_the_genuine_stream_goes_on(stack, liar, lie):
    torque = MOTION_LIES[lie][0] is _unloading
    plan = _outbound(stack) if torque else _goal(stack)
    change, rule, backstop = MOTION_LIES[lie]

    sent, since = [], len(stack.log("bridge"))

    def lying() -> None:
        sent.append(_lie_until_refused(stack, liar, change, rule))

    _run(stack, plan, lying, PRESSED if torque else LOADED)
    _stream_lies(_lies_refused(stack, liar, since), rule, sent[0], backstop)


def test_lies_while_the_planner_is_stalled_get_a_ride_on_the_verified_plan_then_a_hold(stack, liar):
    """A liar that speaks while the genuine stream is silent moves nothing: the bridge rides through on
    its own verified plan, refuses every lie, and holds when the ride-through ends."""
    plan = _goal(stack)
    assert stack.approve(plan.plan_id).accepted
    stack.wait_mode("EXECUTING")
    wait_for(lambda: stack.state.phase >= LOADED, 10, f"the stream past phase {LOADED}")
    since, first, lies = len(stack.log("bridge")), len(stack.states), len(liar.seqs)
    stack.kill("planner", signal.SIGSTOP)
    try:
        deadline = time.monotonic() + 1.0
        while time.monotonic() < deadline and stack.state.mode == "EXECUTING":
            for lie in ("1 rad in 5 ms", "phase jump"):
                liar.command(MOTION_LIES[lie][0])
            time.sleep(0.02)
        held = stack.wait_mode("HOLD", timeout=2)
    finally:
        stack.procs["planner"].send_signal(signal.SIGCONT)
    try:
        assert "ridden through" in held.fault, held.fault
        ridden = [s for s in stack.states[first:] if s.riding]
        assert len(ridden) >= 10, len(ridden)
        # the robot exactly where the verified plan is at the bridge's phase, at every state of the ride
        path = np.array([schema.unpack(plan.start_q, 8), *(schema.unpack(w.q, 8) for w in plan.waypoints)])
        for s in ridden:
            np.testing.assert_allclose(schema.unpack(s.q, 8), interpolate(path, s.phase), rtol=0, atol=1e-12)
        # every lie refused: on the ride, by the rules of motion; the last may come after the hold
        refused = _lies_refused(stack, liar, since)
        allowed = {"path", "phase", "behind", "not-approved"}
        assert sum(refused.values()) == len(liar.seqs) - lies > 20 and set(refused) <= allowed, refused
    finally:  # the module's stack, for the next test
        stack.put(stack.keys.reset, schema.Reset(stamp_ns=time.time_ns(), who="test"))
        stack.wait_mode("IDLE")


def test_malformed_commands_in_the_stream_are_refused_and_it_goes_on(stack, liar):
    plan = _goal(stack)

    def forge():
        c = liar.command(lambda c: {"seq": 2**62})  # one lie to start, refused for its seq
        for payload in (
            b"\x00\xffnot msgpack",
            b"",
            schema.encode(msgspec.structs.replace(c, q_des=c.q_des[:-1])),  # 7.875 float64
            schema.encode(msgspec.structs.replace(c, tau_ff=schema.pack(np.zeros(7)))),
            schema.encode(msgspec.structs.replace(c, version=99)),
            schema.encode(msgspec.structs.replace(c, plan_id="x" * 65)),
            schema.encode(schema.Goal(goal_id=1, stamp_ns=0, target=schema.pack([0, 0]))),
        ):
            liar.put(stack.keys.cmd, payload)

    end, refused = _run(stack, plan, forge)
    assert refused == {"seq": 1, "decode": 7}, end.refusals


def test_reset_during_execution_is_refused(stack, liar):
    plan = _goal(stack)
    before = stack.state

    def reset():
        liar.put(stack.keys.reset, schema.Reset(stamp_ns=time.time_ns(), who="liar"))
        wait_for(lambda: _refused(stack.state, before, "reset-moving") == 1, 2, "the reset refused")
        assert stack.state.mode == "EXECUTING"

    end, refused = _run(stack, plan, reset)
    assert refused == {"reset-moving": 1}


GARBAGE = [
    b"",
    b"\xc1",
    b"\x93\x01\x02\x03",
    msgspec.msgpack.encode({"version": schema.VERSION, "q": b"\x00" * 7}),  # an odd-length array
    msgspec.msgpack.encode({"version": schema.VERSION, "who": "w" * (1 << 20)}),  # a 1 MiB string: over Zenoh's limit
    msgspec.msgpack.encode({"version": schema.VERSION, "who": "w" * 2000}),  # over the schema's bound
    msgspec.msgpack.encode({"version": "2", "seq": "one"}),  # wrong types
    msgspec.msgpack.encode([1, 2.0, None, {"a": []}]),
]


def test_garbage_on_every_key_leaves_every_process_alive_and_the_recorder_writing(stack, liar):
    plan = _goal(stack)
    statuses = len(stack.statuses)

    def flood():
        for _ in range(3):
            for key in ("goal", "plan", "approve", "approved", "reset", "cmd", "state", "status", "alive/bridge", "reach"):
                for payload in GARBAGE:
                    liar.put(f"{stack.prefix}/{key}", payload)
            liar.session.get(stack.keys.approve, payload=GARBAGE[3], timeout=1.0)
            time.sleep(0.1)

    _run(stack, plan, flood)
    for name in ("bridge", "planner", "recorder"):
        assert stack.procs[name].poll() is None, stack.log(name)
    recorder = [s for s in stack.statuses[statuses:] if s.process == "recorder"]
    assert recorder and recorder[-1].state == "RECORDING" and recorder[-1].counters["written"] > 0
    # the genuine processes' own state got through the flood, not the liar's
    assert stack.state.mode == "IDLE"


def test_a_recorder_on_a_full_disk_raises_an_alarm_and_the_motion_completes(tmp_path, world):
    import subprocess

    disk = tmp_path / "disk"
    disk.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(disk)], capture_output=True)
    assert mounted.returncode == 0, f"the test needs root to mount a small tmpfs: {mounted.stderr.decode()}"
    s = Stack(tmp_path, secure=False, segment_time=0.5)
    try:
        s.start("recorder", ["record", "--prefix", s.prefix, "--connect", s.router, "--out", str(disk)])
        wait_for(lambda: s.alive.get("recorder"), 30, "the recorder")
        plan = s.goal(1, FAR)
        alarm = lambda: next((x for x in s.statuses if x.process == "recorder" and x.state == "ALARM"), None)  # noqa: E731
        end, _ = _run(s, plan)
        status = wait_for(alarm, 10, "the recorder's alarm")
        assert "No space left on device" in status.text and status.counters["errors"] > 0
        assert end.mode == "IDLE" and s.procs["recorder"].poll() is None and s.procs["bridge"].poll() is None
    finally:
        s.close()
        subprocess.run(["umount", "-l", str(disk)])


def test_a_broken_robot_interface_latches_fault_and_the_bridge_lives(tmp_path):
    s = Stack(tmp_path, secure=False, segment_time=0.5, bridge_args=["--fail-after", "300"])
    try:
        plan = s.goal(1, FAR)
        assert s.approve(plan.plan_id).accepted
        held = s.wait_mode("FAULT", timeout=10)
        assert "backend: command raised ConnectionError" in held.fault
        time.sleep(0.5)
        assert s.procs["bridge"].poll() is None and s.state.mode == "FAULT"
        assert s.state.seq > held.seq  # it still publishes its state, from the last good measurement
    finally:
        s.close()


def test_a_recorder_killed_mid_motion_is_restarted_and_the_motion_completes(tmp_path):
    up = Stack(tmp_path, secure=False, segment_time=0.5, up=())
    try:
        wait_for(lambda: up.alive.get("recorder"), 30, "up's recorder")
        plan = up.goal(1, FAR)
        first = up.pid("record")
        assert up.approve(plan.plan_id).accepted
        up.wait_mode("EXECUTING")
        time.sleep(0.5)
        os.kill(first, signal.SIGKILL)
        end = up.wait_done(20)
        assert end.mode == "IDLE" and end.fault == ""
        np.testing.assert_allclose(schema.unpack(end.q, 8), schema.unpack(plan.waypoints[-1].q, 8), atol=1e-12)
        wait_for(lambda: up.pid("record") not in (None, first), 10, "the recorder started again")
        assert "recorder exited with code -9; starting it again" in up.log("up")
        assert up.procs["up"].poll() is None and up.pid("bridge") is not None
        wait_for(lambda: len(list((tmp_path / "recordings").glob("*.mcap"))) == 2, 30, "the new recorder's file")
    finally:
        up.close()


@pytest.mark.parametrize("step_s", [-1.0, 1.0])
def test_a_step_of_the_bridges_clock_neither_silences_nor_trips_the_watchdog(tmp_path, step_s):
    from tests.system.stepclock import StepClock

    clock = StepClock(tmp_path)
    s = Stack(
        tmp_path, secure=False, segment_time=0.5, watchdog_ms=None, ride_through_ms=0, bridge_env=clock.env
    )  # the 20 ms watchdog, no ride
    arrivals: list[int] = []
    sub = s.session.declare_subscriber(s.keys.cmd, lambda _: arrivals.append(time.monotonic_ns()))
    try:
        assert "bridge" in s.log("bridge") and s.pid("bridge")
        plan = s.goal(1, FAR)
        assert s.approve(plan.plan_id).accepted
        s.wait_mode("EXECUTING")
        time.sleep(0.5)
        clock.step(step_s)  # mid-stream: a +1 s step used to fire the watchdog at once
        time.sleep(0.5)
        assert s.state.mode == "EXECUTING", s.state.fault
        assert abs(s.state.stamp_ns - time.time_ns() - step_s * 1e9) < 0.2e9  # the bridge's clock did step
        s.kill("planner", signal.SIGSTOP)  # the stream ends; only the watchdog can see it
        held = s.wait_mode("HOLD", timeout=5)
        seen = time.monotonic_ns()
        gap = float(held.fault.split("no valid command for ")[1].split(" ms")[0])
        # the bridge's own measure, on its monotonic clock (a −1 s step used to silence it for a second)
        assert "watchdog" in held.fault and 20.0 <= gap <= 25.0, held.fault
        assert (seen - arrivals[-1]) / 1e6 < 250  # and as the probe saw it: not a second late
    finally:
        s.procs["planner"].send_signal(signal.SIGCONT)
        sub.undeclare()
        s.close()
        clock.close()
