"""Who may do what on the bus: the router's access control and size limits, from one table.

The router (the bridge's session) checks every client by its certificate's common
name (wire.pki), default deny:

| role     | may put                        | may query            | may answer  | may hold liveliness | may subscribe |
|----------|--------------------------------|----------------------|-------------|---------------------|---------------|
| planner  | plan, cmd, status, reach       | —                    | reach, plan | alive/planner       | everything    |
| app      | goal, reset, status            | approve, reach, plan | —           | alive/app           | everything    |
| recorder | status                         | —                    | —           | alive/recorder      | everything    |
| relay    | —                              | —                    | —           | —                   | everything    |
| every role | abort                        |                      |             |                     |               |

"May answer" is a queryable and its replies: the planner answers what it last put on
`reach` and `plan` (the present, for an app that starts after it: planner_service), and
only the app may ask. The bridge never asks, so these give no client anything new to
tell it; an observer or the recorder asks and gets no reply.

Observers never reach the router: their certificates are of a CA of their own, which the
router does not trust (wire.pki), so none of them can take one of its MAX_SESSIONS from the
stack's processes. They connect to the relay (glovebox.relay), a router of its own with
RELAY_MAX_SESSIONS, which is one client of the bridge's router with the observers' rights
(the `relay` row). Its own access control (`relay_access_control`) gives an observer the
same: read everything, put abort. The traffic from the router above it is the router's,
already checked there.

Only the bridge publishes `state` and `approved`, answers `approve` and holds
`alive/bridge`: no rule grants them to any client. The bridge is the router's own
session, which Zenoh's access control does not filter on what it sends; what it sends
reaches a client through that client's egress rules (`read_out`).

Denials are silent: a dropped put returns normally, a denied query gets no reply
(the app already takes no reply as a refusal), and the router logs them at TRACE only.

Every key's size limit is its message's MAX_BYTES (wire.schema): the router drops a
larger payload before any process reads it.
"""

from __future__ import annotations

from wire.keys import MESSAGES, Keys

#: what each client role may put, beyond abort (the table above)
PUTS: dict[str, tuple[str, ...]] = {
    "planner": ("plan", "cmd", "status", "reach"),
    "app": ("goal", "reset", "status"),
    "recorder": ("status",),
    "relay": (),
}
#: what each client role may query
QUERIES: dict[str, tuple[str, ...]] = {"app": ("approve", "reach", "plan")}
#: what each client role may answer (a queryable, and its replies): the keys whose last put it keeps
ANSWERS: dict[str, tuple[str, ...]] = {"planner": ("reach", "plan")}
#: what every role may put: stopping is never gated
EVERY_ROLE_PUTS = ("abort",)
#: the roles that hold a liveliness token of their own name
ALIVE = ("planner", "app", "recorder")
#: the clients' roles, in the ACL's order
CLIENT_ROLES = tuple(PUTS)
#: sessions the router takes: the planner, the app, the recorder and the relay, and room for restarts
#: and the roles' own tools; no observer can take one (wire.pki)
MAX_SESSIONS = 16
#: sessions the relay takes: the observers' (a buggy or hostile one can exhaust these, and only these)
RELAY_MAX_SESSIONS = 64
#: the relay's clients, and the router above it (its certificate's CN)
RELAY_CLIENTS = ("observer",)


def may_put(role: str, key: str) -> bool:
    """Whether the ACL lets `role` put on the key named `key` (under the prefix)."""
    return key in EVERY_ROLE_PUTS or key in PUTS.get(role, ())


def may_query(role: str, key: str) -> bool:
    return key in QUERIES.get(role, ())


def may_answer(role: str, key: str) -> bool:
    """Whether the ACL lets `role` declare a queryable on `key`, be asked there, and reply."""
    return key in ANSWERS.get(role, ())


