"""The bridge's rules, driven directly: each one must refuse what it is there to refuse."""

import numpy as np
import pytest

from bridge.safety import Guard, Limits, Rules
from wire.schema import Mode

N = 8
NAMES = [f"j{i}" for i in range(N)]
MS = 1_000_000
PATH = np.linspace(np.zeros(N), np.full(N, 0.1), 5)  # 5 waypoints, 0.025 rad apart


def _guard(**kw) -> Guard:
    lim = Limits(
        q_min=np.full(N, -1.0),
        q_max=np.full(N, 1.0),
        effort=np.full(N, 10.0),
        safe_radius=0.15,
        rules=Rules(max_step=0.03, **kw),
    )
    return Guard(lim, NAMES)


def _armed(now=0) -> Guard:
    g = _guard()
    g.saw_plan("p1", True, PATH)
    assert g.approve("p1", PATH[0], now) == (True, "accepted")
    return g


def _cmd(g, seq, phase, now, q=None, tau=None, plan="p1", stamp=None, final=False):
    q = PATH[0] + phase * 0.025 if q is None else q
    tau = np.zeros(N) if tau is None else tau
    return g.command(seq, now if stamp is None else stamp, plan, q, tau, phase, final, now)


def test_no_motion_without_approval():
    g = _guard()
    d = _cmd(g, 0, 0.0, 0)
    assert not d.accepted and "no approved plan" in d.reason and g.rejected == 1


def test_only_the_latest_feasible_plan_is_approved():
    g = _guard()
    assert g.approve("p1", PATH[0], 0) == (False, "no plan has been seen on `plan`")
    g.saw_plan("p1", True, PATH)
    g.saw_plan("p2", True, PATH)
    ok, why = g.approve("p1", PATH[0], 0)
    assert not ok and "stale" in why and "p2" in why
    g.saw_plan("p3", False, PATH)
    ok, why = g.approve("p3", PATH[0], 0)
    assert not ok and "not feasible" in why
    assert g.mode == Mode.IDLE


def test_a_plan_that_starts_elsewhere_is_refused():
    g = _guard()
    g.saw_plan("p1", True, PATH)
    ok, why = g.approve("p1", PATH[0] + 0.1, 0)
    assert not ok and "from the measured configuration" in why


def test_a_valid_stream_runs_to_the_end():
    g = _armed()
    for seq, phase in enumerate(np.linspace(0, 4, 17)):
        d = _cmd(g, seq, phase, seq * MS, final=seq == 16)
        assert d.accepted, d.reason
    assert g.mode == Mode.IDLE and d.final and g.approved is None


@pytest.mark.parametrize(
    "change, words",
    [
        (dict(plan="other"), "is not the approved plan"),
        (dict(stamp=-100 * MS), "stale"),
        (dict(q=np.full(N, np.nan)), "NaN"),
        (dict(tau=np.full(N, np.inf)), "NaN or infinity"),
        (dict(q=np.zeros(3)), "must both be (8,)"),
        (dict(q=PATH[1] + 0.05), "strays"),
        (dict(q=np.full(N, 1.5)), "outside its limits"),
    ],
)
def test_bad_commands_are_rejected_and_do_not_count(change, words):
    g = _armed()
    assert _cmd(g, 0, 0.0, 0).accepted
    d = _cmd(g, 1, 1.0, MS, **change)
    assert not d.accepted and words in d.reason and d.q is None
    assert g.last_seq == 0 and g.rejected == 1


def test_replayed_and_backward_commands_are_rejected():
    g = _armed()
    assert _cmd(g, 5, 1.0, 0).accepted
    assert "replayed" in _cmd(g, 5, 1.0, MS).reason
    assert "replayed" in _cmd(g, 4, 1.0, MS).reason
    assert "phase" in _cmd(g, 6, 0.5, MS).reason


def test_jumps_are_rejected_even_on_the_path():
    g = _armed()
    d = _cmd(g, 0, 4.0, 0)  # the end of the path, 0.1 rad from the start in one command
    assert not d.accepted and "jumps" in d.reason


def test_torque_is_clamped_and_reported():
    g = _armed()
    tau = np.zeros(N)
    tau[2] = -25.0
    d = _cmd(g, 0, 0.0, 0, tau=tau)
    assert d.accepted and d.tau[2] == -10.0 and d.clamped == ["j2"]


def test_watchdog_holds_the_last_configuration():
    g = _armed()
    assert _cmd(g, 0, 0.0, 0).accepted
    assert g.tick(19 * MS) == "" and g.mode == Mode.EXECUTING
    assert "watchdog" in g.tick(21 * MS) and g.mode == Mode.HOLD
    assert "no approved plan" in _cmd(g, 1, 0.1, 22 * MS).reason


def test_an_approval_without_stream_times_out():
    g = _armed()
    assert "no command stream" in g.tick(2_000 * MS) and g.mode == Mode.HOLD


def test_abort_latches_until_reset():
    g = _armed()
    assert _cmd(g, 0, 0.0, 0).accepted
    assert g.abort("alice", "test") == "aborted by alice: test"
    assert g.mode == Mode.ABORTED
    assert not _cmd(g, 1, 0.1, MS).accepted
    g.saw_plan("p2", True, PATH)
    ok, why = g.approve("p2", PATH[0], MS)
    assert not ok and "reset it first" in why
    g.tick(10_000 * MS)
    assert g.mode == Mode.ABORTED
    g.reset()
    assert g.mode == Mode.IDLE and g.approve("p2", PATH[0], MS)[0]


def test_planner_lost_holds_only_while_moving():
    g = _guard()
    assert g.planner_lost() == "" and g.mode == Mode.IDLE
    g = _armed()
    assert "liveliness" in g.planner_lost() and g.mode == Mode.HOLD


@pytest.mark.parametrize("distance", [0.1501, float("nan")])
def test_zmp_outside_the_circle_is_a_latched_fault(distance):
    g = _armed()
    assert "outside the safe circle" in g.check_zmp(distance)
    assert g.mode == Mode.FAULT
    assert g.check_zmp(0.0) == "" and g.mode == Mode.FAULT
