"""`glovebox replay FILE`: the GUI on a recording, with no robot, no planner and no Zenoh.

The process never opens a Zenoh session, so it has no path to `cmd`; its GUI has
no command buttons, and the actions it is given refuse everything. A timeline
slider, play/pause and step-by-message show the robot, the ZMP, FZMP and forces,
the plans and the approvals as they were at each moment.
"""

from __future__ import annotations

import bisect
import threading
import time
from pathlib import Path

from app.errors import AppError
from app.gui import Body, Gui
from app.login import serve
from app.supervisor import Supervisor
from planner.world import load_world
from records import recording

#: the timeline's refresh while playing (Hz)
PLAY_HZ = 25.0
#: the message kinds the replay shows (the 1 kHz command stream is summarised, not drawn)
SHOWN = ("state", "plan", "goal", "approved", "abort", "reset", "status", "alive", "faults", "reach")


class Refuse:
    """Actions for a replay: there is no robot to command."""

    def send_goal(self, goal) -> None:
        raise AppError("replay: no goals are sent")

    def approve(self, plan_id: str, digest: str, who: str) -> tuple[bool, str]:
        return False, "replay: nothing can be approved"

    def abort(self, who: str, reason: str) -> None:
        pass

    def reset(self, who: str) -> None:
        pass

    def record(self, text: str) -> None:
        pass


class Timeline:
    """The recording, and a Supervisor rebuilt to the state at any moment of it."""

    def __init__(self, records: list[recording.Record], robot, candidates):
        self.records = [r for r in records if r.topic in SHOWN]
        if not self.records:
            raise AppError("the recording holds no state, plan or event to show")
        self.t0 = self.records[0].log_ns
        self.times = [(r.log_ns - self.t0) / 1e9 for r in self.records]
        self.commands = sum(r.topic == "cmd" for r in records)
        self.robot, self.candidates = robot, candidates
        self.events: list[str] = []
        self._new()

    def _new(self) -> None:
        r = self.robot
        self.sup = Supervisor(r.joint_names, [c.arm for c in self.candidates], r.effort_limit, who="replay")
        self.applied = 0
        self.events = []

    @property
    def duration(self) -> float:
        return self.times[-1]

    def seek(self, t: float) -> None:
        """Apply every record up to time t (s from the start)."""
        upto = bisect.bisect_right(self.times, t)
        if upto < self.applied:
            self._new()
        for rec in self.records[self.applied : upto]:
            self._apply(rec)
        self.applied = upto

    def _apply(self, rec: recording.Record) -> None:
        m, sup, t = rec.message, self.sup, (rec.log_ns - self.t0) / 1e9
        if rec.topic == "state":
            sup.on_state(m)
        elif rec.topic == "goal":
            sup.goal_id = m.goal_id
            sup.planning = True
        elif rec.topic == "plan":
            sup.on_plan(m)
        elif rec.topic == "status":
            sup.on_status(m)
        elif rec.topic == "reach":
            sup.on_reach(m)
        elif rec.topic == "alive":
            sup.on_alive(m.process, m.alive)
        elif rec.topic == "approved":
            verdict = "approved" if m.accepted else f"refused ({m.reason})"
            self.events.append(f"{t:7.2f} s  plan {m.plan_id} {verdict} for {m.who or '?'}")
        elif rec.topic == "abort":
            self.events.append(f"{t:7.2f} s  abort by {m.who or '?'}: {m.reason}")
        elif rec.topic == "reset":
            self.events.append(f"{t:7.2f} s  reset by {m.who or '?'}")
        elif rec.topic == "faults":
            self.events.append(f"{t:7.2f} s  fault: {m.fault}")


def replay(
    path: Path,
    host: str,
    port: int,
    stop: threading.Event,
    ready: threading.Event | None = None,
    scene_name: str | None = None,
) -> int:
    if not path.is_file():
        raise AppError(f"{path}: no such recording")
    records = list(recording.read(path))
    world = load_world(recording.scene_of(path, scene_name))
    scene, robot, candidates = world.scene, world.robot, world.candidates
    tl = Timeline(records, robot, candidates)
    server = serve(host, port, None)  # no login: a replay commands nothing and has no bus
    try:
        gui = Gui(server, scene, Body.of(robot), candidates, world.work_height, tl.sup, Refuse(), controls=False)
        g = server.gui
        with g.add_folder("Replay", order=-1):
            g.add_markdown(f"**{path.name}**: {len(records)} messages ({tl.commands} commands), {tl.duration:.1f} s")
            slider = g.add_slider("time (s)", min=0.0, max=max(tl.duration, 0.01), step=0.01, initial_value=0.0)
            play = g.add_checkbox("Play", initial_value=False)
            back, forward = g.add_button("◀ message"), g.add_button("message ▶")
            events = g.add_markdown("")
        lock = threading.Lock()

        def show(t: float) -> None:
            with lock:
                tl.seek(t)
                gui.sup = tl.sup
                gui.refresh()
                gui.draw_top_view()  # the seek's, at once: no top-view thread runs in a replay
                events.content = "\n\n".join(tl.events[-6:]) or "_no approval, abort or fault yet_"

        @back.on_click
        def _(_e) -> None:
            play.value = False
            i = max(0, bisect.bisect_left(tl.times, slider.value) - 1)
            slider.value = tl.times[i]

        @forward.on_click
        def _(_e) -> None:
            play.value = False
            i = min(len(tl.times) - 1, bisect.bisect_right(tl.times, slider.value))
            slider.value = tl.times[i]

        slider.on_update(lambda _e: None if play.value else show(slider.value))
        show(0.0)
        if ready is not None:
            ready.set()
        print(f"replay: {path} at http://{host}:{server.get_port()}", flush=True)
        last = time.monotonic()
        while not stop.wait(1.0 / PLAY_HZ):
            now = time.monotonic()
            if play.value:
                t = min(slider.value + (now - last), tl.duration)
                slider.value = t
                show(t)
                if t >= tl.duration:
                    play.value = False
            last = now
    finally:
        server.stop()
    return 0
