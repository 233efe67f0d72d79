"""No client can starve the bus: observers connect to the relay, and the stack's own processes always get in.

`glovebox up` on 127.0.0.1 with its defaults (mutual TLS, the router's access control, the
observers' relay), and sessions holding the observers' certificate. The router's sessions
are shared by every certificate it trusts (16); an observer's is of a CA it does not trust,
so observers can take only the relay's.
"""

import dataclasses
import json
import os
import signal
import threading
import time

import pytest
import zenoh

from glovebox.harness import FLAGS, VIEW, Stack, chromium, log_in, new_login, wait_for
from wire import access, pki, schema
from wire.errors import SessionError
from wire.session import open_session, settings

TARGET = [0.0, 1.02]  # the paper's path, out to its far end
#: observer sessions held open: more than the router's sessions, fewer than the relay's
HELD = 50


@pytest.fixture
def up(tmp_path):
    stack = Stack(tmp_path, segment_time=1.0, up=())
    yield stack
    stack.close()


def _restarted(stack: Stack, name: str) -> None:
    """SIGKILL `up`'s child `name`; wait until up has started it again and its token is back."""
    command = "record" if name == "recorder" else name  # `glovebox record` runs the recorder
    pid = stack.pid(command)
    assert pid is not None, f"no {name} process"
    os.kill(pid, signal.SIGKILL)
    wait_for(lambda: stack.alive.get(name) is False, 10, f"the killed {name}'s token to go")
    wait_for(lambda: stack.alive.get(name), 60, f"the restarted {name}'s token")
    assert stack.pid(command) not in (None, pid)


def test_fifty_observers_held_open_keep_no_stack_process_out(up):
    assert HELD > access.MAX_SESSIONS and HELD < access.RELAY_MAX_SESSIONS
    held = [open_session(up.endpoints("observer")) for _ in range(HELD)]
    try:
        states = []
        held[-1].declare_subscriber(up.keys.state, lambda s: states.append(s))
        wait_for(lambda: len(states) > 5, 10, "the bridge's state, on the 50th observer")
        # the app killed: up starts it again, and it reconnects
        _restarted(up, "app")
        # a new planner session opens
        with open_session(up.endpoints("planner")) as planner:
            assert planner.info.zid() is not None
        # a browser's Abort reaches the bridge, and it holds
        from playwright.sync_api import sync_playwright

        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=chromium(), headless=True, args=FLAGS)
            try:
                page = browser.new_page(viewport=VIEW)
                log_in(page, new_login(up.home, up.gui_port, "alice", "supervisor"))
                page.get_by_text("planner alive · bridge alive").wait_for(timeout=60_000)
                page.get_by_role("button", name="Abort").click()
                aborted = up.wait_mode("ABORTED", timeout=10)
                assert "aborted by alice" in aborted.fault, aborted.fault
            finally:
                browser.close()
    finally:
        for s in held:
            s.close()


def _churn(stack: Stack, stop: threading.Event, counts: dict) -> None:
    """An observer that connects and drops in a tight loop: to the relay, and to the router (refused)."""
    relay, router = stack.endpoints("observer"), dataclasses.replace(stack.endpoints("observer"), connect=(stack.router,))
    while not stop.is_set():
        for where, ep in (("relay", relay), ("router", router)):
            try:
                open_session(ep).close()
                counts[where] += 1
            except Exception:
                counts[f"{where} refused"] += 1


def test_an_observer_reconnecting_in_a_loop_stops_neither_a_motion_nor_a_recorders_return(up):
    stop, counts = threading.Event(), {"relay": 0, "router": 0, "relay refused": 0, "router refused": 0}
    churn = threading.Thread(target=_churn, args=(up, stop, counts), daemon=True)
    t0 = time.monotonic()
    churn.start()
    try:
        plan = up.goal(1, TARGET)
        assert plan.feasible, plan.reason
        assert up.approve(plan.plan_id).accepted
        up.wait_mode("EXECUTING")
        end = up.wait_done(60)
        assert end.mode == "IDLE", (end.mode, end.fault)
        _restarted(up, "recorder")
        time.sleep(max(0.0, 10.0 - (time.monotonic() - t0)))  # 10 s of it at least
    finally:
        stop.set()
        churn.join(10)
    print(f"observer churn: {counts}")
    assert counts["relay"] > 20 and counts["relay refused"] == 0, counts
    assert counts["router"] == 0 and counts["router refused"] > 20, counts  # the router never took one


def test_an_observer_through_the_relay_reads_state_at_full_rate_and_may_put_only_abort(tmp_path):
    stack = Stack(tmp_path, segment_time=0.5)
    try:
        with open_session(stack.endpoints("observer")) as observer:
            got: list[float] = []
            observer.declare_subscriber(stack.keys.state, lambda _: got.append(time.monotonic()))
            wait_for(lambda: got, 10, "the first state")
            relayed, direct = len(got), len(stack.states)  # the probe: a client of the router itself
            time.sleep(2.0)
            relayed, direct = len(got) - relayed, len(stack.states) - direct
            print(f"state in 2 s: {relayed} through the relay, {direct} at the router")
            # every state the router's own clients get (the bridge's ~95 Hz: BridgeConfig.state_hz is its minimum)
            assert relayed >= direct - 2 and direct >= 180, (relayed, direct)
            # a goal, a reset, a command, a plan from the observer: dropped at the relay
            seen = {k: [] for k in ("goal", "reset", "cmd", "plan")}
            subs = [stack.session.declare_subscriber(getattr(stack.keys, k), lambda s, k=k: seen[k].append(s)) for k in seen]
            goal = schema.Goal(goal_id=7, stamp_ns=time.time_ns(), target=schema.pack(TARGET), who="observer")
            observer.put(stack.keys.goal, schema.encode(goal))
            observer.put(stack.keys.reset, schema.encode(schema.Reset(stamp_ns=time.time_ns(), who="observer")))
            observer.put(stack.keys.cmd, b"\x93not a command")
            observer.put(stack.keys.plan, b"\x93not a plan")
            assert list(observer.get(stack.keys.approve, payload=b"x", timeout=1.0)) == []  # no query either
            time.sleep(0.5)
            assert seen == {k: [] for k in seen} and stack.state.mode == "IDLE", seen
            # its abort holds the bridge
            observer.put(stack.keys.abort, schema.encode(schema.Abort(stamp_ns=time.time_ns(), who="observer")))
            held = stack.wait_mode("ABORTED", timeout=5)
            assert "aborted by observer" in held.fault
            for sub in subs:
                sub.undeclare()
    finally:
        stack.close()


def test_an_observers_certificate_is_refused_by_the_router_and_the_bridges_by_the_relay(tmp_path):
    stack = Stack(tmp_path, planner=False)
    try:
        with pytest.raises(SessionError, match="never to the bridge's router"):
            open_session(dataclasses.replace(stack.endpoints("observer"), connect=(stack.router,)))
        # the relay trusts the stack's CA too (for the router above it), and passes what its router (CN bridge)
        # sends: the bridge's certificate, presented by a client, must not pass for it. It is serverAuth only
        with open_session(stack.endpoints("observer")):  # the relay is up: the observer's own certificate connects
            pass
        cfg = settings(stack.endpoints("observer"))
        bridge = pki.credential("bridge", stack.home)
        cfg["transport"]["link"]["tls"].update(connect_private_key=str(bridge.key), connect_certificate=str(bridge.cert))
        with pytest.raises(zenoh.ZError):
            zenoh.open(zenoh.Config.from_json5(json.dumps(cfg)))
    finally:
        stack.close()
