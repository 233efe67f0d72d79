"""The bridge on MuJoCo (--backend mujoco --lockstep), as real processes over Zenoh: what physics does to a plan.

Findings these tests hold (README, "In physics"): with frictionless edges, as planned, the
paper's path executes to its end inside r_s; with friction on them, the lean at the far end
falls short and the bridge faults, the robot upright on the edges; a heavier bar or a push
faults too, and nobody tips; without the edges the same stream tips the robot over.
"""

import re
import time

import numpy as np

from glovebox.harness import Stack
from wire import schema

FRONT_EDGE = 0.16  # m: the paper scene's support polygon, from its centre to its front edge (assets/scenes/paper.toml)


def _run(tmp_path, scene, *bridge_args, env=None, timeout=30.0):
    """Plan the scene's path end on the bridge's measured start, approve it, and let it run out: the states
    from the approval on, the plan and the stack's end state."""
    stack = Stack(tmp_path, bridge_args=["--backend", "mujoco", "--lockstep", *bridge_args], bridge_env=env)
    try:
        plan = stack.goal(1, list(scene.path_xy()[-1]))
        assert plan.feasible, plan.reason
        reply = stack.approve(plan.plan_id)
        assert reply.accepted, reply.reason
        first = len(stack.states)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and (len(stack.states) == first or stack.state.mode in ("ARMED", "EXECUTING")):
            time.sleep(0.05)
        time.sleep(1.0)  # what the hold does, in physics
        return stack.states[first:], plan, stack.state
    finally:
        stack.close()


def _compare(states, plan, world):
    """Per waypoint reached: (measured − planned ZMP distance from the centre, m; measured γ; planned γ)."""
    c, k = world.scene.zmp_desired, len(world.candidates)
    rows = []
    for i, w in enumerate(plan.waypoints):
        at = next((s for s in states if s.phase >= i + 1), None)
        if at is None:
            break
        planned = float(np.linalg.norm(schema.unpack(w.zmp, 2) - c))
        g, gp = schema.unpack(at.gamma, k), schema.unpack(w.gamma, k)
        rows.append((at.zmp_distance - planned, g, gp))
        print(f"wp {i}: ZMP {at.zmp_distance:.4f} m (planned {planned:.4f}), γ {np.round(g, 1)} N (planned {np.round(gp, 1)})")
    return rows


def test_the_paper_path_executes_in_physics(tmp_path, world, scene):
    """The paper's path to its end, settle included, with frictionless edges as planned: IDLE, the measured
    ZMP inside r_s at every state, the bar at the plan's end."""
    states, plan, end = _run(tmp_path, scene)
    rows = _compare(states, plan, world)
    dz = np.array([r[0] for r in rows])
    loaded = [(g[j], gp[j]) for _, g, gp in rows for j in range(len(gp)) if gp[j] > 20.0]
    rel = max(abs(g - gp) / gp for g, gp in loaded)
    tilt = np.degrees(max(s.tilt for s in states))
    bar = np.linalg.norm(schema.unpack(end.object, 3) - schema.unpack(plan.waypoints[-1].object, 3))
    print(
        f"end {end.mode}; measured − planned ZMP: max {dz.max() * 1e3:+.1f} mm, min {dz.min() * 1e3:+.1f} mm, "
        f"RMS {np.sqrt(np.mean(dz**2)) * 1e3:.1f} mm; support force off the plan by up to {rel:.0%} where it loads "
        f"> 20 N; bar {bar * 1e3:.1f} mm from the plan's end; max tilt {tilt:.2f}°"
    )
    assert end.mode == "IDLE" and end.fault == "", end.fault
    assert len(rows) == len(plan.waypoints)
    assert max(s.zmp_distance for s in states) <= scene.safe_radius
    assert bar <= 0.01
    # measured here: at most 3.9 mm beyond the plan's ZMP (the margin, 5 mm, is what keeps it inside r_s);
    # mostly behind it, by up to 12 cm: the edges carry the start's preload of 33-44 N (README, "In physics")
    assert dz.max() <= scene.zmp_margin
    assert rel <= 0.6  # measured 54 %: the preload, where the plan loads the edges least
    assert tilt < 0.5


def test_port_friction_defeats_the_frictionless_lean_and_the_bridge_faults_upright(tmp_path, world, scene):
    """μ = 0.2 at the edges: friction turns the support force off the forearm's normal and takes from its
    backward push, so at the far end the measured ZMP reaches r_s; the bridge faults and holds, upright."""
    states, plan, end = _run(tmp_path, scene, "--port-friction", "0.2")
    _compare(states, plan, world)
    tilt = np.degrees(max(s.tilt for s in states))
    print(f"end {end.mode}: {end.fault}; max tilt {tilt:.2f}°")
    assert end.mode == "FAULT" and "measured ZMP" in end.fault, end.fault
    faulted = next(i for i, s in enumerate(states) if s.mode == "FAULT")
    assert states[faulted].phase > 7.0  # until it leans in earnest, friction does no harm
    # the state that faults goes out with the mode it was measured in; every one before it is inside r_s
    assert all(s.zmp_distance <= scene.safe_radius for s in states[: faulted - 1])
    assert tilt < 1.0  # held, it stays up on the port edges


