"""Valkyrie's bridge over Zenoh, refusing a plan that holds at its waypoints and not between them.

A real bridge process (`--scene valkyrie`) on 127.0.0.1, with mTLS and the router's access
control; the plan comes from the test's own planner, put as the planner would put it (a
planner's certificate may put `plan`): a buggy planner, the one that did not check its stream.
"""

import time

import numpy as np
import pytest

from glovebox.harness import Stack, wait_for
from wire import schema


@pytest.fixture(scope="module")
def valkyrie(valkyrie_compiled):
    return valkyrie_compiled


def test_a_plan_that_leans_only_at_its_waypoints_is_refused_over_the_bus_and_nothing_moves(tmp_path, valkyrie):
    """12 cm forward, planned waypoint by waypoint without the stream check: every waypoint holds,
    but the forearms reach their rims only at the waypoint that loads them, and between the two
    the bar's weight is on no rim. The bridge re-derives the stream and refuses it by `zmp-between`."""
    from planner.nlp import Options
    from planner.planning import Planner
    from planner_service.config import PlannerConfig
    from planner_service.service import preview

    stack = Stack(tmp_path, bridge_args=["--scene", "valkyrie"], planner=False)
    try:
        n = valkyrie.robot.nq
        start = schema.unpack(stack.state.q, n)
        raw = Planner(valkyrie, Options(solver="sqp"))
        raw.bridged = lambda plan, truncate=True: plan  # the planner before it checked its stream
        plan = raw.plan_goal(valkyrie.scene.object_start + [0.0, 0.12], start=start)
        assert plan.feasible and max(w.gamma.max() for w in plan.waypoints) > 1.0, plan.reason
        msg = preview("unchecked-1", 1, plan, np.zeros(len(valkyrie.candidates)), raw, PlannerConfig())
        stack.put(stack.keys.plan, msg, role="planner")
        wait_for(lambda: stack.digests.get(msg.plan_id), 10, "the plan on the bus")
        before = stack.state
        reply = stack.approve(msg.plan_id)
        assert not reply.accepted, reply.reason
        assert "between points" in reply.reason and "is not there, its link not yet touching" in reply.reason, reply.reason
        time.sleep(0.3)  # a motion, had it begun, would show in the next states
        after = stack.state
        assert after.mode == "IDLE", (after.mode, after.fault)
        assert after.refusals.get("zmp-between", 0) - before.refusals.get("zmp-between", 0) == 1
        np.testing.assert_array_equal(schema.unpack(after.q, n), schema.unpack(before.q, n))
        assert stack.procs["bridge"].poll() is None  # refused, and alive
    finally:
        stack.close()
