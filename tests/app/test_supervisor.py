"""The app's rules, driven directly: who may command, control, Approve, and what an infeasible goal shows."""

import numpy as np
import pytest

from app.supervisor import Supervisor, View
from app.users import Role, User
from tests.app.messages import plan as _plan
from tests.app.messages import state as _state
from wire import schema

N, K = 8, 4
ARMS = ["left", "left", "right", "right"]
ALICE, BOB, OLIVE = User("alice", Role.SUPERVISOR), User("bob", Role.SUPERVISOR), User("olive", Role.OBSERVER)


def _sup(bridge_alive=True, plot_period=0.0, people=None) -> Supervisor:
    """Browsers 1 and 4 are alice's, 2 is bob's (supervisors), 3 is olive's (an observer)."""
    people = {"1": ALICE, "2": BOB, "3": OLIVE, "4": ALICE} if people is None else people
    s = Supervisor([f"j{i}" for i in range(N)], ARMS, np.full(N, 10.0), plot_period=plot_period, people=people.get)
    s.on_alive("bridge", bridge_alive)
    s.on_alive("planner", True)
    return s


def test_the_first_supervisor_browser_holds_control_and_only_the_holder_commands():
    s = _sup()
    assert not s.connected("3").ok and s.owner is None  # an observer's browser never takes control
    change = s.connected("1")
    assert change.ok and "alice took control" in change.text and s.owner == "1"
    assert not s.connected("2").ok and s.owner == "1"  # bob's does not take it from alice
    assert "bob does not hold control (alice (browser 1) holds it)" in s.release_goal("2", [0, 1])
    assert isinstance(s.release_goal("1", [0, 1]), schema.Goal)
    change = s.disconnected("1")
    assert change.ok and "nobody holds control" in change.text and s.owner is None
    assert not s.disconnected("2").ok  # not the holder: nothing to record


def test_an_observer_commands_nothing_but_abort():
    s = _sup()
    s.connected("1")
    goal = s.release_goal("1", [0, 1])
    s.on_plan(_plan(goal.goal_id))
    s.on_state(_state("HOLD"))
    assert s.approve_check("1")[0] and s.replan_check("1")[0]
    take = s.take_control("3")
    assert not take.ok and take.holder is None and "olive is an observer" in take.text
    assert s.owner == "1"
    for refused in (s.release_goal("3", [0, 1]), s.approve_check("3")[1], s.replan_check("3")[1], s.replan("3")):
        assert refused == "olive is an observer: observers command nothing but Abort and E-STOP"
    s.on_state(_state("ABORTED"))
    assert s.reset_check("1")[0]
    ok, why = s.reset_check("3")
    assert not ok and "olive is an observer" in why
    assert not s.release_control("3").ok and s.owner == "1"
    assert s.who_of("3") == "olive"  # its Abort goes out under its name


def test_taking_control_from_a_supervisor_needs_their_release_or_a_recorded_override():
    s = _sup()
    s.connected("1")
    take = s.take_control("2")
    assert not take.ok and take.holder == ALICE and "alice holds control: ask alice to release it, or override" in take.text
    assert s.owner == "1"
    assert not s.release_control("2").ok  # only the holder releases
    released = s.release_control("1")
    assert released.ok and released.text == "control: alice released control" and s.owner is None
    assert s.take_control("2").ok and s.owner == "2"
    # alice overrides bob: the text names both, for the record
    override = s.override("1", BOB)
    assert override.ok and override.text.startswith("override: alice took control from bob") and s.owner == "1"
    # an override confirmed against a holder who is no longer the holder does nothing
    stale = s.override("2", BOB)
    assert not stale.ok and "no longer bob's (alice holds it)" in stale.text and s.owner == "1"
    assert not s.override("3", ALICE).ok and s.owner == "1"  # an observer cannot override


def test_a_reload_keeps_control_with_the_same_person():
    s = _sup()
    s.connected("1")
    s.connected("2")
    s.connected("4")  # alice reloads: her new page connects before the old one closes
    assert s.owner == "1"
    change = s.disconnected("1")
    assert change.ok and change.text == "control: alice's browser 1 closed: alice's browser 4 holds control"
    assert s.owner == "4"
    s.disconnected("4")  # bob's browser is not alice's: nobody holds control
    assert s.owner is None and not s.connected("3").ok


def test_another_browser_of_the_holder_takes_control_without_an_override():
    s = _sup()
    s.connected("1")
    take = s.take_control("4")
    assert take.ok and s.owner == "4"
    assert "alice does not hold control" in s.release_goal("1", [0, 1])


def test_a_holder_whose_login_ended_holds_nothing():
    people = {"1": ALICE, "2": BOB}
    s = _sup(people=people)
    s.connected("1")
    del people["1"]  # alice's session expired, or alice was removed
    assert "login ended" in s.release_goal("1", [0, 1])
    assert s.holder_text() == "nobody"
    assert s.changes() == ["control: alice's login ended (expired, or the user was removed): nobody holds control"]
    assert s.changes() == []  # said once
    assert s.take_control("2").ok and s.owner == "2"  # no override needed: nobody active held it
    assert s.who_of("1") == "app:1"  # its Abort still goes out, under the browser's id


