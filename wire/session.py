"""Zenoh sessions, opened in one place.

The embedded default keeps everything on 127.0.0.1: scouting off, explicit
endpoints, the bridge's session as the router on tls/127.0.0.1:7447 and the other
processes as its clients. Every session is mutual TLS with its role's certificate
(wire.pki, made on first use), and the router checks every client by it
(wire.access): plain tcp is refused. `--insecure` brings plain tcp back, with a
warning on every start; it is never the default.

A deployment over several machines passes --listen / --connect endpoints (and the
router's names, --router-name), or a whole Zenoh config file.
"""

from __future__ import annotations

import base64
import json
import socket
import sys
from dataclasses import dataclass, field
from pathlib import Path

import zenoh

from wire import access, pki
from wire.errors import SessionError, WireError
from wire.keys import DEFAULT_PREFIX, Keys
from wire.schema import VERSION, Message

#: the bridge's router in the embedded default, and where the other processes connect
ROUTER = "tls/127.0.0.1:7447"
#: the same without TLS (--insecure)
INSECURE_ROUTER = "tcp/127.0.0.1:7447"
#: the observers' relay in the embedded default (glovebox.relay): where an observer connects
RELAY = "tls/127.0.0.1:7448"
#: ms; a hung peer is noticed after the lease (Zenoh's default is 10 s)
LEASE_MS = 1000
#: µs a full link queue may hold up the sender before a droppable message is dropped
DROP_WAIT_US = 50
#: bytes: the largest message any session takes (Zenoh's default is 1 GiB). The largest
#: legal message, a plan of MAX_WAYPOINTS with every field at its bound, is under it
#: (tests/wire/test_schema.py); anything larger is no message of ours.
MAX_MESSAGE = 1 << 20
#: a role's certificate this close to its end is said at every start (days)
WARN_DAYS = 30
INSECURE_WARNING = (
    "WARNING: --insecure: the bus is plain tcp, with no certificates and no access control. "
    "Any process that reaches {where} can approve, command and reset the robot."
)


@dataclass(frozen=True)
class Endpoints:
    """Where a session listens and connects, as which role, or a whole Zenoh config file (the endpoints override it).

    Attributes:
        mode: "router" (the bridge), "client" (every other process) or "peer".
        role: the certificate the session presents (wire.pki.ROLES); the router's is "bridge".
        secure: mutual TLS and, on the router, the access control; False only with --insecure.
        prefix: the keys' prefix, which the router's access control names.
        router_names: more names (IPs, DNS names) the router is dialled by, for its certificate.
        home: $GLOVEBOX_HOME to take the credentials from (default: the environment's).
    """

    mode: str  # "router" | "peer" | "client"
    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    config_file: Path | None = None
    extra: dict = field(default_factory=dict)
    role: str = "observer"
    secure: bool = True
    prefix: str = DEFAULT_PREFIX
    router_names: tuple[str, ...] = ()
    home: Path | None = None

    @classmethod
    def router(cls, *listen: str, secure: bool = True, prefix: str = DEFAULT_PREFIX) -> Endpoints:
        """The bridge's session: the router, on ROUTER (INSECURE_ROUTER without TLS) unless told otherwise."""
        default = ROUTER if secure else INSECURE_ROUTER
        return cls("router", listen=listen or (default,), role=pki.ROUTER_ROLE, secure=secure, prefix=prefix)

    @classmethod
    def client(cls, role: str, *connect: str, secure: bool = True, prefix: str = DEFAULT_PREFIX) -> Endpoints:
        """Every other process's session: a client of the router, as `role`; an observer's, of the relay."""
        default = (RELAY if role == pki.OBSERVER_ROLE else ROUTER) if secure else INSECURE_ROUTER
        return cls("client", connect=connect or (default,), role=role, secure=secure, prefix=prefix)

    @classmethod
    def relay(cls, listen: str = RELAY, router: str = ROUTER, prefix: str = DEFAULT_PREFIX) -> Endpoints:
        """The observers' relay (glovebox.relay): a router of its own on `listen`, and a client of the
        bridge's router as `relay`, with the observers' rights there."""
        return cls("router", listen=(listen,), connect=(router,), role=pki.RELAY_ROLE, prefix=prefix)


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


