"""`glovebox relay`: the observers' router, so that no observer can keep the stack's processes out.

The bridge's router takes access.MAX_SESSIONS sessions from every certificate it trusts.
Observers, the least trusted role, hold certificates of a CA of their own (wire.pki) that
it does not trust: they connect here, to a router with access.RELAY_MAX_SESSIONS of its
own, which is one client session of the bridge's router with the observers' rights (read
everything, put abort). A buggy or hostile observer that opens sessions in a loop, or
connects and drops in one, exhausts the relay's sessions and nothing else: the planner,
the app and the recorder still reconnect to the router, and an abort from the app still
reaches the bridge. An observer's abort, through the relay, still holds it.

The relay holds no state: `up` restarts it when it dies, and its observers reconnect.
"""

from __future__ import annotations

import threading

from wire.log import Log
from wire.session import Endpoints, open_session


def run(ep: Endpoints, stop: threading.Event) -> None:
    """The relay's session until `stop`; closed on every path."""
    log = Log("relay")
    with open_session(ep):
        print(f"relay: up on {', '.join(ep.listen)}, a client of the router on {', '.join(ep.connect)}", flush=True)
        stop.wait()
    log("closed")
