"""The app's rules, driven directly: control, Approve, and what an infeasible goal shows."""

import numpy as np
import pytest

from app.supervisor import Supervisor, View
from tests.app.messages import plan as _plan
from tests.app.messages import state as _state
from wire import schema

N, K = 8, 4
ARMS = ["left", "left", "right", "right"]


def _sup(bridge_alive=True, plot_period=0.0) -> Supervisor:
    s = Supervisor([f"j{i}" for i in range(N)], ARMS, np.full(N, 10.0), plot_period=plot_period)
    s.on_alive("bridge", bridge_alive)
    s.on_alive("planner", True)
    return s


def test_the_first_browser_holds_control_and_take_control_moves_it():
    s = _sup()
    s.connected("1")
    s.connected("2")
    assert s.owner == "1"
    assert "observer" in s.release_goal("2", [0, 1])
    s.take_control("2")
    assert isinstance(s.release_goal("2", [0, 1]), schema.Goal)
    assert "observer" in s.release_goal("1", [0, 1])
    s.disconnected("2")
    assert s.owner is None


def test_observers_cannot_approve_or_reset():
    s = _sup()
    s.connected("1")
    s.release_goal("1", [0, 1])
    s.on_plan(_plan(1))
    s.on_state(_state())
    assert s.approve_check("1")[0]
    ok, why = s.approve_check("2")
    assert not ok and "observer" in why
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
