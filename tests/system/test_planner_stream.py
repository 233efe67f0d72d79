"""The planner's stream and its solves: a stream never runs beside a solve.

One casadi solve holds the GIL throughout (up to ~30 ms on Valkyrie, a terminal solve
that fails and rebuilds its QP): a reach-map solve that overran an approval starved
the stream mid-motion, and the bridge's watchdog held. The planner service runs here in
this process, so that the test can be the solve in progress: it holds the service's
`solving` lock while the supervisor approves. A real bridge process (the router) on
127.0.0.1, plain tcp.
"""

import gc
import sys
import threading
import time

import numpy as np

from glovebox.harness import Stack, client, wait_for
from planner_service.config import PlannerConfig
from planner_service.service import PlannerService
from wire import schema

#: s the test's "solve" lasts: longer than any stall the stream could absorb, within the bridge's 1 s for a first command
SOLVE_S = 0.5


def test_an_approved_stream_waits_for_the_solve_in_progress_and_no_solve_starts_beside_it(tmp_path):
    stack = Stack(tmp_path, planner=False, secure=False, segment_time=0.3)
    service = PlannerService(
        PlannerConfig(endpoints=client(stack.router, "planner"), prefix=stack.prefix, segment_s=0.3, cpus_awake=False)
    )
    stop = threading.Event()
    runner = threading.Thread(target=service.run, args=(stop,), daemon=True)
    interval = sys.getswitchinterval()
    runner.start()
    try:
        wait_for(lambda: stack.alive.get("planner"), 60, "the in-process planner")
        wait_for(lambda: stack.maps, 60, "the first reach map")  # the map is done: nothing solves now
        plan = stack.goal(1, [0.0, 0.82])
        assert plan.feasible, plan.reason
        commands = stack.cmds
        with service.solving:  # a solve in progress, as the approval comes
            assert stack.approve(plan.plan_id).accepted
            wait_for(lambda: service._streaming(), 5, "the stream's thread")
            time.sleep(SOLVE_S)
            assert stack.cmds == commands, "the stream ran beside a solve"
            assert stack.state.mode == "ARMED"
            assert not service._map_step()  # and no map step starts while the stream lives
        stack.wait_mode("EXECUTING")
        end = stack.wait_done(20)
        assert end.mode == "IDLE", (end.mode, end.fault)
        assert stack.cmds > commands
        np.testing.assert_allclose(schema.unpack(end.object, 3)[:2], [0.0, 0.82], atol=0.01)
    finally:
        stop.set()
        runner.join(10)
        stack.close()
        # what the service set for its own process (wire.realtime): not for the rest of this one's tests
        sys.setswitchinterval(interval)
        gc.unfreeze()