def test_a_heavier_bar_faults_before_the_soles_edge_and_does_not_tip(tmp_path, scene):
    states, _, end = _run(tmp_path, scene, "--bar-mass", str(1.3 * scene.object_mass))
    faulted = next(i for i, s in enumerate(states) if s.mode == "FAULT")
    print(f"fault at phase {states[faulted].phase:.2f}: {end.fault}; max tilt {np.degrees(max(s.tilt for s in states)):.2f}°")
    assert "measured ZMP" in end.fault
    assert states[faulted].zmp_distance < FRONT_EDGE
    assert max(s.tilt for s in states) < np.radians(1.0)


def test_a_push_on_the_bar_faults_and_the_robot_stays_up(tmp_path, scene):
    """150 N forward on the bar for 0.2 s, 2 s into the stream: the robot rocks onto its toes, the measured
    ZMP passes r_s and the bridge faults and holds; the edges keep it upright."""
    states, _, end = _run(tmp_path, scene, "--push", "150", "--push-at", "2.0")
    faulted = next(i for i, s in enumerate(states) if s.mode == "FAULT")
    print(f"fault at phase {states[faulted].phase:.2f}: {end.fault}; max tilt {np.degrees(max(s.tilt for s in states)):.2f}°")
    assert "measured ZMP" in end.fault and states[faulted].phase < 7.0  # before the path's own lean would
    assert max(s.tilt for s in states) < np.radians(1.0)


def test_without_the_edges_and_with_no_zmp_fault_the_robot_tips(tmp_path, scene):
    env = {"GLOVEBOX_UNSAFE_TEST": "1"}
    states, _, end = _run(tmp_path, scene, "--no-supports", "--no-zmp-fault", env=env)
    tilt = np.degrees(max(s.tilt for s in states))
    print(f"end {end.mode}; max tilt {tilt:.1f}°")
    assert tilt > 5.0


def test_without_the_edges_the_bridge_faults_and_holds_and_the_robot_stays_up(tmp_path, scene):
    """The same world with the ZMP fault on: the measured ZMP leaves r_s (at the start, or as the bar moves out:
    the FZMP starts 2 mm inside it), the bridge faults and holds, and the robot, held inside its soles, stays up."""
    stack = Stack(tmp_path, bridge_args=["--backend", "mujoco", "--lockstep", "--no-supports"])
    try:
        if stack.state.mode != "FAULT":
            plan = stack.goal(1, list(scene.path_xy()[-1]))
            reply = stack.approve(plan.plan_id)
            assert reply.accepted, reply.reason
        end = stack.wait_mode("FAULT", timeout=30)
        time.sleep(1.0)  # the hold, in physics
        print(f"{end.fault}; tilt {np.degrees(stack.state.tilt):.2f}°")
        assert "measured ZMP" in end.fault
        assert stack.state.tilt < np.radians(1.0) and stack.state.mode == "FAULT"
    finally:
        stack.close()


def test_in_lock_step_the_bridge_faults_at_the_same_command_in_every_run(tmp_path, scene):
    """Lock-step (Backend.lockstep): the bridge checks the measured ZMP after each command, not only when its
    loop runs, so the command the fault comes at is the stream's, the same in two runs: its phase (a command
    is 0.004 of one) and the measured ZMP in the fault's words. At the loop's 100 Hz alone these moved by up
    to 5 commands between runs (issue 20's lean benchmark: its fault phases moved by up to 0.02 a run). The
    accepted count is not compared: a run may refuse one command (CI: 176 and 175 accepted, the same phase; a
    rerun here: 176 both, one refused "not-approved"), and the next steps the engine to its own stream time."""
    ends = []
    for run in range(2):
        home = tmp_path / f"run{run}"
        home.mkdir()
        stack = Stack(home, bridge_args=["--backend", "mujoco", "--lockstep", "--no-supports"])
        try:
            assert stack.state.mode != "FAULT", stack.state.fault  # the settled start is inside r_s
            plan = stack.goal(1, list(scene.path_xy()[-1]))
            assert stack.approve(plan.plan_id).accepted
            end = stack.wait_mode("FAULT", timeout=30)
            assert "measured ZMP" in end.fault and end.rides == 0, (end.fault, end.rides)
            ends.append((end.phase, end.fault))
            print(f"run {run}: {end.accepted} accepted, refusals {end.refusals}")
        finally:
            stack.close()
    print(ends)
    assert ends[0][0] > 0 and ends[0] == ends[1]
    # and at the first command past r_s: here the ZMP moves ~0.1 mm a command (0.1502-0.1504 m at the loop's rate)
    measured = float(re.search(r"measured ZMP ([0-9.]+) m", ends[0][1]).group(1))
    assert scene.safe_radius <= measured < scene.safe_radius + 1e-4, measured
