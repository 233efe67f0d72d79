"""The preview follows the drag over the bus (issue 23, items 3 and 5), on real processes.

The app sends a drag goal per gizmo update (viser sends ~20 a second) and a goal on release.
The planner plans the newest drag goal when the one it is planning is done (a drag goal's
plan is not cut short by a newer one, so previews keep coming while the mouse moves), and a
release where the drag already planned is answered from that plan, by its question.
"""

import time

import msgspec
import numpy as np

from glovebox.harness import Stack, wait_for
from planner.world import load_world
from wire import schema


def _put(stack: Stack, goal_id: int, target, drag: bool) -> None:
    goal = schema.Goal(goal_id=goal_id, stamp_ns=time.time_ns(), target=schema.pack(target), who="test", drag=drag)
    stack.put(stack.keys.goal, goal)


def test_previews_follow_a_drag_and_the_release_is_answered_from_the_drags_plan(tmp_path):
    scene = load_world("paper").scene
    stack = Stack(tmp_path, segment_time=0.5)
    try:
        wait_for(lambda: stack.maps, 60, "the planner's reach map")
        # a 30 cm drag forward: 40 drag goals 7.5 mm apart, 10 ms apart, faster than the planner plans
        # (15-50 ms a goal here): a plan cut short by each newer goal would leave no preview to show
        path = [scene.object_start + [0.0, d] for d in np.linspace(0.0, 0.30, 41)[1:]]
        n = len(stack.plans)
        for k, xy in enumerate(path, start=1):
            _put(stack, k, list(xy), drag=True)
            time.sleep(0.01)
        wait_for(lambda: any(p.goal_id == len(path) for p in stack.plans[n:]), 30, "the last drag goal's preview")
        assert stack.state.mode == "IDLE" and stack.cmds == 0  # 40 previews moved nothing: none was approved
        during = [p for p in stack.plans[n:] if p.goal_id <= len(path)]
        ids = [p.goal_id for p in during]
        print(f"{len(during)} previews for a drag of {len(path)} goals in 0.4 s: {ids}")
        # previews keep coming mid-drag (the newest drag goal planned after each): a plan cut short by
        # every newer goal shows the first few, sent before the flood, and the last (measured: 1-7 and 40)
        mid = [i for i in ids if len(path) // 4 < i < len(path)]
        assert len(mid) >= 3, ids
        assert ids == sorted(set(ids)) and len(ids) < len(path), ids  # each newer than the last; stale ones dropped
        ends = [np.linalg.norm(schema.unpack(p.closest, 2) - scene.object_start) for p in during]
        assert ends[-1] - ends[0] > 0.15, ends  # the end bar followed the mouse forward
        # the release at the last drag target: answered from the drag's plan, the same question and bytes
        last = during[-1]
        m = len(stack.plans)
        t0 = time.monotonic()
        _put(stack, len(path) + 1, list(path[-1]), drag=False)
        released = wait_for(lambda: next((p for p in stack.plans[m:] if p.goal_id == len(path) + 1), None), 30, "the release")
        took = time.monotonic() - t0
        assert released.question == last.question and len(last.question) == 64
        assert msgspec.msgpack.encode(released.waypoints) == msgspec.msgpack.encode(last.waypoints)
        assert released.feasible and released.final_error <= scene.goal_tolerance
        print(f"release -> preview over the bus: {1e3 * took:.0f} ms (planned before in {released.plan_ms:.0f} ms)")
        # the released goal's plan is the one that executes, checked on the wire by its digest
        reply = stack.approve(released.plan_id)
        assert reply.accepted, reply.reason
        stack.wait_mode("EXECUTING", 10)
        end = stack.wait_done(30)
        assert end.mode == "IDLE"
        assert np.linalg.norm(schema.unpack(end.object, 3)[:2] - path[-1]) <= scene.goal_tolerance
        assert stack.approve(last.plan_id).accepted is False  # the drag's preview was never the one to approve
    finally:
        stack.close()
