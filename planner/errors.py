"""The planner's exceptions. Each message says what to fix."""


class GloveboxError(Exception):
    """Base class of every error raised by this package."""


class ModelError(GloveboxError):
    """The URDF cannot be used as the paper's planar dual-arm robot."""


class SceneError(GloveboxError):
    """A scene file is missing a value, has a wrong one, or contradicts the URDF."""


class PlanningError(GloveboxError):
    """A planning request cannot be carried out (for example a non-finite goal)."""
