"""The planner library's exceptions. Each message says what to fix."""


class PlannerError(Exception):
    """Base class of every error the planner library raises."""


class ModelError(PlannerError):
    """The URDF cannot be used as the paper's planar dual-arm robot."""


class SceneError(PlannerError):
    """A scene file is missing a value, has a wrong one, or contradicts the URDF."""


class PlanningError(PlannerError):
    """A planning request cannot be carried out (a non-finite goal, an unknown option)."""


class StartUnsafe(PlanningError):
    """The start itself is outside the safe circle: the robot would tip before any motion.

    Its message names the ZMP there and the lean at the start that would hold it, if one does.
    """
