"""The Zenoh keys of one robot, under a prefix."""

from __future__ import annotations

from wire import schema
from wire.errors import WireError

#: the key prefix every process uses unless told another (--prefix)
DEFAULT_PREFIX = "glovebox/valkyrie"

#: the message each key carries, by the key's name under the prefix (`approve`: the query's payload)
MESSAGES: dict[str, type[schema.Message]] = {
    "goal": schema.Goal,
    "plan": schema.Plan,
    "approve": schema.ApproveRequest,
    "approved": schema.Approval,
    "abort": schema.Abort,
    "reset": schema.Reset,
    "cmd": schema.Command,
    "state": schema.State,
    "status": schema.Status,
    "reach": schema.ReachMap,
}


class Keys:
    """`<prefix>/goal`, `<prefix>/plan`, …, and the liveliness tokens `<prefix>/alive/<process>`."""

    def __init__(self, prefix: str = DEFAULT_PREFIX):
        prefix = prefix.strip("/")
        if not prefix or any(c in prefix for c in "*$?#"):
            raise WireError(f"key prefix {prefix!r} must be a plain key expression like {DEFAULT_PREFIX!r}")
        self.prefix = prefix
        for name in MESSAGES:
            setattr(self, name, f"{prefix}/{name}")
        self.everything = f"{prefix}/**"
        self.alive_all = f"{prefix}/alive/**"

    def alive(self, process: str) -> str:
        return f"{self.prefix}/alive/{process}"
