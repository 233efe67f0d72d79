"""The bridge's rules, driven directly: each one must refuse what it is there to refuse.

The plan here is a synthetic VerifiedPlan (bridge.verify derives real ones; see
test_verify): 5 points 0.025 rad apart, streamed at 1 kHz, with a reference torque
of 3 N·m on every joint.
"""

import numpy as np
import pytest

from bridge.errors import BridgeError
from bridge.safety import QUIET, Guard, Limits, Rules
from bridge.verify import Prediction, VerifiedPlan
from planner.planning import interpolate, segment_times, stream_length
from wire.schema import Mode

N, K = 8, 4
NAMES = [f"j{i}" for i in range(N)]
MS = 1_000_000
PATH = np.linspace(np.zeros(N), np.full(N, 0.1), 5)  # 5 points, 0.025 rad apart
SUPPORT = np.linspace(np.zeros(K), np.full(K, 20.0), 5)
RATE = 1000.0
TAU = 3.0


def _plan(plan_id="p1", digest="d" * 64, tau=TAU) -> VerifiedPlan:
    durations = segment_times(PATH, 0.5)
    phases = np.linspace(0.0, 4.0, 17)
    reading = np.zeros((17, K, N))
    return VerifiedPlan(plan_id, digest, RATE, PATH, SUPPORT, durations, phases, np.full((17, N), tau), reading, 0.05, 0.1)


#: the synthetic plan has no robot: its ZMP is where this says (test_verify predicts a real one's)
ZMP = {"m": 0.0}


def _predict(q, tau, ref) -> Prediction:
    return Prediction(ref.pushed(tau), np.zeros(K, bool), ZMP["m"], tuple(f"c{k}" for k in range(K)))


def _guard(**rules) -> Guard:
    lim = Limits(
        q_min=np.full(N, -1.0),
        q_max=np.full(N, 1.0),
        effort=np.full(N, 10.0),
        velocity=np.full(N, 5.0),
        safe_radius=0.15,
        rules=Rules(**({"max_step": 0.03} | rules)),
    )
    return Guard(lim, NAMES, _predict, contacts=K)


def _armed(plan: VerifiedPlan | None = None, **rules) -> Guard:
    plan = _plan() if plan is None else plan
    g = _guard(**rules)
    assert g.saw_plan(plan.plan_id, plan.digest, 0, 0) == ""
    assert g.approve(plan, PATH[0], 0) == (True, "accepted")
    return g


def _cmd(g, seq, now=None, skew=0, **change):
    """Command seq as the planner streams it, received at now (default seq ms), its stamp skewed by `skew` ns."""
    plan = g.stream.plan if g.stream else _plan()
    now = seq * MS if now is None else now
    phase = plan.phase_of(seq)
    fields = dict(
        stamp=now + skew, plan=plan.plan_id, q=interpolate(PATH, phase), tau=plan.tau_at(phase), phase=phase, final=False
    )
    f = fields | change
    return g.command(seq, f["stamp"], f["plan"], f["q"], f["tau"], f["phase"], f["final"], now)


def test_no_motion_without_approval():
    g = _guard()
    d = _cmd(g, 0)
    assert not d.accepted and "no approved plan" in d.reason and g.rejected == 1


def test_only_the_latest_plan_as_shown_is_approved():
    g = _guard()
    assert "no plan has been seen" in g.approve(_plan(), PATH[0], 0)[1]
    g.saw_plan("p1", "a" * 64, 0, 0)
    g.saw_plan("p2", "b" * 64, 0, 0)
    ok, why = g.approve(_plan("p1", "a" * 64), PATH[0], 0)
    assert not ok and "stale" in why and "p2" in why
    ok, why = g.approve(_plan("p2", "c" * 64), PATH[0], 0)
    assert not ok and "is not the plan the bridge has" in why
    assert g.mode == Mode.IDLE and g.refusals["approve-stale"] == 1 and g.refusals["approve-digest"] == 1


def test_another_plan_under_a_seen_id_is_refused_and_the_first_kept():
    g = _guard()
    assert g.saw_plan("p1", "a" * 64, 0, 0) == ""
    assert "already seen with other content" in g.saw_plan("p1", "b" * 64, 0, 0)
    assert g.saw_plan("p1", "a" * 64, 0, 0) == ""  # the same plan again is the same plan
    assert g.latest[1] == "a" * 64 and g.refusals["plan-id-reused"] == 1
    assert g.approve(_plan("p1", "a" * 64), PATH[0], 0)[0]


