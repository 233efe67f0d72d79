"""The router's access control (wire.access) is the issue's table, and Zenoh takes the configs it makes."""

import json
from dataclasses import replace

import pytest
import zenoh

from wire import access, pki, schema
from wire.errors import SessionError
from wire.keys import MESSAGES, Keys
from wire.session import Endpoints, config, inline, settings

KEYS = Keys("glovebox/valkyrie")

# the table, written out here on purpose: the module must match it, not itself
TABLE = {
    "planner": {"plan", "cmd", "status", "reach", "abort"},
    "app": {"goal", "reset", "status", "abort"},
    "recorder": {"status", "abort"},
    "relay": {"abort"},  # the observers' relay, at the router: an observer's rights
    "observer": {"abort"},  # at the relay
}


@pytest.mark.parametrize("role", sorted(TABLE))
def test_each_role_may_put_what_the_table_says_and_nothing_else(role):
    assert {k for k in MESSAGES if access.may_put(role, k)} == TABLE[role]
    assert not access.may_put(role, "state") and not access.may_put(role, "approved")  # the bridge's alone
    assert access.may_query(role, "approve") == (role == "app")


# the present for a late joiner (planner_service): the planner answers on reach and plan, and only the app asks
ANSWERS = {"planner": {"reach", "plan"}}
QUERIES = {"app": {"approve", "reach", "plan"}}


@pytest.mark.parametrize("role", sorted(TABLE))
def test_only_the_planner_answers_and_only_the_app_asks(role):
    assert {k for k in MESSAGES if access.may_answer(role, k)} == ANSWERS.get(role, set())
    assert {k for k in MESSAGES if access.may_query(role, k)} == QUERIES.get(role, set())


def test_the_answers_rules_are_the_planners_alone_and_name_no_key_of_the_bridge():
    acl = access.access_control(KEYS)
    for role in access.CLIENT_ROLES:
        rules = _rules_of(acl, role)

        def granted(flow: str, message: str, rules=rules) -> set[str]:
            return {k for r in rules if r["flows"] == [flow] and message in r["messages"] for k in r["key_exprs"]}

        mine = {getattr(KEYS, k) for k in ANSWERS.get(role, ())}
        assert granted("ingress", "declare_queryable") == granted("ingress", "reply") == mine, role
        assert granted("egress", "query") == mine, role  # queries reach the planner alone


def _rules_of(acl: dict, role: str) -> list[dict]:
    ids = {r for p in acl["policies"] if role in p["subjects"] for r in p["rules"]}
    return [r for r in acl["rules"] if r["id"] in ids]


def test_no_rule_grants_the_bridges_keys_or_its_token_to_any_client():
    acl = access.access_control(KEYS)
    assert acl["default_permission"] == "deny" and "bridge" not in {s["id"] for s in acl["subjects"]}
    for role in access.CLIENT_ROLES:
        ingress = [r for r in _rules_of(acl, role) if r["flows"] == ["ingress"]]
        sent = {(m, k) for r in ingress for m in r["messages"] for k in r["key_exprs"]}
        assert ("put", KEYS.state) not in sent and ("put", KEYS.approved) not in sent
        assert ("declare_queryable", KEYS.approve) not in sent
        assert ("liveliness_token", KEYS.alive("bridge")) not in sent
        assert not any(m == "put" and k == KEYS.everything for m, k in sent)  # reading never opens writing


def test_every_keys_size_limit_is_its_messages_bound():
    limits = {f["key_exprs"][0]: f["size_limit"] for f in access.size_limits(KEYS)}
    for name, cls in MESSAGES.items():
        assert limits[getattr(KEYS, name)] == cls.MAX_BYTES
    assert limits["**"] == schema.Plan.MAX_BYTES


def test_no_observer_is_a_subject_of_the_router_and_the_relay_gives_it_an_observers_rights():
    router = access.access_control(KEYS)
    assert "observer" not in {s["id"] for s in router["subjects"]} and "relay" in {s["id"] for s in router["subjects"]}
    assert _rules_of(router, "relay") == _rules_of(router, "recorder")[:3]  # read, and abort: nothing of its own
    relay = access.relay_access_control(KEYS, "bridge")
    assert relay["default_permission"] == "deny"
    assert {s["id"] for s in relay["subjects"]} == {"observer", "bridge"}
    observer = _rules_of(relay, "observer")
    puts = {k for r in observer if r["flows"] == ["ingress"] and "put" in r["messages"] for k in r["key_exprs"]}
    assert puts == {KEYS.abort}
    assert not any("query" in r["messages"] or "liveliness_token" in r["messages"] for r in observer if r["flows"] == ["ingress"])


def test_zenoh_takes_the_router_the_relay_and_every_clients_config(tmp_path):
    pki.ensure(tmp_path)
    router = Endpoints.router()
    zenoh.Config.from_json5(json.dumps(settings(replace(router, home=tmp_path))))  # raises on an unknown key
    relay = settings(replace(Endpoints.relay(), home=tmp_path))
    assert relay["transport"]["unicast"]["max_sessions"] == access.RELAY_MAX_SESSIONS > access.MAX_SESSIONS
    zenoh.Config.from_json5(json.dumps(relay))
    assert Endpoints.client("observer").connect == ("tls/127.0.0.1:7448",)  # an observer dials the relay
    for role in (*access.CLIENT_ROLES, "observer"):
        ep = replace(Endpoints.client(role), home=tmp_path)
        cfg = settings(ep)
        tls = cfg["transport"]["link"]["tls"]
        assert tls["enable_mtls"] and tls["verify_name_on_connect"] and cfg["transport"]["link"]["protocols"] == ["tls"]
        assert not cfg["transport"]["shared_memory"]["enabled"]
        zenoh.Config.from_json5(json.dumps(inline(cfg)))  # the exported form too
        config(ep)


def test_a_plain_endpoint_on_the_secure_bus_is_refused_with_the_way_out(tmp_path):
    ep = replace(Endpoints.client("app", "tcp/127.0.0.1:7447"), home=tmp_path)
    with pytest.raises(SessionError, match=r"'tcp/127.0.0.1:7447' is not tls/.*--insecure"):
        settings(ep)
