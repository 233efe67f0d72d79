"""The planners the tests share: built once a session, handed out fresh."""

from planner.planning import Planner


def fresh(planner: Planner) -> Planner:
    """The planner with its solvers as new (`Problems.reset`): what a test plans with it does
    not depend on what the tests before it planned (qpOASES hot-starts each QP from the last)."""
    planner.problems.reset()
    return planner