def host_port(endpoint: str) -> tuple[str, int] | None:
    """(host, port) of a tcp/ or tls/ endpoint; None for any other."""
    proto, _, addr = endpoint.partition("/")
    if proto not in ("tcp", "tls") or ":" not in addr:
        return None
    host, _, port = addr.rpartition(":")
    try:
        return host.strip("[]"), int(port.split("#")[0])
    except ValueError:
        raise SessionError(f"endpoint {endpoint!r}: the port must be a number, like {ROUTER}") from None


def check_free(endpoint: str) -> None:
    """SessionError when a tcp/ or tls/ endpoint to listen on is already taken: never move to another port silently.

    Only a live listener counts: the connections a closed router leaves in TIME_WAIT
    (for a minute) do not, as Zenoh's own listener binds through them (SO_REUSEADDR).
    """
    hp = host_port(endpoint)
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


def settings(ep: Endpoints) -> dict:
    """The whole Zenoh config of a session without a config file, as JSON: what `config` opens, and
    what `glovebox credentials` writes for a user's own tools."""
    link: dict = {
        "tx": {
            "lease": LEASE_MS,
            # express messages skip batching but still wait in their priority's TX queue; the
            # defaults (real_time: 1, data: 4 batches) drop `cmd` ticks under load
            "queue": {
                "size": {"real_time": 16, "data": 16},
                # a router waits this long (µs; default 1000) on a full queue before dropping a
                # message for that link: with a slow subscriber (the recorder under load) those
                # waits added up to 40 ms stalls of `cmd` to the bridge, and its watchdog fired
                "congestion_control": {"drop": {"wait_before_drop": DROP_WAIT_US}},
            },
        },
        "rx": {"max_message_size": MAX_MESSAGE},
    }
    out: dict = {
        "mode": _mode(ep.mode),
        "listen": {"endpoints": list(ep.listen)},
        "connect": {"endpoints": list(ep.connect)},
        "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
        # between processes on one host Zenoh passes large payloads through shared memory by
        # default, past max_message_size (a 10 MiB put reached a session limited to 100 kB) and past TLS
        "transport": {"shared_memory": {"enabled": False}, "link": link},
    }
    if not ep.secure:
        return out
    plain = [e for e in (*ep.listen, *ep.connect) if not e.startswith("tls/")]
    if plain:
        raise SessionError(
            f"endpoint {plain[0]!r} is not tls/: the bus is mutual TLS (for example {ROUTER}); "
            "plain tcp only with --insecure, which drops every certificate and access check"
        )
    link["protocols"] = ["tls"]  # tcp, udp, quic, ws: refused
    if ep.mode == "router" and ep.role == pki.RELAY_ROLE:
        d = pki.ensure(ep.home, _router_names(ep))
        up, down = pki.credential(pki.RELAY_ROLE, d.parent), pki.credential(pki.RELAY_SERVER, d.parent)
        link["tls"] = {
            "root_ca_certificate": str(d / pki.RELAY_TRUST),  # the router's CA above, the observers' below
            "listen_private_key": str(down.key),
            "listen_certificate": str(down.cert),
            "connect_private_key": str(up.key),
            "connect_certificate": str(up.cert),
            "enable_mtls": True,
            "verify_name_on_connect": True,
            "close_link_on_expiration": True,
        }
        keys = Keys(ep.prefix)
        out["transport"]["unicast"] = {"max_sessions": access.RELAY_MAX_SESSIONS}
        out["adminspace"] = {"enabled": False}
        out["access_control"] = access.relay_access_control(keys, pki.ROUTER_ROLE)
        out["low_pass_filter"] = access.size_limits(keys)
    elif ep.mode == "router":
        c = pki.credential(pki.ROUTER_ROLE, pki.ensure(ep.home, _router_names(ep)).parent)
        link["tls"] = {
            "root_ca_certificate": str(c.ca),  # the one CA whose client certificates it takes
            "listen_private_key": str(c.key),
            "listen_certificate": str(c.cert),
            "enable_mtls": True,
            "close_link_on_expiration": True,
        }
        keys = Keys(ep.prefix)
        out["transport"]["unicast"] = {"max_sessions": access.MAX_SESSIONS}
        out["adminspace"] = {"enabled": False}
        out["access_control"] = access.access_control(keys)
        out["low_pass_filter"] = access.size_limits(keys)
    else:
        c = pki.credential(ep.role, pki.ensure(ep.home).parent)
        link["tls"] = {
            "root_ca_certificate": str(c.ca),
            "connect_private_key": str(c.key),
            "connect_certificate": str(c.cert),
            "enable_mtls": True,  # without it a client sends no certificate, whatever it is given
            # never off: the client's trust store also holds the public web roots, and without
            # the name check any publicly issued certificate would pass for our router
            "verify_name_on_connect": True,
            "close_link_on_expiration": True,
        }
    return out


