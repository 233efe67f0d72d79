"""The app's exceptions. Each message says what to fix."""


class AppError(Exception):
    """The GUI cannot do what was asked (a replay of a recording with nothing to show)."""


class UserError(AppError):
    """A user cannot be added, found or changed: a bad name or role, a name taken, a damaged users file."""


class LoginError(AppError):
    """A login link that is unknown, used or expired: the message says how to get a new one."""
