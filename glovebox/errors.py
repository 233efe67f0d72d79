"""The command line's exceptions. Each message says what to fix."""


class UpError(Exception):
    """`glovebox up` could not bring its processes up."""