def test_a_plan_that_starts_elsewhere_is_refused():
    g = _guard()
    g.saw_plan("p1", "d" * 64, 0, 0)
    ok, why = g.approve(_plan(), PATH[0] + 0.1, 0)
    assert not ok and "from the measured configuration" in why


def test_a_valid_stream_runs_to_the_end_and_holds_the_plans_support():
    g = _armed()
    plan = g.stream.plan
    last = stream_length(RATE, plan.durations)
    for seq in range(last + 1):
        d = _cmd(g, seq, final=seq == last)
        assert d.accepted, d.reason
        if seq == 600:
            np.testing.assert_allclose(g.support, interpolate(SUPPORT, plan.phase_of(600)))
    assert g.mode == Mode.IDLE and d.final and g.stream is None and np.all(g.support == SUPPORT[-1])


@pytest.mark.parametrize(
    "change, rule, words",
    [
        (dict(plan="other"), "plan", "is not the approved plan"),
        (dict(q=np.full(N, np.nan)), "nan", "NaN"),
        (dict(tau=np.full(N, np.inf)), "nan", "NaN or infinity"),
        (dict(q=np.zeros(3)), "shape", "must both be (8,)"),
        (dict(q=PATH[1] + 0.05), "path", "strays"),
        (dict(q=np.full(N, 1.5)), "joint-limit", "outside its limits"),
        (dict(tau=np.full(N, 2 * TAU)), "tau", "is not the plan's torque"),
        (dict(tau=np.full(N, 5 * TAU)), "tau", "is not the plan's torque"),
        (dict(tau=np.full(N, 10.0)), "tau", "is not the plan's torque"),  # sign(τ)·effort
        (dict(phase=2.0), "phase", "but the plan is at"),
        (dict(skew=-100 * MS), "stale", "stale"),
        (dict(skew=+100 * MS), "stale", "in the future"),
    ],
)
def test_a_lie_in_a_command_is_refused_and_the_stream_goes_on(change, rule, words):
    g = _armed()
    assert _cmd(g, 0).accepted
    d = _cmd(g, 1, **change)
    assert not d.accepted and words in d.reason and d.q is None
    assert g.stream.last_seq == 0 and g.rejected == 1 and g.refusals[rule] == 1
    assert _cmd(g, 2).accepted  # the genuine stream, unaffected


def test_a_command_the_prediction_puts_outside_the_circle_is_refused_and_the_stream_goes_on():
    """The rule, apart from the physics (test_verify predicts a real robot's): beyond r_s, or NaN, is refused."""
    g = _armed()
    assert _cmd(g, 0).accepted
    try:
        for seq, zmp in ((1, 0.1501), (2, float("nan"))):
            ZMP["m"] = zmp
            d = _cmd(g, seq)
            assert not d.accepted and "outside the safe circle r_s = 0.15" in d.reason and d.q is None
        ZMP["m"] = 0.15
        assert _cmd(g, 3).accepted  # at r_s, where the bridge's fault is not yet
    finally:
        ZMP["m"] = 0.0
    assert g.refusals["zmp"] == 2 and g.stream.last_seq == 3


def test_a_forged_seq_cannot_lock_the_stream_out():
    g = _armed()
    assert _cmd(g, 0).accepted
    for seq in (2**62, 1000):
        d = _cmd(g, seq, now=MS)
        assert not d.accepted and "jumps" in d.reason
    assert _cmd(g, 1).accepted and _cmd(g, 2).accepted
    # a forged seq within the slack is the stream's own for all the bridge knows; it locks the
    # genuine one out for at most seq_slack periods, under the watchdog
    assert _cmd(g, 7, now=3 * MS).accepted
    assert [_cmd(g, s).accepted for s in range(3, 9)] == [False] * 5 + [True]