def inline(cfg: dict) -> dict:
    """cfg with its certificate and key files' contents in it (base64): one file that works wherever it is copied."""
    tls = cfg.get("transport", {}).get("link", {}).get("tls", {})
    for key in [k for k in tls if k.endswith(("_certificate", "_key"))]:
        tls[f"{key}_base64"] = base64.b64encode(Path(tls.pop(key)).read_bytes()).decode()
    return cfg


def config(ep: Endpoints) -> zenoh.Config:
    if ep.config_file is None:
        cfg = zenoh.Config.from_json5(json.dumps(settings(ep)))
    else:
        try:
            cfg = zenoh.Config.from_file(str(ep.config_file))
        except Exception as exc:  # zenoh raises its own ZError with the parse position
            raise SessionError(f"zenoh config {ep.config_file}: {exc}") from None
        cfg.insert_json5("transport/link/rx/max_message_size", str(MAX_MESSAGE))
        cfg.insert_json5("transport/shared_memory/enabled", "false")
        cfg.insert_json5("mode", json.dumps(_mode(ep.mode)))
        if ep.listen:
            cfg.insert_json5("listen/endpoints", json.dumps(list(ep.listen)))
        if ep.connect:
            cfg.insert_json5("connect/endpoints", json.dumps(list(ep.connect)))
    for key, value in ep.extra.items():
        cfg.insert_json5(key, json.dumps(value))
    return cfg


def _mode(mode: str) -> str:
    if mode not in ("router", "peer", "client"):
        raise SessionError(f"zenoh mode {mode!r} must be router, peer or client")
    return mode


def _router_names(ep: Endpoints) -> tuple[str, ...]:
    """The hosts the router listens on (but 0.0.0.0 and ::, which nobody dials) and the names it is given."""
    hosts = []
    for endpoint in ep.listen:
        hp = host_port(endpoint)
        if hp is not None and hp[0] not in ("0.0.0.0", "::", ""):
            hosts.append(hp[0])
    return (*hosts, *ep.router_names)


#: the insecure-bus warnings this process has printed
_warned: set[str] = set()


def open_session(ep: Endpoints) -> zenoh.Session:
    """Open a session; the caller closes it (use it as a context manager)."""
    for endpoint in ep.listen:
        check_free(endpoint)
    if not ep.secure and ep.config_file is None:
        warning = INSECURE_WARNING.format(where=", ".join(ep.listen or ep.connect))
        if warning not in _warned:  # once a process: a client retrying its connection said it 236 times
            _warned.add(warning)
            print(warning, file=sys.stderr, flush=True)
    cfg = config(ep)
    if ep.secure and ep.config_file is None:
        days = pki.credential(ep.role, ep.home).days_left()
        if days < WARN_DAYS:
            print(f"WARNING: the {ep.role} certificate ends in {days:.0f} days: renew it", file=sys.stderr, flush=True)
    try:
        return zenoh.open(cfg)
    except zenoh.ZError as exc:
        where = f"listen {list(ep.listen)}, connect {list(ep.connect)}"
        hint = ""
        if ep.secure and ep.role == pki.OBSERVER_ROLE:
            hint = (
                f". An observer connects to the observers' relay (`glovebox up` starts it on {RELAY}), never to the "
                "bridge's router, which does not trust the observers' CA: is the relay up at that endpoint?"
            )
        elif ep.secure and ep.mode != "router":
            # Zenoh says only "Unable to connect"; the refusal's reason is in the router's log
            hint = (
                f". Is the bridge up, and are these the {ep.role} credentials of its CA (`glovebox credentials {ep.role}`)? "
                "A plain tcp router (--insecure) refuses TLS; the bridge's log names the reason"
            )
        raise SessionError(f"zenoh could not open a {ep.mode} session as {ep.role} ({where}): {exc}{hint}") from None
