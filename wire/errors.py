"""The wire layer's exceptions. Each message says what to fix."""


class WireError(Exception):
    """A message that cannot be accepted as it is: undecodable, wrong version, bad field."""


class SessionError(WireError):
    """Zenoh could not be set up as asked (a busy port, a bad endpoint or config file)."""
