"""The bridge's exceptions. Each message says what to fix."""


class BridgeError(Exception):
    """The bridge cannot start as configured (an unknown backend, a bad simulator setting)."""
