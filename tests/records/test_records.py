"""Recording a real run over Zenoh, reading it back, replaying and reporting it."""

import json
import signal
import threading
import time

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer

from app.replay import Refuse, Timeline, replay
from assets import SCENES
from glovebox.cli import main
from glovebox.harness import Stack, free_port, wait_for
from planner.scene import load_scene
from records import recording
from records.recorder import McapLog
from records.recording import RecordingError
from records.summary import report
from wire import schema

TARGET = [0.0, 1.02]
#: m: the planned-vs-measured ZMP of a nominal run on the quasi-static backend stays under this. That
#: backend reproduces the plan, so all it shows is the sampling: the first state at or past a waypoint's
#: phase is up to 0.03 of a segment on. Over the first waypoints (this module's run aborts at about phase
#: 2.5) that moves it 1-2 µm; over the whole path up to 0.7 mm where the supports ramp fastest (RMS
#: 0.01-0.21 mm, five runs). A bar 0.1 kg heavier than planned moves it 0.7-1.3 mm at every waypoint, RMS 1.0 mm.
ZMP_NOMINAL = 5e-4


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """goal → preview → approve → execution → abort → reset, recorded by `glovebox record`."""
    tmp = tmp_path_factory.mktemp("record")
    stack = Stack(tmp, segment_time=0.4)
    try:
        stack.start("recorder", ["record", "--prefix", stack.prefix, "--connect", stack.router, "--out", str(tmp / "rec")])
        wait_for(lambda: stack.alive.get("recorder"), 30, "the recorder")
        plan = stack.goal(7, TARGET)
        assert stack.approve(plan.plan_id).accepted
        stack.wait_mode("EXECUTING")
        time.sleep(1.0)
        stack.put(stack.keys.abort, schema.Abort(stamp_ns=time.time_ns(), who="test", reason="recorded abort"))
        stack.wait_mode("ABORTED")
        stack.put(stack.keys.reset, schema.Reset(stamp_ns=time.time_ns(), who="test"))
        stack.wait_mode("IDLE")
        time.sleep(0.3)
        stack.kill("recorder", signal.SIGTERM)
        (path,) = (tmp / "rec").glob("*.mcap")
        yield path, plan, stack.states[:]
    finally:
        stack.close()


def test_every_message_is_there_in_order_and_intact(recorded):
    path, plan, states = recorded
    records = list(recording.read(path))
    topics = [r.topic for r in records]
    first = {t: topics.index(t) for t in ("goal", "plan", "approved", "cmd", "abort", "reset")}
    assert first["goal"] < first["plan"] < first["approved"] < first["cmd"] < first["abort"] < first["reset"]
    assert [r.log_ns for r in records] == sorted(r.log_ns for r in records)
    (got,) = [r.message for r in records if r.topic == "plan"]
    assert got == plan  # every field, the byte arrays included
    (approval,) = [r.message for r in records if r.topic == "approved"]
    assert approval.accepted and approval.plan_id == plan.plan_id and approval.who == "test"
    (abort,) = [r.message for r in records if r.topic == "abort"]
    assert abort.who == "test" and abort.reason == "recorded abort"
    # cmd and state are DROP by design (a slow subscriber must never stall the robot), so
    # during one of this VM's 30-95 ms stalls the recorder may miss a tick: allow 1%
    cmds = [r.message for r in records if r.topic == "cmd"]
    seqs = [c.seq for c in cmds]
    assert seqs == sorted(set(seqs)) and len(seqs) > 100 and len(seqs) >= 0.99 * (seqs[-1] + 1)
    modes = [r.message.mode for r in records if r.topic == "state"]
    assert "EXECUTING" in modes and modes.index("EXECUTING") < modes.index("ABORTED") < len(modes) - modes[::-1].index("IDLE")
    recorded_state = {s.seq: s for s in (r.message for r in records if r.topic == "state")}
    lo, hi = min(recorded_state), max(recorded_state)
    seen = [s for s in states if lo <= s.seq <= hi]  # what the probe saw while the recorder ran
    present = [s for s in seen if s.seq in recorded_state]
    assert len(seen) > 100 and len(present) >= 0.99 * len(seen) and all(recorded_state[s.seq] == s for s in present)
    faults = [r.message.fault for r in records if r.topic == "faults"]
    assert any("aborted by test" in f for f in faults)
    alive = {(r.message.process, r.message.alive) for r in records if r.topic == "alive"}
    assert ("bridge", True) in alive and ("planner", True) in alive