def test_goals_carry_the_users_name():
    s = _sup()
    s.connected("1")
    assert s.release_goal("1", [0, 1]).who == "alice"


def test_a_state_whose_seq_does_not_go_up_is_not_shown_and_is_flagged():
    s = _sup()
    assert s.on_state(_state("IDLE", seq=10)) and s.on_state(_state("HOLD", seq=11))
    assert not s.on_state(_state("EXECUTING", seq=11))  # repeated
    assert s.live.mode == "HOLD"
    assert s.seq_warning.count == 1 and "seq 11 repeats seq 11" in s.seq_warning.text(s.seq_warning.at)
    assert not s.on_state(_state("FAULT", seq=3))  # backwards
    assert s.live.mode == "HOLD" and s.seq_warning.count == 2
    shown = s.seq_warning.text(0.0)
    assert "2 bridge state(s) not shown" in shown and "seq 3 goes backwards from seq 11" in shown
    assert s.on_state(_state("IDLE", seq=12)) and s.live.mode == "IDLE"
    # a restarted bridge starts again at 0: its token goes, then comes back
    assert not s.on_state(_state("IDLE", seq=0))
    s.on_alive("bridge", False)
    assert not s.on_state(_state("IDLE", seq=0))  # not while it is gone: only its return starts the count again
    s.on_alive("bridge", True)
    assert s.seq_warning is None
    assert s.on_state(_state("ARMED", seq=0)) and s.live.mode == "ARMED"


def test_a_supervisor_without_control_cannot_approve_or_reset():
    s = _sup()
    s.connected("1")
    s.release_goal("1", [0, 1])
    s.on_plan(_plan(1))
    s.on_state(_state())
    assert s.approve_check("1")[0]
    ok, why = s.approve_check("2")
    assert not ok and "bob does not hold control" in why
    s.on_state(_state("ABORTED"))
    assert s.reset_check("1")[0] and not s.reset_check("2")[0]


def test_approve_only_for_a_feasible_preview_of_the_current_goal():
    s = _sup()
    s.connected("1")
    s.on_state(_state())
    assert "no preview" in s.approve_check("1")[1]
    g1 = s.release_goal("1", [0, 1])
    assert s.view() == View.PLANNING and "planning" in s.approve_check("1")[1]
    g2 = s.release_goal("1", [0, 1.1])  # a new drag replaces the goal
    assert not s.on_plan(_plan(g1.goal_id))  # the older goal's preview is dropped
    assert s.preview is None
    assert s.on_plan(_plan(g2.goal_id))
    assert s.view() == View.PREVIEW and s.approve_check("1") == (True, f"approve plan p{g2.goal_id}")
    s.on_state(_state("EXECUTING"))
    assert not s.approve_check("1")[0] and s.view() == View.EXECUTING


def test_no_approval_without_a_live_bridge():
    s = _sup(bridge_alive=False)
    s.connected("1")
    g = s.release_goal("1", [0, 1])
    s.on_plan(_plan(g.goal_id))
    ok, why = s.approve_check("1")
    assert not ok and "bridge is not alive" in why


def test_an_infeasible_goal_is_red_with_the_constraint_named():
    s = _sup()
    s.connected("1")
    g = s.release_goal("1", [0, 1.8])
    assert s.goal_color() == (160, 160, 160)
    s.on_plan(_plan(g.goal_id, feasible=False, reason="waypoint 1: ZMP ..."))
    assert s.goal_color() == (220, 40, 40)
    assert "outside the safe circle" in s.failure_text() and "waypoint 1" in s.failure_text()
    ok, why = s.approve_check("1")
    assert not ok and "not feasible" in why


def test_a_new_goal_is_refused_during_execution_and_bad_targets_are_named():
    s = _sup()
    s.connected("1")
    s.on_state(_state("EXECUTING"))
    assert "executing" in s.release_goal("1", [0, 1])
    s.on_state(_state("IDLE"))
    assert "two finite numbers" in s.release_goal("1", [np.nan, 1.0])


@pytest.mark.parametrize(
    "mode, view", [("ARMED", View.EXECUTING), ("HOLD", View.HOLD), ("FAULT", View.FAULT), ("ABORTED", View.ABORTED)]
)
def test_the_view_follows_the_bridge(mode, view):
    s = _sup()
    s.on_state(_state(mode))
    assert s.view() == view


def test_plot_history_has_one_row_per_series():
    s = _sup()
    for _ in range(3):
        s.on_state(_state())
    d = s.plot_data()
    assert d.shape == (1 + 2 + 2 + 1, 3)  # t, two arms, ‖τ‖, its limit, ZMP distance
    np.testing.assert_allclose(d[3], np.sqrt(8))  # ‖τ‖ of eight ones
    np.testing.assert_allclose(d[4], np.sqrt(8) / 0.1)  # a joint saturates at 10x


