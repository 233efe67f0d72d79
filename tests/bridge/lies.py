"""Lies within the stream's tolerances, against a real Guard and the simulated robot (test_verify, test_valkyrie).

Each lie is a command the planner could have sent: on the path to within its tolerance, its
torque within 10% + 1 N·m of the plan's, at 3 ms from the last command, so that 0.015 rad is
5 rad/s, under the URDF's velocity limits. Only the physics tells the tipping ones.
"""

from __future__ import annotations

import numpy as np

from bridge.safety import Guard
from bridge.sim import SimRobot
from bridge.verify import VerifiedPlan
from planner.physics import Controller
from planner.planning import interpolate
from planner.world import World

MS = 1_000_000
#: the stream arrives 3 ms a command: a lie of 0.015 rad is then 5 rad/s
GAP_MS = 3


def lies(q: np.ndarray, tau: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    first = np.eye(len(q))[0]
    return {
        "q0 +0.015 rad": (q + 0.015 * first, tau),
        "q0 -0.015 rad": (q - 0.015 * first, tau),
        "0.91 tau - 0.95 N·m": (q, 0.91 * tau - 0.95 * np.sign(tau)),
        "1.09 tau + 0.95 N·m": (q, 1.09 * tau + 0.95 * np.sign(tau)),
    }


def stream_with_lies(world: World, plan: VerifiedPlan, every: int, from_phase: float) -> dict:
    """Stream the verified plan through a real guard into the simulated robot, one lie in place of
    every `every`-th command from `from_phase` on (taking turns through `lies`).

    Returns what happened: per lie, whether the guard refused it by "zmp", and what the
    simulated robot measures with it (commanded on a second SimRobot, so the stream's is
    untouched); the largest ZMP the stream's robot measured; the genuine refusals.
    """
    guard = Guard.of(world)
    ctrl = Controller(world.robot, world.scene, list(world.candidates))
    robot = SimRobot(world.robot, world.scene, world.candidates, plan.path[0])
    scratch = SimRobot(world.robot, world.scene, world.candidates, plan.path[0])
    centre, r_s = world.scene.zmp_desired, world.scene.safe_radius
    assert guard.saw_plan(plan.plan_id, plan.digest, 0, 0) == ""
    assert guard.approve(plan, plan.path[0], 0) == (True, "accepted")
    out = {"lies": [], "worst": 0.0, "genuine_refused": []}
    seq, turn = 0, 0
    while True:
        phase = plan.phase_of(seq)
        q, gamma = interpolate(plan.path, phase), plan.support_at(phase)
        tau = ctrl(q, gamma)
        final = phase >= plan.last
        now = (seq + 1) * GAP_MS * MS
        lie = None
        if phase >= from_phase and seq % every == 0 and not final:
            names = list(lies(q, tau))
            lie = names[turn % len(names)]
            turn += 1
            q, tau = lies(q, tau)[lie]
        d = guard.command(seq, now, plan.plan_id, q, tau, phase, final, now)
        if lie is not None:
            scratch.command(q, tau)
            measured = float(np.linalg.norm(scratch.measure().zmp - centre))
            out["lies"].append((lie, phase, d.accepted, d.reason, measured))
        elif not d.accepted:
            out["genuine_refused"].append(d.reason)
        if d.accepted:
            robot.command(d.q, d.tau)
            out["worst"] = max(out["worst"], float(np.linalg.norm(robot.measure().zmp - centre)))
        if final:
            break
        seq += 1
    out["mode"], out["r_s"] = guard.mode, r_s
    return out


#: m: the prediction reads Eq. 10 backwards through the plan's G, the simulated robot by NNLS over
#: what touches: measured up to 1.5 mm apart on Valkyrie's lies; a refusal is never further inside
FALSE_ALARM = 0.002


def assert_tipping_lies_refused(result: dict) -> None:
    """The genuine stream ran whole; nothing the guard let through put the measured ZMP outside r_s;
    every lie it refused, it refused by the ZMP, and would have put it at r_s or beyond; and it
    refused some and let some through (pressing a forearm harder into its rim tips nothing)."""
    r_s = result["r_s"]
    assert result["genuine_refused"] == [] and result["mode"] == "IDLE", result
    assert result["worst"] <= r_s, result["worst"]
    refused = [lie for lie in result["lies"] if not lie[2]]
    assert all("would put the ZMP" in reason for _, _, _, reason, _ in refused), refused
    for name, phase, accepted, reason, measured in result["lies"]:
        if accepted:
            assert measured <= r_s, (name, phase, measured)
        else:
            assert measured > r_s - FALSE_ALARM, (name, phase, reason, measured)
    assert 0 < len(refused) < len(result["lies"]), result["lies"]