def access_control(keys: Keys) -> dict:
    """The router's `access_control` section."""
    rules = _reading(keys)
    policies = [{"id": "every_role", "rules": ["read_in", "read_out", "every_role_put"], "subjects": list(CLIENT_ROLES)}]
    for role in CLIENT_ROLES:
        own = []
        if PUTS[role]:
            own.append(_rule(f"{role}_put", "ingress", ["put"], [getattr(keys, k) for k in PUTS[role]]))
        if QUERIES.get(role):
            own.append(_rule(f"{role}_query", "ingress", ["query"], [getattr(keys, k) for k in QUERIES[role]]))
        if ANSWERS.get(role):
            answered = [getattr(keys, k) for k in ANSWERS[role]]
            own.append(_rule(f"{role}_answer", "ingress", ["declare_queryable", "reply"], answered))
            # the queries reach it: egress query is granted nowhere else (read_out has none)
            own.append(_rule(f"{role}_asked", "egress", ["query"], answered))
        if role in ALIVE:
            own.append(_rule(f"{role}_alive", "ingress", ["liveliness_token"], [keys.alive(role)]))
        rules += own
        if own:
            policies.append({"id": f"{role}_own", "rules": [r["id"] for r in own], "subjects": [role]})
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": [{"id": role, "cert_common_names": [role]} for role in CLIENT_ROLES],
        "policies": policies,
    }


def relay_access_control(keys: Keys, router_role: str) -> dict:
    """The relay's `access_control` section: an observer reads everything and puts abort; the router
    above it (`router_role`, its certificate's CN) passes everything, which the router checked."""
    upstream = _rule("from_router", "ingress", ALL_MESSAGES, [keys.everything])
    upstream_out = _rule("to_router", "egress", ALL_MESSAGES, [keys.everything])
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": [*_reading(keys), upstream, upstream_out],
        "subjects": [{"id": role, "cert_common_names": [role]} for role in (*RELAY_CLIENTS, router_role)],
        "policies": [
            {"id": "every_role", "rules": ["read_in", "read_out", "every_role_put"], "subjects": list(RELAY_CLIENTS)},
            {"id": "router", "rules": ["from_router", "to_router"], "subjects": [router_role]},
        ],
    }


#: every message kind Zenoh's access control names
ALL_MESSAGES = [
    "put",
    "delete",
    "declare_subscriber",
    "query",
    "reply",
    "declare_queryable",
    "liveliness_token",
    "declare_liveliness_subscriber",
    "liveliness_query",
]


def _reading(keys: Keys) -> list[dict]:
    """What every client role may: subscribe to everything, receive it, and put abort."""
    return [
        # reading: subscribe (samples and liveliness) in; samples, tokens and replies out
        _rule(
            "read_in",
            "ingress",
            ["declare_subscriber", "declare_liveliness_subscriber", "liveliness_query"],
            [keys.everything],
        ),
        # egress reply: the app's approve gets the bridge's answer; liveliness_token: anyone
        # watching alive/** sees the others; declare_*: a client learns where subscribers and
        # the queryable are (write-side filtering)
        _rule(
            "read_out",
            "egress",
            ["put", "delete", "reply", "liveliness_token", "declare_subscriber", "declare_queryable"],
            [keys.everything],
        ),
        _rule("every_role_put", "ingress", ["put"], [getattr(keys, k) for k in EVERY_ROLE_PUTS]),
    ]


def size_limits(keys: Keys) -> list[dict]:
    """The router's `low_pass_filter` section: each key's limit is its message's MAX_BYTES; any other key, the largest."""
    largest = max(cls.MAX_BYTES for cls in MESSAGES.values())
    limits = [("size_any", "**", largest)] + [(f"size_{k}", getattr(keys, k), cls.MAX_BYTES) for k, cls in MESSAGES.items()]
    return [
        {"id": name, "flows": ["ingress"], "messages": ["put", "query", "reply"], "key_exprs": [key], "size_limit": size}
        for name, key, size in limits
    ]


def _rule(rule_id: str, flow: str, messages: list[str], key_exprs: list[str]) -> dict:
    return {"id": rule_id, "permission": "allow", "flows": [flow], "messages": messages, "key_exprs": key_exprs}