def test_the_plots_are_sampled_not_fed_every_state():
    s = _sup(plot_period=10.0)
    for _ in range(5):
        s.on_state(_state())
    assert s.plot_data().shape[1] == 1


def test_the_gizmo_says_reached_short_or_infeasible():
    from app import palette
    from app.supervisor import Verdict

    s = _sup()
    s.connected("1")
    for plan, verdict, color in (
        (dict(final_error=0.004), Verdict.REACHED, palette.GREEN),
        (dict(final_error=0.034, binding=["reach: the arms alone get it no nearer than 3.4 cm"]), Verdict.SHORT, palette.AMBER),
        (dict(feasible=False, reason="waypoint 1: ZMP"), Verdict.INFEASIBLE, palette.RED),
    ):
        g = s.release_goal("1", [0, 1])
        assert s.verdict() == Verdict.PENDING
        s.on_plan(_plan(g.goal_id, **plan))
        assert s.verdict() == verdict and s.goal_color() == color
    s.release_goal("1", [0, 1])
    s.on_plan(_plan(s.goal_id, final_error=0.034, binding=["reach: the arms alone get it no nearer than 3.4 cm"]))
    s.on_state(_state())
    assert s.approve_check("1")[0]  # approvable: the GUI asks for the confirmation
    assert s.confirm_text() == "ends 3.4 cm short of the target: reach: the arms alone get it no nearer than 3.4 cm"


def test_an_executed_plan_is_done_its_ghost_gone_and_where_the_bar_ended_said():
    s = _sup()
    s.connected("1")
    g = s.release_goal("1", [0, 1])
    s.on_plan(_plan(g.goal_id, final_error=0.004))
    s.on_state(_state())
    assert s.view() == View.PREVIEW
    s.approved(f"p{g.goal_id}")
    s.on_state(_state("EXECUTING", plan_id=f"p{g.goal_id}"))
    s.on_state(_state("IDLE", bar=(0.0, 0.99, 1.1)))
    assert s.view() == View.IDLE and s.done[0] == f"p{g.goal_id}"
    assert s.outcome() == f"plan p{g.goal_id} executed: the bar ended at (0.000, 0.990), 1.0 cm from the target"


def test_replan_sends_the_same_target_from_where_the_robot_is():
    s = _sup()
    s.connected("1")
    assert not s.replan_check("1")[0]
    first = s.release_goal("1", [0.1, 0.9])
    s.on_plan(_plan(first.goal_id))
    s.on_state(_state("ABORTED"))
    assert "reset it first" in s.replan("1") and not s.replan_check("1")[0]
    s.on_state(_state("HOLD"))
    assert s.replan_check("1")[0] and not s.replan_check("2")[0]
    again = s.replan("1")
    assert again.goal_id == first.goal_id + 1 and again.target == first.target


def test_a_constant_value_gets_a_sensible_plot_range():
    s = _sup()
    for _ in range(5):
        s.on_state(_state(tau=np.full(N, 19.29 / np.sqrt(N))))
    (f_lo, f_hi), (t_lo, t_hi), (z_lo, z_hi) = s.plot_ranges()
    eps = 1e-9  # of rounding
    assert f_hi - f_lo >= 10.0 - eps and f_lo >= 0.0
    assert t_hi - t_lo >= 10.0 - eps and t_lo <= 19.29 <= t_hi
    assert z_hi - z_lo >= 0.05 - eps and z_lo <= 0.1 <= z_hi


def test_a_preview_before_this_apps_first_goal_is_the_present_and_the_next_goal_follows_it():
    """An app started (or restarted) after a goal was planned shows that preview, and numbers its own goals after it."""
    s = _sup()
    s.connected("1")
    s.on_state(_state())
    assert s.on_plan(_plan(7))  # goal 7 was sent before this app started
    assert s.goal_id == 7 and s.view() == View.PREVIEW and s.approve_check("1") == (True, "approve plan p7")
    np.testing.assert_array_equal(s.take_adopted(), [0.0, 1.0])  # the gizmo goes to its goal, once
    assert s.take_adopted() is None
    assert not s.on_plan(_plan(6))  # from here only the current goal's previews count
    assert s.release_goal("1", [0, 1.1]).goal_id == 8
    assert not s.on_plan(_plan(7)) and s.preview.goal_id == 7  # drawn until goal 8's comes...
    assert s.approve_check("1") == (False, "planning the current goal")  # ...never approved
    assert s.on_plan(_plan(8)) and s.take_adopted() is None  # its own goal: nothing adopted


def test_a_preview_while_this_app_plans_its_own_goal_is_not_adopted():
    s = _sup()
    s.connected("1")
    s.release_goal("1", [0, 1])  # goal 1, being planned
    assert not s.on_plan(_plan(5)) and s.goal_id == 1 and s.take_adopted() is None
