"""The reach map over Zenoh: the planner publishes it after start-up and after every motion,
and a goal never waits for it."""

import time

import numpy as np

from glovebox.harness import Stack, wait_for
from wire import schema


def _verdict(m: schema.ReachMap) -> np.ndarray:
    nx, ny = len(m.xs) // 8, len(m.ys) // 8
    return schema.unpack(m.verdict, (nx, ny))


def test_the_reach_map_comes_after_start_up_and_after_a_motion_and_a_goal_never_waits_for_it(tmp_path):
    stack = Stack(tmp_path, segment_time=0.3)
    try:
        _, first = wait_for(lambda: stack.maps and stack.maps[-1], 60, "the first reach map")[0:2]
        np.testing.assert_allclose(schema.unpack(first.start_q, 8), schema.unpack(stack.state.q, 8), atol=5e-3)
        v = _verdict(first)
        assert np.sum(v == 0) > 50 and np.sum(v == 1) > 10  # reached and short cells around the bar
        plan = stack.goal(1, [0.0, 0.82])
        assert plan.feasible and stack.approve(plan.plan_id).accepted
        stack.wait_mode("EXECUTING")
        end = stack.wait_done(20)
        assert end.mode == "IDLE"
        # at once, while the planner builds the map from where the motion left the robot
        asked = time.monotonic_ns()
        again = stack.goal(2, [0.1, 0.72])
        previewed = time.monotonic_ns()
        received, second = wait_for(lambda: len(stack.maps) > 1 and stack.maps[-1], 60, "the reach map after the motion")
        np.testing.assert_allclose(schema.unpack(second.start_q, 8), schema.unpack(end.q, 8), atol=5e-3)
        assert second.map_id == first.map_id + 1
        assert again.feasible and previewed < received, "the preview waited for the reach map"
        assert (previewed - asked) / 1e9 < second.seconds + 0.5  # and it was not queued behind it
    finally:
        stack.close()
