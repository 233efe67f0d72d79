"""The reach map (planner.planning.reach): each cell's verdict is what a plan to its centre does."""

import numpy as np
import pytest

from planner.planning import CellVerdict, ReachMapBuilder
from tests.planners import fresh


@pytest.fixture(scope="module")
def rmap(paper_planner):
    planner = fresh(paper_planner)
    planner.plan_goal(planner.scene.object_start + [0.0, 0.1])  # the terminal NLP, built
    return ReachMapBuilder(planner.problems, planner.q_start, np.zeros(len(planner.candidates))).build()


def test_the_bars_own_cell_and_its_surroundings_are_reached(rmap, planner):
    i = int(np.argmin(np.abs(rmap.xs - planner.scene.object_start[0])))
    j = int(np.argmin(np.abs(rmap.ys - planner.scene.object_start[1])))
    assert rmap.verdict[i, j] == CellVerdict.REACHED and np.all(rmap.verdict[i - 1 : i + 2, j : j + 2] == CellVerdict.REACHED)
    counts = rmap.counts()
    assert counts["reached"] > 50 and counts["short"] > 10 and counts["none"] > 0


@pytest.mark.parametrize("verdict", [CellVerdict.REACHED, CellVerdict.SHORT])
def test_a_cells_verdict_is_what_a_plan_to_it_does(rmap, planner, verdict):
    cells = np.argwhere(rmap.verdict == verdict)
    rng = np.random.default_rng(3)
    for i, j in cells[rng.choice(len(cells), 3, replace=False)]:
        plan = planner.plan_goal(np.array([rmap.xs[i], rmap.ys[j]]), reach=rmap)
        assert plan.feasible
        if verdict == CellVerdict.REACHED:
            assert plan.reached, (rmap.xs[i], rmap.ys[j], plan.final_error)
        else:  # short of the centre, but within r_o of it
            assert not plan.reached and plan.final_error <= planner.scene.object_tolerance, (rmap.xs[i], rmap.ys[j])


def test_out_of_the_arms_area_there_is_no_safe_plan(rmap):
    far = np.argwhere(np.isinf(rmap.error))
    assert len(far) and np.all(rmap.verdict[far[:, 0], far[:, 1]] == CellVerdict.NONE)


def test_where_the_straight_path_ends_short_the_maps_route_reaches_and_keeps_every_constraint(rmap, planner):
    from planner.physics import violations

    goal = planner.scene.object_start + [0.2, 0.0]  # 20 cm sideways
    straight = planner.plan_goal(goal)
    assert straight.feasible and straight.final_error > 0.02  # a wrist and an elbow at their limits
    routed = planner.plan_goal(goal, reach=rmap)
    assert routed.feasible and routed.reached
    for w in routed.waypoints:
        ev = planner.checker.evaluate(w.q, w.gamma, w.desired)
        assert not violations(planner.robot, planner.scene, ev, object_tolerance=planner.scene.object_tolerance)


def test_a_map_of_another_configuration_is_not_followed(rmap, planner):
    goal = planner.scene.object_start + [0.2, 0.0]
    moved = planner.q_start + 0.01  # 10 mrad in every joint: not the map's start
    assert not rmap.covers(moved) and rmap.covers(planner.q_start)
    plan = planner.plan_goal(goal, start=moved, reach=rmap)
    np.testing.assert_array_equal(plan.start, moved)
    steps = [res.q for _, res in rmap.route(goal)]
    assert steps and not any(np.array_equal(w.q, q) for w in plan.waypoints for q in steps)
