"""The settle phase (planner.planning.settle) and what binds (planner.planning.binding): a goal is reached, or its
closest point is named, and every waypoint keeps every constraint of the paper."""

import numpy as np
import pytest

from planner.physics import violations
from planner.planning import Phase, closest_point


def _checked(planner, plan):
    """Every waypoint against every constraint; the settle's errors never rise."""
    errors = []
    for w in plan.waypoints:
        ev = planner.checker.evaluate(w.q, w.gamma, w.desired)
        bound = errors[-1] if w.phase == Phase.SETTLE and errors else None
        assert w.solved and not violations(planner.robot, planner.scene, ev, object_tolerance=bound), w.index
        errors.append(float(np.linalg.norm(ev.object[:2] - plan.goal)))
    settle = [e for w, e in zip(plan.waypoints, errors) if w.phase == Phase.SETTLE]
    assert all(b < a for a, b in zip(settle, settle[1:]))
    return errors


@pytest.mark.parametrize("offset", [(0.075, 0.30), (-0.15, 0.10), (0.15, 0.20)])
def test_a_goal_inside_the_reach_is_reached_within_the_tolerance(planner, offset):
    plan = planner.plan_goal(planner.scene.object_start + offset)
    assert plan.feasible and plan.reached and plan.final_error <= planner.scene.goal_tolerance
    assert [w.phase for w in plan.waypoints].count(Phase.SETTLE) >= 1 and plan.binding == ()
    _checked(planner, plan)


def test_the_papers_end_point_ends_at_its_closest_point_for_reach_and_says_so(planner):
    plan = planner.plan_goal(planner.scene.object_start + [0.0, 0.40])
    assert plan.feasible and not plan.reached
    assert plan.final_error == pytest.approx(0.0345, abs=1e-3)
    assert [b.rule for b in plan.binding] == ["reach"] and "arms alone" in plan.binding[0].words
    assert "3.4 cm from the goal" in plan.shortfall
    _checked(planner, plan)


def test_a_lateral_goal_beyond_the_reach_names_the_joint_limit_and_the_port_edge(planner):
    plan = planner.plan_goal(planner.scene.object_start + [0.15, 0.40])
    assert plan.feasible and not plan.reached and plan.final_error > 0.05
    rules = [b.rule for b in plan.binding]
    assert "joint left_elbow" in rules and any(r.startswith("phi left_arm") for r in rules)
    assert "left_elbow at its joint limit (-0.12 rad)" in plan.shortfall
    _checked(planner, plan)


def test_a_goal_far_beyond_is_still_a_feasible_plan_that_ends_short(planner):
    plan = planner.plan_goal(planner.scene.object_start + [0.0, 0.70])  # 70 cm forward: its path's end fails
    assert plan.feasible and plan.final_error > planner.scene.object_tolerance
    np.testing.assert_allclose(plan.closest, [0.0, 0.986], atol=2e-3)
    assert plan.binding[0].rule == "reach"
    _checked(planner, plan)


@pytest.mark.slow  # ~3 s: the closest point from several starts
def test_the_planner_ends_within_5_mm_of_the_closest_point(planner):
    goal = planner.scene.object_start + [0.15, 0.40]
    plan = planner.plan_goal(goal)
    best = closest_point(planner.problems, goal, [planner.q_start, plan.waypoints[-1].q])
    assert best.verified > 0 and plan.final_error - best.error <= 5e-3


def test_the_papers_experiment_is_untouched(planner):
    plan = planner.plan()
    assert len(plan.waypoints) == 9 and all(w.phase == Phase.PATH for w in plan.waypoints)
    assert plan.waypoints[-1].evaluation.object_error == pytest.approx(0.1, abs=1e-6)


def test_a_non_finite_goal_is_refused(planner):
    from planner.errors import PlanningError

    with pytest.raises(PlanningError, match="two finite numbers"):
        planner.plan_goal(np.array([0.0, np.nan]))


@pytest.mark.slow  # ~2 s: Valkyrie's plan and the closest point from two starts
def test_valkyries_settle_takes_the_goal_over_the_bars_level(valkyrie):
    """At (−0.05, 0.45) the first stage stops 7.75 mm short on the bar's level (the scene's w_a, against
    SETTLE_W_OBJECT), inside the goal tolerance but 6.9 mm farther than the closest point (0.86 mm); the last
    stage, at SETTLE_W_FINAL, ends within 0.1 mm of it, every waypoint checked and the errors still falling."""
    goal = np.array([-0.05, 0.45])
    plan = valkyrie.plan_goal(goal)
    best = closest_point(valkyrie.problems, goal, [valkyrie.q_start, plan.waypoints[-1].q])
    assert plan.feasible and best.verified > 0
    assert plan.final_error - best.error <= 1e-4, (plan.final_error, best.error)
    _checked(valkyrie, plan)


def test_the_settle_variant_is_named_and_is_part_of_the_question(world, planner):
    from planner.errors import PlanningError
    from planner.nlp import Options
    from planner.planning import Planner

    with pytest.raises(PlanningError, match=r"settle must be one of \('staged', 'single'\), got 'twice'"):
        Options(settle="twice")
    goal = planner.scene.object_start + [0.0, 0.40]
    single = Planner(world, Options(settle="single")).plan_goal(goal)
    assert single.question != planner.plan_goal(goal).question  # another answer may come: another question
