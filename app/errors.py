"""The app's exceptions. Each message says what to fix."""


class AppError(Exception):
    """The GUI cannot do what was asked (a replay of a recording with nothing to show)."""
