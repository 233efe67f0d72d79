"""The supervisor's part of the three-machine test, run on the app's "machine" (its namespace).

    GLOVEBOX_HOME=<the app's exported credentials> python -m tests.system.machine_driver ROUTER PREFIX

As the app role (its certificate, its rights): waits for the bridge, the planner and the
app, puts a goal, approves its preview, and waits for the motion's end; prints one JSON
line with what it saw. The GUI process runs beside it; this drives the bus as it does.
"""

from __future__ import annotations

import json
import sys
import threading
import time

from wire import schema
from wire.errors import SessionError
from wire.keys import Keys
from wire.session import Endpoints, open_session

TARGET = [0.0, 0.82]


def main(router: str, prefix: str) -> int:
    keys = Keys(prefix)
    seen: dict = {"alive": set(), "plans": [], "modes": []}
    lock = threading.Lock()

    def on_alive(sample):
        with lock:
            name = str(sample.key_expr).rsplit("/", 1)[-1]
            (seen["alive"].add if sample.kind == sample.kind.PUT else seen["alive"].discard)(name)

    def on_plan(sample):
        raw = sample.payload.to_bytes()
        with lock:
            seen["plans"].append((schema.decode(schema.Plan, raw), schema.digest(raw)))

    def on_state(sample):
        with lock:
            seen["modes"].append(str(schema.decode(schema.State, sample.payload.to_bytes()).mode))

    def wait(cond, timeout, what):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with lock:
                if cond():
                    return
            time.sleep(0.01)
        raise TimeoutError(what)

    out = {"ok": False}
    deadline = time.monotonic() + 60
    while True:  # the bridge's router comes up a few seconds after it starts
        try:
            session = open_session(Endpoints.client("app", router, prefix=prefix))
            break
        except SessionError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.2)
    with session as s:
        s.liveliness().declare_subscriber(keys.alive_all, on_alive, history=True)
        s.declare_subscriber(keys.plan, on_plan)
        s.declare_subscriber(keys.state, on_state)
        try:
            wait(lambda: {"bridge", "planner", "app"} <= seen["alive"], 60, "bridge, planner and app alive")
            goal = schema.Goal(goal_id=1, stamp_ns=time.time_ns(), target=schema.pack(TARGET), who="three-machine test")
            s.put(keys.goal, schema.encode(goal))
            wait(lambda: seen["plans"], 60, "the preview")
            plan, digest = seen["plans"][-1]
            req = schema.ApproveRequest(plan_id=plan.plan_id, who="three-machine test", digest=digest)
            replies = [r for r in s.get(keys.approve, payload=schema.encode(req), timeout=5.0) if r.ok]
            reply = schema.decode(schema.ApproveReply, replies[0].ok.payload.to_bytes()) if replies else None
            out["approved"] = bool(reply and reply.accepted)
            wait(lambda: "EXECUTING" in seen["modes"], 10, "the motion")
            wait(lambda: seen["modes"][-1] == "IDLE" and "EXECUTING" in seen["modes"], 60, "the motion's end")
            out.update(ok=out["approved"], feasible=plan.feasible, final_error=plan.final_error)
        except TimeoutError as exc:
            out["timeout"] = str(exc)
        with lock:
            out["alive"] = sorted(seen["alive"])
            out["modes"] = sorted(set(seen["modes"]))
    print(json.dumps(out), flush=True)
    return 0 if out["ok"] else 1


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:3]))
