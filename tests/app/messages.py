"""Well-formed wire messages for the app's tests: a bridge state and a planner preview."""

import itertools
import time

import numpy as np

from wire import schema

N, K = 8, 4
#: the bridge's seq counts up; the app shows no state whose seq does not
_SEQ = itertools.count()


def state(
    mode="IDLE",
    gamma=None,
    plan_id="",
    bar=(0.0, 0.0, 0.0),
    tau=None,
    seq=None,
    q=None,
    k=K,
    phase=0.0,
    tilt=0.0,
    riding=False,
    ridden_ms=0.0,
) -> schema.State:
    """A bridge state of the paper's robot (N joints, K candidates), or of another robot: q (n,), k candidates."""
    z = schema.pack
    q = np.zeros(N) if q is None else np.asarray(q, dtype=float)
    return schema.State(
        seq=next(_SEQ) if seq is None else seq, stamp_ns=time.time_ns(), mode=mode, mode_since_ns=0, plan_id=plan_id,
        q=z(q), tau=z(np.ones(len(q)) if tau is None else tau),
        contact_forces=z(np.zeros((k, 3))), contact_points=z(np.zeros((k, 3))), gamma=z(np.zeros(k) if gamma is None else gamma),
        zmp=z([0.0, 0.1]), fzmp=z([0.0, 0.2]), zmp_distance=0.1, object=z(bar), hands=z(np.zeros((2, 3))), phase=phase,
        fault="", clamped=[], accepted=0, rejected=0, last_reject="", tilt=tilt,
        riding=riding, ridden_ms=ridden_ms,
    )  # fmt: skip


def plan(goal_id, feasible=True, reason="", final_error=0.0, binding=(), zmp=None) -> schema.Plan:
    """A preview of 3 waypoints; zmp (3, 2) m, the planned ZMP of each (default the origin)."""
    z = schema.pack
    zmp = np.zeros((3, 2)) if zmp is None else np.asarray(zmp, float)
    wps = [
        schema.PlanWaypoint(
            index=i, status="solved" if feasible or i == 0 else "failed", phase="path" if i < 2 else "settle",
            reason="" if feasible or i == 0 else "ZMP 0.1600 m from the centre, outside the safe circle r_s = 0.15",
            q=z(np.zeros(N)), tau=z(np.zeros(N)), gamma=z(np.zeros(K)), contact_points=z(np.zeros((K, 3))),
            contact_forces=z(np.zeros((K, 3))), zmp=z(zmp[i]), fzmp=z(np.zeros(2)), object=z(np.zeros(3)),
            object_desired=z(np.zeros(2)), hands=z(np.zeros((2, 3))),
        )
        for i in range(3)
    ]  # fmt: skip
    return schema.Plan(
        plan_id=f"p{goal_id}", goal_id=goal_id, stamp_ns=0, feasible=feasible, reason=reason,
        joint_names=[f"j{i}" for i in range(N)], contact_names=[f"c{i}" for i in range(K)], start_q=z(np.zeros(N)),
        start_gamma=z(np.zeros(K)), segment_s=0.5, rate_hz=500.0, waypoints=wps, goal=z([0.0, 1.0]), goal_tolerance=0.01,
        final_error=final_error, closest=z([0.0, 1.0 - final_error]), binding=list(binding),
    )  # fmt: skip