def test_the_stream_runs_no_faster_than_the_bridges_clock():
    g = _armed()
    for seq in range(0, 400, 4):  # 4 ms of plan time each millisecond of receipt: within the seq slack
        d = _cmd(g, seq, now=seq * MS // 4)
        if not d.accepted:
            break
    # refused once its stream time is max_age (50 ms) ahead of the bridge's clock
    assert "ahead of its stream's start" in d.reason and 0.75 * seq * MS > g.limits.max_age_ns


def test_speed_is_measured_on_the_bridges_clock():
    g = _armed(max_step=0.1)
    assert _cmd(g, 0).accepted
    q = interpolate(PATH, g.stream.plan.phase_of(1)) + np.r_[0.009, np.zeros(N - 1)]  # 9 rad/s over 1 ms, on the path
    d = _cmd(g, 1, q=q)
    assert not d.accepted and "rad/s, beyond its limit" in d.reason
    assert _cmd(g, 2).accepted


def test_a_burst_after_a_network_stall_is_not_speed():
    g = _armed()
    assert _cmd(g, 0).accepted
    for seq in range(1, 30):  # 29 commands of 1 ms each arrive at once, 30 ms late
        assert _cmd(g, seq, now=30 * MS, skew=(seq - 30) * MS).accepted, g.last_reject


@pytest.mark.parametrize("skew_ms", [-45, 45])
def test_a_clock_skew_between_the_machines_neither_refuses_fresh_nor_passes_old_commands(skew_ms):
    g = _guard()
    g.saw_plan("p1", "d" * 64, 0, skew_ms * MS)  # the plan, stamped by the planner's skewed clock
    g.approve(_plan(), PATH[0], 0)
    for seq in range(10):
        assert _cmd(g, seq, skew=skew_ms * MS).accepted, g.last_reject
    d = _cmd(g, 100, now=100 * MS, skew=(skew_ms - 90) * MS)  # stamped 90 ms before its receipt
    assert not d.accepted and "stale" in d.reason


def test_replayed_and_backward_commands_are_rejected():
    g = _armed()
    assert "jumps from -1" in _cmd(g, 5).reason  # a stream starts at seq 0, give or take the slack
    assert _cmd(g, 3).accepted
    assert "replayed" in _cmd(g, 3, now=6 * MS).reason
    assert "replayed" in _cmd(g, 2, now=6 * MS).reason


@pytest.mark.parametrize("gap_ms", [1, 9])
def test_a_flip_across_the_path_within_its_tolerance_is_refused(gap_ms):
    g = _armed(max_step=0.03)
    side = np.r_[0.019, np.zeros(N - 1)]
    assert _cmd(g, 0, now=10 * MS, q=PATH[0] - side).accepted  # 0.019 rad off the path: within its tolerance
    # the other side, 0.038 rad away: 1 ms later (38 rad/s), or 9 ms later (4.2 rad/s, within the 5 rad/s)
    q = interpolate(PATH, g.stream.plan.phase_of(gap_ms)) + side
    d = _cmd(g, gap_ms, now=(10 + gap_ms) * MS, q=q)
    assert not d.accepted and "j0 steps 0.038 rad from where the robot was sent (limit 0.03)" in d.reason
    assert g.refusals["step"] == 1


def test_a_step_within_the_step_limit_but_too_fast_is_refused_as_speed():
    g = _armed(max_step=0.05)
    side = np.r_[0.019, np.zeros(N - 1)]
    assert _cmd(g, 0, now=10 * MS, q=PATH[0] - side).accepted
    d = _cmd(g, 1, now=11 * MS, q=interpolate(PATH, g.stream.plan.phase_of(1)) + side)
    assert not d.accepted and "38.05 rad/s, beyond its limit" in d.reason and g.refusals["velocity"] == 1


def test_a_command_that_lags_where_the_bridge_is_on_the_path_is_refused_as_a_jump():
    g = _armed(max_step=0.03, watchdog_ms=1_000.0, ride_through_ms=0)
    for seq in range(11):
        assert _cmd(g, seq).accepted
    # 690 ms on, seq 11 (the path at 11 ms, 0.0345 rad behind where the bridge's clock is on it) arrives fresh
    d = _cmd(g, 11, now=700 * MS)
    assert not d.accepted and "0.034 rad from where the bridge is on the path (limit 0.03)" in d.reason
    # and the command due now is as far from where the robot was sent: without a ride through the
    # gap, no command moves the robot a stall's worth at once (the watchdog holds)
    d = _cmd(g, 700)
    assert not d.accepted and "steps 0.035 rad from where the robot was sent" in d.reason
    assert g.refusals["jump"] == 1 and g.refusals["step"] == 1


def test_torque_is_clamped_and_reported():
    plan = _plan(tau=-25.0)
    g = _armed(plan)
    d = _cmd(g, 0)
    assert d.accepted and np.all(d.tau == -10.0) and d.clamped == NAMES


def test_watchdog_holds_on_the_monotonic_clock():
    g = _armed()
    assert _cmd(g, 0).accepted
    assert g.tick(19 * MS).fault == "" and g.mode == Mode.EXECUTING
    assert "watchdog" in g.tick(21 * MS).fault and g.mode == Mode.HOLD
    assert "no approved plan" in _cmd(g, 1, now=22 * MS).reason


def test_an_approval_without_stream_times_out():
    g = _armed()
    assert "no command stream" in g.tick(2_000 * MS).fault and g.mode == Mode.HOLD


def test_abort_latches_until_reset_and_reset_is_refused_while_moving():
    g = _armed()
    assert _cmd(g, 0).accepted
    assert "executing; abort it first" in g.reset() and g.mode == Mode.EXECUTING
    assert g.abort("alice", "test") == "aborted by alice: test"
    assert g.mode == Mode.ABORTED
    assert not _cmd(g, 1).accepted
    g.saw_plan("p2", "e" * 64, MS, MS)
    ok, why = g.approve(_plan("p2", "e" * 64), PATH[0], MS)
    assert not ok and "reset it first" in why
    g.tick(10_000 * MS)
    assert g.mode == Mode.ABORTED
    assert g.reset() == ""
    assert g.mode == Mode.IDLE and g.approve(_plan("p2", "e" * 64), PATH[0], MS)[0]


def test_planner_lost_holds_only_while_moving():
    g = _guard()
    assert g.planner_lost() == "" and g.mode == Mode.IDLE
    g = _armed()
    assert "liveliness" in g.planner_lost() and g.mode == Mode.HOLD


@pytest.mark.parametrize("distance", [0.1501, float("nan")])
@pytest.mark.parametrize("mode", ["armed", "idle", "aborted"])
def test_zmp_outside_the_circle_is_a_latched_fault_in_every_mode(distance, mode):
    g = _armed() if mode == "armed" else _guard()
    if mode == "aborted":
        g.abort("bob", "")
    assert "outside the safe circle" in g.check_zmp(distance)
    assert g.mode == Mode.FAULT
    assert g.check_zmp(0.0) == "" and g.mode == Mode.FAULT
    assert "still FAULT" in g.abort("carol", "") and g.mode == Mode.FAULT


def test_a_backend_fault_latches():
    g = _armed()
    assert "backend: measure raised" in g.backend_failed("measure raised OSError") and g.mode == Mode.FAULT


# -- the ride-through -----------------------------------------------------------------


def _streaming(until: int = 10, **rules) -> Guard:
    """Armed, the planner's token seen, and the genuine stream accepted up to seq `until`, on time."""
    g = _armed(**rules)
    g.planner_up()
    for seq in range(until + 1):
        assert _cmd(g, seq).accepted, g.last_reject
    return g


def _reference(g: Guard, t: float) -> tuple[np.ndarray, np.ndarray]:
    """The verified plan t s into its stream: (q, τ)."""
    plan = g.stream.plan
    at = plan.at(plan.phase_at(t))
    return at.q, at.tau


def test_a_quiet_stream_is_ridden_through_on_the_verified_plan_then_held():
    g = _streaming()
    assert g.tick(15 * MS).ride is None and not g.riding  # 5 ms after seq 10: the period and the 4 ms margin
    for now_ms in range(16, 116):
        tick = g.tick(now_ms * MS)
        assert tick.fault == "" and tick.ride is not None and g.riding and tick.began == (now_ms == 16)
        q, tau = _reference(g, now_ms / 1e3)
        np.testing.assert_allclose(tick.ride.q, q, rtol=0, atol=1e-15)
        np.testing.assert_allclose(tick.ride.tau, tau, rtol=0, atol=1e-12)
        assert tick.ride.t == pytest.approx(now_ms / 1e3) and g.mode == Mode.EXECUTING
    assert g.phase == pytest.approx(g.stream.plan.phase_at(0.115)) and g.snapshot()["ridden_ms"] == pytest.approx(99.0)
    held = g.tick(116 * MS)  # 106 ms without a valid command: the period, the margin and 100 ms ridden
    assert "watchdog: no valid command for 106.0 ms, after 100.0 ms ridden through" == held.fault and held.ride is None
    assert g.mode == Mode.HOLD and g.rides == 1 and not g.riding


def test_the_stream_takes_over_from_a_ride_without_a_jump_or_a_refusal():
    g = _streaming()
    for now_ms in range(16, 60):
        assert g.tick(now_ms * MS).ride is not None
    # the planner resumes at the tick due now (it skips the ones it missed), 0.3 ms late
    d = _cmd(g, 60, now=60 * MS + 300_000)
    assert d.accepted, d.reason
    assert not g.riding and g.rides == 1 and g.snapshot()["ridden_ms"] == pytest.approx(44.3)
    assert g.tick(61 * MS).ride is None and _cmd(g, 61).accepted and g.rejected == 0


def test_the_stream_is_accepted_after_a_ride_where_the_old_jump_rule_locked_it_out():
    """Before the ride-through, the jump was measured from the last accepted command: once the path had
    moved max_step past it, no genuine command could be accepted again."""
    g = _streaming(max_step=0.004)
    stalled = _reference(g, 0.1)[0] - _reference(g, 0.010)[0]
    assert np.abs(stalled).max() > g.limits.rules.max_step  # 90 ms of the path: 0.0045 rad, past the 0.004 rad step
    for now_ms in range(16, 100):
        assert g.tick(now_ms * MS).ride is not None
    assert _cmd(g, 100).accepted, g.last_reject
    assert g.rejected == 0 and not g.riding


def test_a_command_from_behind_the_ride_is_refused_and_the_robot_is_not_taken_back():
    g = _streaming()
    for now_ms in range(16, 40):
        g.tick(now_ms * MS)
    d = _cmd(g, 20, now=40 * MS)  # delayed on the way, 19 ms behind where the ride has taken the robot
    assert not d.accepted and "19.0 ms behind where the bridge's ride-through has taken the robot" in d.reason
    assert g.refusals["behind"] == 1 and g.riding
    assert _cmd(g, 38, now=40 * MS).accepted  # 1 ms behind: within the margin, and it takes over


def test_no_ride_through_without_the_planners_token():
    g = _streaming()
    assert "liveliness" in g.planner_lost() and g.mode == Mode.HOLD  # its loss holds at once
    g = _armed()  # the token never seen: only the watchdog
    assert _cmd(g, 0).accepted
    assert g.tick(19 * MS).ride is None and "watchdog: no valid command for 21.0 ms" == g.tick(21 * MS).fault


def test_no_ride_through_when_it_is_switched_off():
    g = _streaming(ride_through_ms=0)
    assert g.tick(29 * MS).ride is None and "watchdog: no valid command for 21.0 ms" == g.tick(31 * MS).fault


def test_an_abort_or_a_fault_during_a_ride_holds_at_once():
    g = _streaming()
    assert g.tick(20 * MS).ride is not None
    assert "aborted by alice" in g.abort("alice", "") and g.mode == Mode.ABORTED
    assert g.tick(21 * MS) is QUIET and g.tick(22 * MS) is QUIET and not g.riding
    g = _streaming()
    assert g.tick(20 * MS).ride is not None
    assert "outside the safe circle" in g.check_zmp(0.2) and g.tick(21 * MS).ride is None and g.mode == Mode.FAULT


def test_a_ride_through_the_prediction_puts_outside_the_circle_holds():
    g = _streaming()
    ZMP["m"] = 0.1501
    try:
        tick = g.tick(20 * MS)
    finally:
        ZMP["m"] = 0.0
    assert tick.ride is None and "ride-through at phase" in tick.fault and "outside the safe circle" in tick.fault
    assert g.mode == Mode.HOLD


@pytest.mark.parametrize("off, rides", [(0.019, True), (0.04, False)])
def test_a_ride_that_would_snap_the_robot_back_to_the_path_too_fast_holds(off, rides):
    g = _armed(path_tolerance=0.05, max_step=0.05)
    g.planner_up()
    assert _cmd(g, 0).accepted
    # 9 ms later, off the path by `off` (within the tolerance, and within 5 rad/s of seq 0)
    assert _cmd(g, 9, q=interpolate(PATH, g.stream.plan.phase_of(9)) + np.r_[off, np.zeros(N - 1)]).accepted
    tick = g.tick(
        15 * MS
    )  # back on the path in 6 ms: 3.1 rad/s from 0.019 rad, 6.6 rad/s from 0.04 (the path moves 0.0003 rad meanwhile)
    if rides:
        assert tick.ride is not None and tick.fault == "", tick.fault
    else:
        assert tick.ride is None and "ride-through at phase" in tick.fault and "j0 at 6.62 rad/s, beyond its limit" in tick.fault
        assert g.mode == Mode.HOLD


def test_a_ride_waits_at_the_paths_end_for_the_final_command():
    g = _armed()
    g.planner_up()
    plan = g.stream.plan
    last = stream_length(RATE, plan.durations)
    for seq in range(last - 20):
        assert _cmd(g, seq).accepted
    for now_ms in range(last - 14, last + 60):
        tick = g.tick(now_ms * MS)
        assert tick.ride is not None and tick.ride.t <= plan.duration
    np.testing.assert_array_equal(tick.ride.q, PATH[-1])
    d = _cmd(g, last, now=(last + 60) * MS, final=True)
    assert d.accepted and d.final and g.mode == Mode.IDLE and g.stream is None


def test_a_command_received_before_a_ride_began_and_checked_after_it_ends_the_ride_at_zero():
    g = _streaming()
    assert g.tick(16 * MS).began
    d = _cmd(g, 16, now=16 * MS - 100_000)  # received 0.1 ms before the ride's first tick, checked after it
    assert d.accepted and not g.riding and g.snapshot()["ridden_ms"] == 0.0


def test_one_valid_command_per_ride_cannot_keep_the_bridge_riding():
    """A sender that lands one valid command every ride-through (the genuine stream stalled) rides on the
    budget the stream had, and then holds."""
    g = _streaming()
    last, now_ms, held = 10, 10, ""
    for _ in range(5):
        for now_ms in range(last + 6, last + 100):
            tick = g.tick(now_ms * MS)
            if tick.fault:
                held = tick.fault
                break
        if held:
            break
        last = now_ms + 1
        assert _cmd(g, last).accepted, g.last_reject  # one valid command, 95 ms after the last
    assert "all the ride-through left" in held and g.mode == Mode.HOLD, held
    assert now_ms < 10 + 2 * 100, now_ms  # within the second ride: the first spent the budget


def test_the_live_stream_earns_the_ride_through_back():
    g = _streaming()
    for now_ms in range(16, 66):  # a 50 ms ride
        assert g.tick(now_ms * MS).ride is not None
    assert _cmd(g, 66).accepted and g.stream.ride_budget_ns == pytest.approx(50 * MS, abs=MS)
    for seq in range(67, 567):  # 500 ms of live stream earn 50 ms back, up to the 100 ms
        assert _cmd(g, seq).accepted
    assert g.stream.ride_budget_ns == pytest.approx(100 * MS, abs=MS)


@pytest.mark.parametrize(
    "rules, words",
    [
        (dict(ride_through_ms=float("nan")), "ride_through_ms must be in [0, 1000], not nan"),
        (dict(ride_through_ms=float("inf")), "ride_through_ms must be in [0, 1000], not inf"),
        (dict(ride_through_ms=-1.0), "ride_through_ms must be in [0, 1000]"),
        (dict(watchdog_ms=float("nan")), "watchdog_ms must be a finite number > 0, not nan"),
        (dict(max_step=0.0), "max_step must be a finite number > 0"),
        (dict(ride_refill=2.0), "ride_refill must be in [0, 1]"),
    ],
)
def test_rules_that_would_switch_a_check_off_are_refused_at_start(rules, words):
    with pytest.raises(BridgeError, match=words.replace("[", "\\[").replace("]", "\\]")):
        Rules(**rules)


def test_a_ride_sends_the_equilibrium_at_its_reference_when_the_guard_has_one():
    """The product's guard (Guard.of) rides with the equilibrium at q and the plan's γ there: what the planner
    streams at that phase, not the verified torque's interpolation between its samples."""
    g = _streaming()
    seen = []

    def equilibrium(q, gamma):
        seen.append((q.copy(), gamma.copy()))
        return np.full(N, 1.5)

    g.equilibrium = equilibrium
    tick = g.tick(20 * MS)
    plan = g.stream.plan
    at = plan.at(plan.phase_at(0.020))
    assert np.all(tick.ride.tau == 1.5) and len(seen) == 1
    np.testing.assert_allclose(seen[0][0], at.q, atol=1e-15)
    np.testing.assert_allclose(seen[0][1], at.support, atol=1e-12)
