"""`glovebox report FILE --out DIR`: what an executed motion did, from its recording.

The motion is the last accepted approval's: the bridge's states from that approval
until it left EXECUTING. The paper's three figures are drawn from the measured
states at each waypoint the motion reached (the first state at or past each
integer phase), through the same `planner.report.figures` as `glovebox plan`; the
link geometry comes from Pinocchio at the measured q, the forces, torques, ZMP and
FZMP are the bridge's measurements. The summary gives the ZMP margin, the peak
support force and torque, the faults, aborts and refusals, and who approved.

It sets the motion against the approved plan (the recorded `plan` whose digest the
approval names), waypoint by waypoint (`Deviation`): a backend that does not
reproduce the plan by construction (a physics simulation, the robot) shows where
and by how much its ZMP, supports, bar and joints left it.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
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


#: N: a planned support under this is too small for its relative error to mean anything
LOADED = 5.0


@dataclass(frozen=True)
class Deviation:
    """Planned against measured at one waypoint the motion reached.

    Waypoint i is planned at phase i + 1 (phase 0 is the plan's start_q); it is set
    against the first measured state at or past that phase, so the measurement may
    be up to one state period further along the path (`phase`), and the errors carry
    that lag too: on the paper's path, 0.015 of a segment past the waypoint where the
    supports ramp fastest is 0.7 mm of ZMP with the plan reproduced exactly. Positions
    are in the world frame; every error is the magnitude of measured − planned, so >= 0.
    """

    waypoint: int  # index in the plan's waypoints
    phase: float  # of the measured state, >= waypoint + 1
    zmp_planned_m: tuple[float, float]  # (x, y)
    zmp_measured_m: tuple[float, float]
    zmp_distance_planned_m: float  # from the centre (scene.zmp_desired), as State.zmp_distance
    zmp_distance_measured_m: float
    zmp_error_m: float  # |ZMP measured − planned|
    gamma_planned_n: tuple[float, ...]  # per contact candidate, >= 0
    gamma_measured_n: tuple[float, ...]
    gamma_error_n: float  # max over the candidates of |γ measured − planned|
    gamma_worst: str  # the candidate of gamma_error_n
    #: max of |γ measured − planned| / γ planned over the candidates the plan loads (> LOADED N); None: it loads none
    gamma_relative: float | None
    object_planned_m: tuple[float, float, float]  # the bar's centre
    object_measured_m: tuple[float, float, float]
    object_error_m: float  # |measured − planned|
    tracking_error_rad: float  # |q measured − q planned|∞
    tracking_joint: str  # the joint of tracking_error_rad


#: the errors a Deviation gives, each summed up over the waypoints by `spread`
ERRORS = ("zmp_error_m", "gamma_error_n", "gamma_relative", "object_error_m", "tracking_error_rad")


@dataclass(frozen=True)
class Spread:
    """One error over the waypoints, in its unit: the largest and the RMS."""

    max: float
    rms: float


def spread(rows: list[Deviation], error: str) -> Spread | None:
    """`error` (one of ERRORS) over rows; None when no row has it."""
    v = np.array([x for x in (getattr(r, error) for r in rows) if x is not None])
    return Spread(float(v.max()), float(np.sqrt(np.mean(v**2)))) if v.size else None


def approved_plan(records: list[recording.Record], approval: schema.Approval) -> schema.Plan | None:
    """The recorded plan whose bytes the approval's digest names; None when it was not recorded.

    Its bytes are its encoding again: a recording gives the wire's Struct back exactly,
    and msgpack encodes a Struct one way.
    """
    for r in records:
        if r.topic == "plan" and r.message.plan_id == approval.plan_id:
            if schema.digest(schema.encode(r.message)) == approval.digest:
                return r.message
    return None


def deviations(plan: schema.Plan, samples: list[schema.State], centre: np.ndarray) -> list[Deviation]:
    """Each waypoint the motion reached against the first state at or past its phase (`_samples`)."""
    n, k = len(plan.joint_names), len(plan.contact_names)
    rows: list[Deviation] = []
    for st in samples:
        i = int(np.floor(st.phase)) - 1
        if not 0 <= i < len(plan.waypoints) or (rows and i <= rows[-1].waypoint):
            continue  # phase 0 is the start, and the state it ended in may fall between waypoints
        w = plan.waypoints[i]
        z_p, z_m = schema.unpack(w.zmp, 2), schema.unpack(st.zmp, 2)
        g_p, g_m = schema.unpack(w.gamma, k), schema.unpack(st.gamma, k)
        o_p, o_m = schema.unpack(w.object, 3), schema.unpack(st.object, 3)
        dq = np.abs(schema.unpack(st.q, n) - schema.unpack(w.q, n))
        dg = np.abs(g_m - g_p)
        loaded = g_p > LOADED
        rows.append(
            Deviation(
                waypoint=i,
                phase=st.phase,
                zmp_planned_m=tuple(z_p.tolist()),
                zmp_measured_m=tuple(z_m.tolist()),
                zmp_distance_planned_m=float(np.linalg.norm(z_p - centre)),
                zmp_distance_measured_m=float(np.linalg.norm(z_m - centre)),
                zmp_error_m=float(np.linalg.norm(z_m - z_p)),
                gamma_planned_n=tuple(g_p.tolist()),
                gamma_measured_n=tuple(g_m.tolist()),
                gamma_error_n=float(dg.max(initial=0.0)),
                gamma_worst=plan.contact_names[int(np.argmax(dg))] if k else "",
                gamma_relative=float((dg[loaded] / g_p[loaded]).max()) if loaded.any() else None,
                object_planned_m=tuple(o_p.tolist()),
                object_measured_m=tuple(o_m.tolist()),
                object_error_m=float(np.linalg.norm(o_m - o_p)),
                tracking_error_rad=float(dq.max()),
                tracking_joint=plan.joint_names[int(np.argmax(dq))],
            )
        )
    return rows


def _rides(states: list[schema.State]) -> int:
    """The ride-throughs begun in these states; a bridge restarted mid-recording counts from 0 again."""
    begun = 0
    for a, b in zip(states, states[1:]):
        begun += b.rides - a.rides if b.rides >= a.rides else b.rides
    return begun


def _longest_ride(states: list[schema.State]) -> float:
    """ms, the longest ride-through in these states: a state says a ride's length while it lasts and
    the first after it says the whole (a ride from before the recording is not counted)."""
    seen = [b.ridden_ms for a, b in zip(states, states[1:]) if a.riding or b.riding]
    return float(max(seen, default=0.0))


def _versus_lines(plan: schema.Plan, rows: list[Deviation]) -> list[str]:
    """The text table of `deviations`."""
    if not rows:
        return ["  planned against measured: the motion reached no waypoint"]
    xy = "({:+.4f}, {:+.4f}) {:.4f}".format
    lines = [
        f"  planned against measured at each waypoint reached (plan {plan.plan_id}; errors |measured − planned|):",
        f"    wp  phase  {'ZMP planned (x, y) r':25}  {'measured (x, y) r':25}  ΔZMP m  Δbar m  |Δq|∞ rad (joint)",
        *(
            f"    {r.waypoint:2d}  {r.phase:5.2f}  {xy(*r.zmp_planned_m, r.zmp_distance_planned_m)}  "
            f"{xy(*r.zmp_measured_m, r.zmp_distance_measured_m)}  {r.zmp_error_m:.4f}  {r.object_error_m:.4f}  "
            f"{r.tracking_error_rad:.4f} ({r.tracking_joint})"
            for r in rows
        ),
        "    γ planned/measured, N: " + ", ".join(f"[{c}] {name}" for c, name in enumerate(plan.contact_names)),
    ]
    for r in rows:
        cells = " ".join(f"[{c}] {p:5.1f}/{m:5.1f}" for c, (p, m) in enumerate(zip(r.gamma_planned_n, r.gamma_measured_n)))
        rel = "-" if r.gamma_relative is None else f"{100 * r.gamma_relative:.1f}%"
        lines.append(f"    {r.waypoint:2d}  {cells}  worst Δ {r.gamma_error_n:.2f} N ({r.gamma_worst}), relative {rel}")

    def both(error: str, fmt: str, unit: str, scale: float = 1.0) -> str:
        s = spread(rows, error)
        return "-" if s is None else f"{scale * s.max:{fmt}} / {scale * s.rms:{fmt}}{unit}"

    lines.append(
        f"    max / RMS over the waypoints: ZMP {both('zmp_error_m', '.4f', ' m')}; γ {both('gamma_error_n', '.2f', ' N')}, "
        f"relative {both('gamma_relative', '.1f', '%', 100)}; bar {both('object_error_m', '.4f', ' m')}; "
        f"q {both('tracking_error_rad', '.4f', ' rad')}"
    )
    return lines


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
    samples = _samples(states)
    steps = []
    for r in samples:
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
    plan = approved_plan(records, approval.message)
    rows = [] if plan is None else deviations(plan, [r.message for r in samples], scene.zmp_desired)
    versus = None  # the approved plan not in the recording (the recorder started after its preview)
    if plan is not None:
        versus = {
            "plan_digest": approval.message.digest,
            "waypoints": [dataclasses.asdict(r) for r in rows],
            **{error: dataclasses.asdict(s) if (s := spread(rows, error)) else None for error in ERRORS},
        }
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
        # a backend that measures no base tilt (the quasi-static one: its base is fixed) gives 0
        "tilt_max_deg": float(np.degrees(max(abs(getattr(s, "tilt", 0.0)) for s in every))),
        # the stream went quiet and the bridge followed the verified plan alone (states from before it say 0)
        "ride_throughs": _rides(every),
        "ride_through_max_ms": _longest_ride(every),
        "planned_vs_measured": versus,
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
        f"  base tilt: at most {summary['tilt_max_deg']:.2f}°",
        f"  ride-throughs: {summary['ride_throughs']}"
        + (f" (longest {summary['ride_through_max_ms']:.0f} ms)" if summary["ride_throughs"] else ""),
        *(_versus_lines(plan, rows) if plan else ["  planned against measured: the approved plan is not in the recording"]),
        f"  faults: {'; '.join(f['fault'] for f in summary['faults']) or 'none'}",
        f"  aborts: {'; '.join(a['who'] + ': ' + a['reason'] for a in summary['aborts']) or 'none'}",
        f"  refused approvals: {len(summary['refusals'])}; rejected commands: {summary['rejected_commands']}",
        f"  control overrides: {'; '.join(summary['overrides']) or 'none'}",
        f"wrote {out / 'summary.json'}, configurations.png, zmp.png, forces.png",
    ]
    return "\n".join(lines)
