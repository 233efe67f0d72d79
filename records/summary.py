"""`glovebox report FILE --out DIR`: what an executed motion did, from its recording.

The motion is the last accepted approval's: the bridge's states from that approval
until it left EXECUTING. The paper's three figures are drawn from the measured
states at each waypoint the motion reached (the first state at or past each
integer phase), through the same `planner.report.figures` as `glovebox plan`; the
link geometry comes from Pinocchio at the measured q, the forces, torques, ZMP and
FZMP are the bridge's measurements. The summary gives the ZMP margin, the peak
support force and torque, the faults, aborts and refusals, and who approved.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

import assets
from planner.physics import Checker
from planner.report import figures
from planner.world import load_world
from records import recording
from records.recording import RecordingError
from wire import schema
from wire.schema import MOVING


def _motion(records: list[recording.Record]):
    approvals = [r for r in records if r.topic == "approved" and r.message.accepted]
    if not approvals:
        raise RecordingError("the recording has no accepted approval: nothing was executed")
    start = approvals[-1]
    states, seen_exec = [], False
    for r in records:
        if r.topic != "state" or r.log_ns < start.log_ns:
            continue
        if r.message.mode in MOVING:
            seen_exec = True
            states.append(r)
        elif seen_exec:
            states.append(r)  # the state it ended in
            break
    if not states:
        raise RecordingError(f"no bridge state was recorded after the approval of {start.message.plan_id}")
    return start, states


def _samples(states: list[recording.Record]) -> list[recording.Record]:
    """The first state at or past each integer phase, and the last one."""
    out, k = [], 0
    for r in states:
        if r.message.phase >= k:
            out.append(r)
            k = int(np.floor(r.message.phase)) + 1
    if out[-1] is not states[-1]:
        out.append(states[-1])
    return out


def report(path: Path, out: Path, scene_name: str | None = None) -> str:
    """The figures and summary of a recording, checked against its own scene (or `scene_name`)."""
    records = list(recording.read(path))
    if not records:
        raise RecordingError(f"{path}: no message could be read")
    world = load_world(recording.scene_of(path, scene_name))
    scene, robot, candidates = world.scene, world.robot, world.candidates
    checker = Checker(robot, scene, candidates, grasp=world.grasp)
    approval, states = _motion(records)
    n, k = robot.nq, len(candidates)
    steps = []
    for r in _samples(states):
        st = r.message
        q, gamma = schema.unpack(st.q, n), schema.unpack(st.gamma, k)
        # the geometry from Pinocchio at the measured q; the forces, ZMP, FZMP and torques as measured
        ev = checker.evaluate(q, gamma, np.zeros(2))
        forces = schema.unpack(st.contact_forces, (k, 3))
        steps.append(
            dataclasses.replace(
                ev,
                contacts=tuple(dataclasses.replace(c, force=f) for c, f in zip(ev.contacts, forces)),
                zmp=schema.unpack(st.zmp, 2),
                fzmp=schema.unpack(st.fzmp, 2),
                object=schema.unpack(st.object, 3),
                tau=schema.unpack(st.tau, n),
            )
        )
    out.mkdir(parents=True, exist_ok=True)
    figures(steps, scene, out)

    every = [r.message for r in states]
    dist = np.array([s.zmp_distance for s in every])
    gammas = np.array([schema.unpack(s.gamma, k) for s in every])
    taus = np.array([schema.unpack(s.tau, n) for s in every])
    peak_joint = int(np.argmax(np.max(np.abs(taus), axis=0) / robot.effort_limit))
    summary = {
        "recording": str(path),
        "plan_id": approval.message.plan_id,
        "approved_by": approval.message.who,
        "approved_ns": approval.log_ns,
        "duration_s": (states[-1].log_ns - approval.log_ns) / 1e9,
        "ended_in": every[-1].mode,
        "end_phase": every[-1].phase,
        "zmp_margin_min_m": float(scene.safe_radius - dist.max()),
        "zmp_distance_max_m": float(dist.max()),
        "peak_support_force_n": float(gammas.max()),
        "peak_torque_norm_nm": float(np.linalg.norm(taus, axis=1).max()),
        "peak_torque_joint": robot.joint_names[peak_joint],
        "peak_torque_joint_nm": float(np.abs(taus[:, peak_joint]).max()),
        "faults": [{"mode": r.message.mode, "fault": r.message.fault} for r in records if r.topic == "faults"],
        "aborts": [{"who": r.message.who, "reason": r.message.reason} for r in records if r.topic == "abort"],
        "refusals": [
            {"plan_id": r.message.plan_id, "who": r.message.who, "reason": r.message.reason}
            for r in records
            if r.topic == "approved" and not r.message.accepted
        ],
        "rejected_commands": every[-1].rejected,
        # a supervisor who took control without the holder's release, as the app said it (named both)
        "overrides": [
            r.message.text
            for r in records
            if r.topic == "status" and r.message.process == "app" and r.message.text.startswith("override:")
        ],
        "scene": assets.shown(scene.path),
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    lines = [
        f"Motion of plan {summary['plan_id']}, approved by {summary['approved_by'] or 'an unnamed sender'}",
        f"  {summary['duration_s']:.2f} s, ended {summary['ended_in']} at phase {summary['end_phase']:.2f}",
        f"  ZMP: at most {summary['zmp_distance_max_m']:.4f} m from the centre, "
        f"margin {summary['zmp_margin_min_m']:.4f} m to r_s",
        f"  peak support force {summary['peak_support_force_n']:.1f} N; peak ‖τ‖ {summary['peak_torque_norm_nm']:.1f} N·m "
        f"(worst joint {summary['peak_torque_joint']} {summary['peak_torque_joint_nm']:.1f} N·m)",
        f"  faults: {'; '.join(f['fault'] for f in summary['faults']) or 'none'}",
        f"  aborts: {'; '.join(a['who'] + ': ' + a['reason'] for a in summary['aborts']) or 'none'}",
        f"  refused approvals: {len(summary['refusals'])}; rejected commands: {summary['rejected_commands']}",
        f"  control overrides: {'; '.join(summary['overrides']) or 'none'}",
        f"wrote {out / 'summary.json'}, configurations.png, zmp.png, forces.png",
    ]
    return "\n".join(lines)