def test_foxglove_can_read_it_json_with_json_schemas(recorded):
    path, *_ = recorded
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert {c.message_encoding for c in summary.channels.values()} == {"json"}
    assert {s.encoding for s in summary.schemas.values()} == {"jsonschema"}
    topics = {c.topic for c in summary.channels.values()}
    assert {"/goal", "/plan", "/approved", "/abort", "/reset", "/cmd", "/state", "/status", "/alive", "/faults"} <= topics


def test_replay_shows_the_recorded_states(recorded, planner):
    path, _, _ = recorded
    records = list(recording.read(path))
    tl = Timeline(records, planner.robot, planner.candidates)
    states = [r for r in tl.records if r.topic == "state"]
    for r in (states[5], states[len(states) // 2], states[-1], states[3]):  # forward, then back
        tl.seek((r.log_ns - tl.t0) / 1e9)
        np.testing.assert_array_equal(tl.sup.live.q, schema.unpack(r.message.q, 8))
        assert tl.sup.live.mode == r.message.mode
    tl.seek(tl.duration)
    assert any("approved for test" in e for e in tl.events) and any("abort by test" in e for e in tl.events)


def test_a_state_recorded_before_the_tilt_reads_back_level(recorded):
    path, _, _ = recorded
    state = next(r.message for r in recording.read(path) if r.topic == "state")
    data = recording.to_json(state)
    del data["tilt"]
    assert recording.from_json(schema.State, data) == state and state.tilt == 0.0


def test_replay_cannot_command(recorded, monkeypatch):
    import zenoh

    path, _, _ = recorded

    def no(*a, **k):
        raise AssertionError("replay opened a Zenoh session")

    monkeypatch.setattr(zenoh, "open", no)
    stop, ready, errors = threading.Event(), threading.Event(), []

    def run():
        try:
            replay(path, "127.0.0.1", free_port(), stop, ready)
        except Exception as exc:
            errors.append(exc)
            ready.set()

    t = threading.Thread(target=run)
    t.start()
    assert ready.wait(60)
    time.sleep(0.5)
    stop.set()
    t.join(10)
    assert errors == []
    assert Refuse().approve("p", "0" * 64, "x") == (False, "replay: nothing can be approved")


def test_report_summarises_the_motion(recorded, tmp_path):
    path, plan, _ = recorded
    text = report(path, tmp_path)
    assert f"Motion of plan {plan.plan_id}, approved by test" in text
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["ended_in"] == "ABORTED" and 0 < s["end_phase"] < len(plan.waypoints)
    assert s["aborts"] == [{"who": "test", "reason": "recorded abort"}]
    assert s["zmp_margin_min_m"] >= 0 and s["peak_support_force_n"] > 0
    for name in ("configurations.png", "zmp.png", "forces.png"):
        assert (tmp_path / name).stat().st_size > 10_000


def test_report_sets_the_motion_against_the_approved_plan(recorded, tmp_path, monkeypatch):
    path, plan, _ = recorded
    text = report(path, tmp_path)
    versus = json.loads((tmp_path / "summary.json").read_text())["planned_vs_measured"]
    rows = versus["waypoints"]
    assert versus["plan_digest"] == schema.digest(schema.encode(plan)) and len(rows) >= 2  # aborted at about phase 2.5
    for r in rows:
        w = plan.waypoints[r["waypoint"]]
        assert r["phase"] >= r["waypoint"] + 1
        np.testing.assert_array_equal(r["zmp_planned_m"], schema.unpack(w.zmp, 2))
        np.testing.assert_array_equal(r["gamma_planned_n"], schema.unpack(w.gamma, 4))
    assert versus["zmp_error_m"]["max"] <= ZMP_NOMINAL
    assert versus["zmp_error_m"]["rms"] <= versus["zmp_error_m"]["max"]
    assert "planned against measured at each waypoint reached" in text and "max / RMS over the waypoints: ZMP" in text
    assert "base tilt: at most 0.00°" in text  # the quasi-static backend's base does not tilt
    rides = json.loads((tmp_path / "summary.json").read_text())["ride_throughs"]
    assert rides >= 0 and f"ride-throughs: {rides}" in text  # 0 unless this machine stalled the stream
    without_plan = [r for r in recording.read(path) if r.topic != "plan"]  # a recorder started after the preview
    monkeypatch.setattr(recording, "read", lambda _: iter(without_plan))
    assert "the approved plan is not in the recording" in report(path, tmp_path)
    assert json.loads((tmp_path / "summary.json").read_text())["planned_vs_measured"] is None


@pytest.mark.slow  # ~15 s: a whole recorded motion
def test_a_heavier_bar_than_planned_shows_in_the_report(tmp_path):
    # 12.1 kg for the planned 12: the paper's start holds the ZMP 2 mm inside r_s, so 0.2 kg more faults at once
    stack = Stack(tmp_path, segment_time=0.4, bridge_args=["--bar-mass", "12.1"])
    try:
        stack.start("recorder", ["record", "--prefix", stack.prefix, "--connect", stack.router, "--out", str(tmp_path / "rec")])
        wait_for(lambda: stack.alive.get("recorder"), 30, "the recorder")
        plan = stack.goal(7, TARGET)
        assert stack.approve(plan.plan_id).accepted
        stack.wait_mode("EXECUTING")
        stack.wait_done(60)
        time.sleep(0.3)
        stack.kill("recorder", signal.SIGTERM)
    finally:
        stack.close()
    (path,) = (tmp_path / "rec").glob("*.mcap")
    report(path, tmp_path / "report")
    versus = json.loads((tmp_path / "report" / "summary.json").read_text())["planned_vs_measured"]
    assert len(versus["waypoints"]) == len(plan.waypoints)
    # all along the path, not at one waypoint: the heavier bar pulls the measured ZMP off the plan's
    assert versus["zmp_error_m"]["rms"] > ZMP_NOMINAL


@pytest.mark.slow  # ~6 s: a recorder process killed and read back
def test_a_recorder_killed_by_sigkill_leaves_a_readable_file(tmp_path):
    stack = Stack(tmp_path, segment_time=0.4)
    try:
        stack.start("recorder", ["record", "--prefix", stack.prefix, "--connect", stack.router, "--out", str(tmp_path / "rec")])
        wait_for(lambda: stack.alive.get("recorder"), 30, "the recorder")
        time.sleep(2.5)
        seq_then = stack.state.seq
        time.sleep(1.2)  # more than one flush period
        stack.kill("recorder", signal.SIGKILL)
    finally:
        stack.close()
    (path,) = (tmp_path / "rec").glob("*.mcap")
    seqs = [r.message.seq for r in recording.read(path) if r.topic == "state"]
    assert seqs and max(seqs) >= seq_then  # at most the last second is lost
    assert seqs == sorted(seqs)
    assert recording.scene_of(path).safe_radius == load_scene("paper").safe_radius  # written before the cut


def test_the_recording_carries_its_scene(recorded):
    path, _, _ = recorded
    scene, paper = recording.scene_of(path), load_scene("paper")
    assert scene.safe_radius == paper.safe_radius
    np.testing.assert_array_equal(scene.support_polygon, paper.support_polygon)
    assert scene.ports == paper.ports


def test_the_scene_is_kept_as_it_was_when_recorded(tmp_path):
    edited = tmp_path / "edited.toml"
    edited.write_text((SCENES / "paper.toml").read_text().replace("safe_radius = 0.15", "safe_radius = 0.12"))
    McapLog(tmp_path / "a.mcap", {}, edited).close()
    edited.write_text("not a scene any more")  # what is on disk now does not matter
    assert recording.scene_of(tmp_path / "a.mcap").safe_radius == 0.12


def test_a_recording_without_a_scene_needs_one_named(tmp_path):
    path = tmp_path / "old.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        w.finish()
    with pytest.raises(RecordingError, match="carries no scene.toml; name its scene with --scene"):
        recording.scene_of(path)
    assert recording.scene_of(path, "paper").safe_radius == load_scene("paper").safe_radius


def test_a_bad_scene_stops_the_recorder_before_any_file(tmp_path, capsys):
    out = tmp_path / "rec"
    assert main(["record", "--scene", "no_such_scene", "--out", str(out), "--connect", "tls/127.0.0.1:9"]) == 2
    assert "scene 'no_such_scene' not found" in capsys.readouterr().err
    assert not list(out.glob("*.mcap"))
