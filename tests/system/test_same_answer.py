"""Asked over the bus as the app asks, the same goal gets the same plan, whatever was asked between.

The planner process builds its reach map and its spare solvers between the goals, as in use;
before, a goal asked twice with five others between got other waypoints (issue 23). The
planner now answers a question it has answered from the plan it kept (planner_service's
`answers`), so the bytes here are equal by that too: the question's digest, computed from
the start the bridge measured, is what this test asks of the bus; that planning it again
gives the same bytes is tests/planner/planning/test_question.py's.
"""

import msgspec
import numpy as np

from glovebox.harness import Stack, wait_for
from planner.world import load_world


def test_the_same_goal_over_the_bus_gets_the_same_waypoints(tmp_path):
    scene = load_world("paper").scene
    stack = Stack(tmp_path, segment_time=0.5)
    try:
        wait_for(lambda: stack.maps, 60, "the planner's reach map")
        goal = list(scene.object_start + [0.0, 0.40])
        first = stack.goal(1, goal)
        rng = np.random.default_rng(3)
        for k, other in enumerate(scene.object_start + rng.uniform([-0.3, -0.1], [0.3, 0.5], size=(5, 2))):
            stack.goal(2 + k, list(other))
        again = stack.goal(10, goal)
        assert first.feasible and len(first.question) == 64
        assert again.question == first.question
        assert msgspec.msgpack.encode(again.waypoints) == msgspec.msgpack.encode(first.waypoints)
        assert again.plan_id != first.plan_id  # two answers, not one sent twice
        assert stack.state.mode == "IDLE" and stack.cmds == 0  # a preview moves nothing
    finally:
        stack.close()
