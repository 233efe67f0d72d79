"""The bus over mutual TLS with the router's access control: a real bridge process as the router,
and sessions holding each role's certificate. Each refusal is shown where it counts: in the
bridge (its state: what it accepted, refused and did) and in another session, never the
sender's own (Zenoh delivers a session's puts to its own subscribers before the router).
"""

import dataclasses
import json
import os
import subprocess
import sys
import time

import pytest
import zenoh

from glovebox.harness import REPO, Stack, wait_for
from wire import pki, schema
from wire.errors import SessionError
from wire.keys import MESSAGES
from wire.session import open_session, settings


@pytest.fixture(scope="module")
def stack(tmp_path_factory):
    s = Stack(tmp_path_factory.mktemp("bus"), segment_time=0.5)
    yield s
    s.close()


@pytest.fixture(scope="module")
def sessions(stack):
    """A session per client role, each with its own certificate."""
    out = {role: open_session(stack.endpoints(role)) for role in ("planner", "app", "recorder", "observer")}
    yield out
    for s in out.values():
        s.close()


def _seen(stack, key: str):
    """Every sample another session (the stack's probe, as app) receives on key."""
    got = []
    sub = stack.session.declare_subscriber(key, lambda s: got.append(s.payload.to_bytes()))
    return got, sub


def _garbage(cls) -> bytes:
    return b"\x93garbage" + cls.SCHEMA.encode()


def _after(stack, put) -> tuple[schema.State, schema.State]:
    before = stack.state
    put()
    time.sleep(0.3)  # the bridge's state, 100 Hz: well past a message it would have counted
    return before, stack.state


@pytest.mark.parametrize("role,key", [("app", "cmd"), ("app", "plan"), ("recorder", "cmd"), ("planner", "reset")])
def test_a_put_outside_the_roles_rights_is_dropped_at_the_router(stack, sessions, role, key):
    got, sub = _seen(stack, getattr(stack.keys, key))
    try:
        payload = _garbage(MESSAGES[key])
        before, after = _after(stack, lambda: sessions[role].put(getattr(stack.keys, key), payload))
        assert got == []  # nobody else received it
        assert after.rejected == before.rejected and after.refusals == before.refusals  # the bridge never saw it
        assert after.mode == before.mode == "IDLE"
    finally:
        sub.undeclare()


def test_the_planner_cannot_approve(stack, sessions):
    plan = stack.goal(1, [0.0, 0.82])
    req = schema.ApproveRequest(plan_id=plan.plan_id, who="planner", digest=stack.digests[plan.plan_id])
    replies = list(sessions["planner"].get(stack.keys.approve, payload=schema.encode(req), timeout=2.0))
    assert replies == []  # denied at the router, as if there were no bridge: the query never reached it
    time.sleep(0.3)
    assert stack.state.mode == "IDLE" and stack.cmds == 0
    assert stack.approve(plan.plan_id).accepted  # the app's own approval still goes through
    stack.wait_mode("EXECUTING")
    assert stack.wait_done(20).mode == "IDLE"


def test_an_observer_may_put_nothing_but_abort(stack, sessions):
    for key, cls in MESSAGES.items():
        if key in ("approve", "abort"):
            continue
        got, sub = _seen(stack, getattr(stack.keys, key))
        try:
            before, after = _after(stack, lambda k=key, c=cls: sessions["observer"].put(getattr(stack.keys, k), _garbage(c)))
            assert _garbage(cls) not in got, key  # (on `state` the probe gets the bridge's own, and only those)
            assert after.refusals == before.refusals and after.mode == before.mode, key
        finally:
            sub.undeclare()
    assert list(sessions["observer"].get(stack.keys.approve, payload=b"x", timeout=1.0)) == []


