"""The planner service's exceptions. Each message says what to fix."""


class PlannerServiceError(Exception):
    """`glovebox planner` cannot start as configured."""
