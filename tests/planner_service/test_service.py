"""Which newer goal cuts a plan short (planner_service.service.cuts): the rule that lets previews follow a drag."""

import pytest

from planner_service.service import cuts
from wire import schema


def _goal(goal_id: int, x: float, drag: bool) -> schema.Goal:
    return schema.Goal(goal_id=goal_id, stamp_ns=0, target=schema.pack([x, 0.9]), drag=drag)


@pytest.mark.parametrize(
    "planning, newer, cut",
    [
        ((1, 0.0, False), None, False),  # nothing newer
        ((1, 0.0, False), (1, 0.0, False), False),  # itself
        ((1, 0.0, False), (2, 0.1, False), True),  # a release cuts a release
        ((1, 0.0, False), (2, 0.1, True), True),  # a new drag cuts a release: the supervisor moved on
        ((1, 0.0, True), (2, 0.1, True), False),  # a drag's plan finishes after a newer drag: it is shown
        ((1, 0.0, True), (2, 0.0, False), False),  # the release where it is: it answers the release
        ((1, 0.0, True), (2, 0.1, False), True),  # a release elsewhere cuts it: no time for a stale preview
    ],
)
def test_which_newer_goal_cuts_a_plan_short(planning, newer, cut):
    assert cuts(_goal(*planning), None if newer is None else _goal(*newer)) is cut
