"""Zenoh sessions, opened in one place.

The embedded default keeps everything on 127.0.0.1: scouting off, explicit
endpoints, the bridge's session as the router on tcp/127.0.0.1:7447 and the other
processes as its clients. A deployment over several machines passes --listen /
--connect endpoints, or a whole Zenoh config file.
"""

from __future__ import annotations

import json
import socket
from dataclasses import dataclass, field
from pathlib import Path

import zenoh

from wire.errors import SessionError, WireError
from wire.schema import VERSION, Message

#: the bridge's router in the embedded default, and where the other processes connect
ROUTER = "tcp/127.0.0.1:7447"
#: ms; a hung peer is noticed after the lease (Zenoh's default is 10 s)
LEASE_MS = 1000
#: µs a full link queue may hold up the sender before a droppable message is dropped
DROP_WAIT_US = 50
#: bytes: the largest message any session takes (Zenoh's default is 1 GiB). The largest
#: legal message, a plan of MAX_WAYPOINTS with every field at its bound, is under it
#: (tests/wire/test_schema.py); anything larger is no message of ours.
MAX_MESSAGE = 1 << 20


@dataclass(frozen=True)
class Endpoints:
    """Where a session listens and connects, or a whole Zenoh config file (the endpoints override it)."""

    mode: str  # "router" | "peer" | "client"
    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    config_file: Path | None = None
    extra: dict = field(default_factory=dict)

    @classmethod
    def router(cls, *listen: str) -> Endpoints:
        """The bridge's session: the router, on ROUTER unless told otherwise."""
        return cls("router", listen=listen or (ROUTER,))

    @classmethod
    def client(cls, *connect: str) -> Endpoints:
        """Every other process's session: a client of the router."""
        return cls("client", connect=connect or (ROUTER,))


def payload(sample: zenoh.Sample | zenoh.Query, cls: type[Message]) -> bytes:
    """A sample's (or query's) payload, refused before it is copied out of Zenoh when it is bigger
    than any legal message of cls: copying 10 MiB out held the GIL 2.5-13 ms."""
    data = sample.payload
    size = 0 if data is None else len(data)
    if size > cls.MAX_BYTES:
        raise WireError(f"{cls.SCHEMA}: {size} bytes, more than the {cls.MAX_BYTES} the largest legal one takes")
    return b"" if data is None else data.to_bytes()


def encoding(cls: type[Message]) -> zenoh.Encoding:
    """The Zenoh encoding that names cls's schema: `application/msgpack;glovebox.Command/1`."""
    return zenoh.Encoding("application/msgpack").with_schema(f"{cls.SCHEMA}/{VERSION}")


def tcp_port(endpoint: str) -> tuple[str, int] | None:
    proto, _, addr = endpoint.partition("/")
    if proto != "tcp" or ":" not in addr:
        return None
    host, _, port = addr.rpartition(":")
    try:
        return host.strip("[]"), int(port.split("#")[0])
    except ValueError:
        raise SessionError(f"endpoint {endpoint!r}: the port must be a number, like tcp/127.0.0.1:7447") from None


def check_free(endpoint: str) -> None:
    """SessionError when a tcp endpoint to listen on is already taken: never move to another port silently.

    Only a live listener counts: the connections a closed router leaves in TIME_WAIT
    (for a minute) do not, as Zenoh's own listener binds through them (SO_REUSEADDR).
    """
    hp = tcp_port(endpoint)
    if hp is None:
        return
    with socket.socket(socket.AF_INET6 if ":" in hp[0] else socket.AF_INET) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(hp)
        except OSError as exc:
            raise SessionError(
                f"cannot listen on {endpoint}: {exc.strerror}. Another bridge (or program) holds the port; "
                "stop it, or choose another with --listen"
            ) from None


def config(ep: Endpoints) -> zenoh.Config:
    if ep.config_file is not None:
        try:
            cfg = zenoh.Config.from_file(str(ep.config_file))
        except Exception as exc:  # zenoh raises its own ZError with the parse position
            raise SessionError(f"zenoh config {ep.config_file}: {exc}") from None
    else:
        cfg = zenoh.Config()
        cfg.insert_json5("scouting/multicast/enabled", "false")
        cfg.insert_json5("scouting/gossip/enabled", "false")
        cfg.insert_json5("transport/link/tx/lease", str(LEASE_MS))
        # express messages skip batching but still wait in their priority's TX queue; the
        # defaults (real_time: 1, data: 4 batches) drop `cmd` ticks under load
        cfg.insert_json5("transport/link/tx/queue/size/real_time", "16")
        cfg.insert_json5("transport/link/tx/queue/size/data", "16")
        # a router waits this long (µs; default 1000) on a full queue before dropping a
        # message for that link: with a slow subscriber (the recorder under load) those
        # waits added up to 40 ms stalls of `cmd` to the bridge, and its watchdog fired
        cfg.insert_json5("transport/link/tx/queue/congestion_control/drop/wait_before_drop", str(DROP_WAIT_US))
    cfg.insert_json5("transport/link/rx/max_message_size", str(MAX_MESSAGE))
    # between processes on one host Zenoh passes large payloads through shared memory by
    # default, past max_message_size (a 10 MiB put reached a session limited to 100 kB)
    cfg.insert_json5("transport/shared_memory/enabled", "false")
    if ep.mode not in ("router", "peer", "client"):
        raise SessionError(f"zenoh mode {ep.mode!r} must be router, peer or client")
    cfg.insert_json5("mode", json.dumps(ep.mode))
    if ep.listen or ep.config_file is None:
        cfg.insert_json5("listen/endpoints", json.dumps(list(ep.listen)))
    if ep.connect or ep.config_file is None:
        cfg.insert_json5("connect/endpoints", json.dumps(list(ep.connect)))
    for key, value in ep.extra.items():
        cfg.insert_json5(key, json.dumps(value))
    return cfg


def open_session(ep: Endpoints) -> zenoh.Session:
    """Open a session; the caller closes it (use it as a context manager)."""
    for endpoint in ep.listen:
        check_free(endpoint)
    try:
        return zenoh.open(config(ep))
    except zenoh.ZError as exc:
        where = f"listen {list(ep.listen)}, connect {list(ep.connect)}"
        raise SessionError(f"zenoh could not open a {ep.mode} session ({where}): {exc}") from None