@pytest.mark.parametrize("role", ["planner", "app", "recorder", "observer"])
def test_abort_from_every_role_holds_the_bridge(stack, sessions, role):
    abort = schema.Abort(stamp_ns=time.time_ns(), who=role, reason="test")
    sessions[role].put(stack.keys.abort, schema.encode(abort))
    held = stack.wait_mode("ABORTED", timeout=2)
    assert f"aborted by {role}" in held.fault
    stack.put(stack.keys.reset, schema.Reset(stamp_ns=time.time_ns(), who="test"))  # the app's right: the probe is app
    stack.wait_mode("IDLE", timeout=2)


def test_only_the_bridge_holds_its_token_and_publishes_state(stack, sessions):
    sessions["planner"].liveliness().declare_token(stack.keys.alive("bridge"))
    sessions["observer"].put(stack.keys.state, _garbage(schema.State))
    tokens = [str(r.ok.key_expr) for r in stack.session.liveliness().get(stack.keys.alive_all, timeout=1.0) if r.ok]
    assert tokens.count(stack.keys.alive("bridge")) == 1  # the real one only
    before = len(stack.states)
    time.sleep(0.2)
    new = stack.states[before:]
    assert new and all(isinstance(s, schema.State) for s in new)  # no garbage reached the probe as a state


def _client_config(stack, role: str, **tls) -> zenoh.Config:
    cfg = settings(stack.endpoints(role))
    cfg["transport"]["link"]["tls"].update(tls)
    return zenoh.Config.from_json5(json.dumps(cfg))


def test_a_session_without_a_certificate_cannot_connect(stack):
    cfg = settings(stack.endpoints("app"))
    tls = cfg["transport"]["link"]["tls"]
    for key in ("connect_private_key", "connect_certificate"):
        tls.pop(key)
    tls["enable_mtls"] = False
    with pytest.raises(zenoh.ZError):
        zenoh.open(zenoh.Config.from_json5(json.dumps(cfg)))


def test_plain_tcp_to_the_router_cannot_connect(stack):
    plain = dataclasses.replace(stack.endpoints("app"), connect=(stack.router.replace("tls/", "tcp/"),), secure=False)
    with pytest.raises(SessionError, match="could not open a client session as app"):
        open_session(plain)


def test_a_certificate_from_another_ca_cannot_connect(stack, tmp_path):
    other = pki.ensure(tmp_path / "elsewhere")  # a CA of its own: its app certificate is no app of ours
    ours = pki.credential("app", stack.home)
    cfg = _client_config(
        stack, "app", root_ca_certificate=str(ours.ca), connect_private_key=str(other / "app.key"),
        connect_certificate=str(other / "app.pem"),
    )  # fmt: skip
    with pytest.raises(zenoh.ZError):
        zenoh.open(cfg)


def test_an_observers_certificate_cannot_open_a_session_on_the_router(stack):
    """Of the observers' own CA, which the router does not trust: no observer takes one of its sessions."""
    with pytest.raises(SessionError, match="never to the bridge's router"):
        open_session(dataclasses.replace(stack.endpoints("observer"), connect=(stack.router,)))


def test_a_users_own_tool_joins_as_an_observer_with_the_printed_config(stack):
    run = subprocess.run(
        [sys.executable, "-m", "glovebox.cli", "credentials", "observer", "--connect", stack.relay, "--prefix", stack.prefix],
        cwd=REPO, env=dict(os.environ, GLOVEBOX_HOME=str(stack.home)), capture_output=True, text=True,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    path = run.stdout.strip()
    assert path.endswith("observer.json5") and os.stat(path).st_mode & 0o077 == 0
    states = []
    with zenoh.open(zenoh.Config.from_file(path)) as tool:  # exactly as the README shows
        tool.declare_subscriber(stack.keys.state, lambda s: states.append(schema.decode(schema.State, s.payload.to_bytes())))
        wait_for(lambda: len(states) > 3, 5, "the bridge's state, in the tool")
        got, sub = _seen(stack, stack.keys.goal)
        try:
            tool.put(stack.keys.goal, _garbage(schema.Goal))
            time.sleep(0.3)
            assert _garbage(schema.Goal) not in got  # it reads, it does not command
        finally:
            sub.undeclare()
