"""End to end in a real headless Chromium against `glovebox up`.

Log in with the URL `glovebox up` prints on its first run, drag the target gizmo with
the mouse, see the preview, approve, see the execution move the FZMP overlay, abort,
and see the bridge hold. Screenshots go to $GLOVEBOX_ARTIFACTS (default out/test-artifacts/).
"""

import os
import re
import time
from pathlib import Path

import numpy as np
import pytest

from app.gui import GIZMO_SCALE, SEE_THROUGH, TOP_VIEW_TITLE
from app.palette import GREEN, RED
from app.topview import SERIES
from app.users import FIRST
from glovebox.harness import (
    FLAGS,
    REPO,
    VIEW,
    NoBrowser,
    Stack,
    drag,
    log_in,
    pixel,
    up_login,
    viser_array,
    viser_messages,
    viser_metadata,
    viser_updates,
    wait_for,
)
from glovebox.harness import chromium as find_chromium
from wire import schema

ARTIFACTS = Path(os.environ.get("GLOVEBOX_ARTIFACTS", REPO / "out" / "test-artifacts"))
#: rad (norm over the joints) the arms move before the abort: the replan must start elsewhere than the aborted plan
MOVED = 0.05


def chromium() -> str:
    """Debian's chromium; a clear failure, never a skip, without one."""
    try:
        return find_chromium()
    except NoBrowser as exc:
        pytest.fail(str(exc))


def _fzmp(text: str) -> float:
    m = re.search(r"FZMP (\d+\.\d+) m from the centre", text)
    return float(m.group(1)) if m else float("nan")


@pytest.fixture
def up(tmp_path):
    """`glovebox up` (bridge, planner, app, recorder), first run in its $GLOVEBOX_HOME, and a probe on its bus."""
    # the motions outlast a page that lags: in software WebGL on this machine, with the stack's processes
    # on both cores, the page draws 1-2 frames a second while the robot moves; its Abort has reached the
    # bus 1.8-3.7 s after the click (13 s through Playwright's own waits), and the lines shown only while
    # executing have come after a 24 s motion's end (3 s segments; a real supervisor has the E-STOP)
    stack = Stack(tmp_path, segment_time=4.0, up=())
    try:
        yield stack
    finally:
        stack.close()


def _top_view(frames, t0: float, t1: float) -> list[tuple[float, list[np.ndarray]]]:
    """(receipt, [x, y_1, …]) of each top view the page received between t0 and t1: the uPlot titled as
    the GUI's top view, its data as sent when it was made and in every update of it."""
    uuid, out = None, []
    for t, m, buffers in viser_messages(frames):
        props = m.get("props") if isinstance(m.get("props"), dict) else {}
        if str(props.get("title", "")).startswith(TOP_VIEW_TITLE):
            uuid = m["uuid"]
        updates = m.get("updates") if m.get("uuid") == uuid else None
        if uuid is not None and isinstance(updates, dict) and "data" in updates and t0 <= t <= t1:
            out.append((t, [viser_array(v, buffers) for v in updates["data"]]))
    return out


def test_drag_preview_approve_execute_abort_in_chromium(up, world):
    from playwright.sync_api import sync_playwright

    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium(), headless=True, args=FLAGS)
        page = browser.new_page(viewport=VIEW)
        frames = []  # (receipt, metadata) of every websocket frame the page receives
        keep = lambda f: isinstance(f, bytes) and frames.append((time.monotonic(), f))  # noqa: E731
        page.on("websocket", lambda ws: ws.on("framereceived", keep))
        goals = []  # every goal on the bus, as the app sent it
        up.owned.enter_context(
            up.session.declare_subscriber(up.keys.goal, lambda s: goals.append(schema.decode(schema.Goal, s.payload.to_bytes())))
        )
        try:
            _flow(page, up, world, frames, goals)
        except Exception:
            _keep_evidence(page, up, "failed", frames)
            raise
        finally:
            browser.close()


def _keep_evidence(page, stack: Stack, name: str, frames: list | None = None, clock=time.monotonic) -> None:
    """The page, the processes' logs and every status line on the bus, kept beside the screenshots:
    the stack's own files go with its tmp_path, and a failure seen once on a loaded runner needs them.
    With the page's websocket frames: when each arrived (s on `clock`, against now) and the mode heading it carried,
    so a page that shows a stale mode tells whether the app sent the new one (and the page lags) or not."""
    page.screenshot(path=ARTIFACTS / f"{name}.png")
    if frames:
        heads = [(t, re.findall(rb"## ([A-Z_ ]+)", viser_metadata(f))) for t, f in frames]
        now = clock()
        text = "".join(f"{t - now:+.2f} s {[h.decode() for h in hs]}\n" for t, hs in heads if hs)
        (ARTIFACTS / f"{name}-frames.txt").write_text(f"{len(frames)} frames; the last at {frames[-1][0] - now:+.2f} s\n{text}")
    for process, log in stack.logs.items():
        (ARTIFACTS / f"{name}-{process}.log").write_text(log.read_text())
    lines = [f"{s.stamp_ns} {s.process} {s.state}: {s.text}" for s in stack.statuses]
    lines += [f"{s.stamp_ns} state {s.mode} phase {s.phase}: {s.fault}" for s in stack.states[-50:]]
    (ARTIFACTS / f"{name}-bus.txt").write_text("\n".join(lines) + "\n")


def _released(stack: Stack, goals: list, since: int, what: str) -> schema.Plan:
    """The preview of the first goal sent on release (not a drag goal) after goals[since], once it is on the wire."""
    goal = wait_for(lambda: next((g for g in goals[since:] if not g.drag), None), 10, f"the goal of {what}")
    return wait_for(lambda: next((p for p in stack.plans if p.goal_id == goal.goal_id), None), 30, f"the preview of {what}")


def _flow(page, stack: Stack, world, frames: list, goals: list) -> None:
    """The supervisor's steps 1-9, each checked in the page and on the wire."""
    robot, scene = world.robot, world.scene
    states, plans = stack.states, stack.plans
    # 0. log in with the first supervisor's one-time URL, as `glovebox up` printed it
    log_in(page, up_login(stack.logs["up"]))
    # 1. the page loads, with both processes alive, and the supervisor's browser holds control
    page.get_by_text("planner alive · bridge alive").wait_for(timeout=30_000)
    page.get_by_text("IDLE", exact=True).wait_for(timeout=10_000)
    page.get_by_text(f"Control: {FIRST} (browser").wait_for(timeout=10_000)
    time.sleep(1.5)  # the client sends its camera, and two frames are drawn
    page.screenshot(path=ARTIFACTS / "1-loaded.png")
    before = _fzmp(page.inner_text("body"))

    # 2. drag the gizmo's plane handle 30 cm forward with the mouse, slowly (3 s): the preview follows it,
    # on the wire (a drag goal per gizmo update, previews of them before the release) and in the page
    # (the preview's end bar, where the bar will end, moves while the mouse is down)
    z, off = world.work_height, GIZMO_SCALE / 4
    start = np.array([*scene.object_start, z])
    target = start + [0.0, 0.30, 0.0]
    a, b = pixel(start + [off, off, 0.0], world), pixel(target + [off, off, 0.0], world)
    since, down, down_ns = len(goals), time.monotonic(), time.time_ns()
    drag(page, a, b, steps=60, pause=0.05)
    lifted, lifted_ns = time.monotonic(), time.time_ns()
    dragged = [g for g in goals[since:] if g.drag]
    assert len(dragged) >= 10, f"{len(dragged)} drag goals in a 3 s drag"
    during = [p for p in plans if down_ns < p.stamp_ns < lifted_ns]
    ends = [schema.unpack(p.closest, 2)[1] for p in during]
    assert len(during) >= 10 and ends[-1] - ends[0] > 0.1, ends  # ≥ 3 previews a second, moving forward with the mouse
    drawn = [v.reshape(-1, 3).mean(axis=0)[1] for v in viser_updates(frames, "/preview_end", "points", down, lifted)]
    assert len(set(drawn)) >= 5 and max(drawn) - min(drawn) > 0.1, drawn  # in the page: the end bar moved forward

    # 3. a preview is shown, for the goal where the mouse left the gizmo: it reaches it, green
    released = _released(stack, goals, since, "the dragged goal")
    page.get_by_text(re.compile(r"Plan \S+: feasible, reaches the target")).wait_for(timeout=10_000)
    goal = schema.unpack(released.goal, 2)
    assert np.linalg.norm(goal - target[:2]) < 0.03, goal
    assert released.final_error <= scene.goal_tolerance and [w.phase for w in released.waypoints][-1] == "settle"
    page.screenshot(path=ARTIFACTS / "2-preview.png")

    # 4. Approve: no confirmation for a plan that reaches its target
    approve = page.get_by_role("button", name="Approve")
    wait_for(lambda: approve.is_enabled(), 10, "Approve to be enabled")
    approve.click()

    # 5. execution, and the FZMP overlay moves forward with the bar; the plan executing is the released goal's
    page.get_by_text("EXECUTING", exact=True).wait_for(timeout=15_000)
    assert {s.plan_id for s in states if s.mode == "EXECUTING"} == {released.plan_id}
    # the plan's ZMP at the bridge's phase beside the measured one, and the base's tilt (the simulated base is
    # fixed): shown only while executing, so looked for first; a page that lags by seconds still has the motion
    page.get_by_text(re.compile(r"ZMP measured \d\.\d{3} m, planned \d\.\d{3} m from the centre")).wait_for(timeout=15_000)
    page.get_by_text("base tilt 0.0°").wait_for(timeout=15_000)
    wait_for(lambda: _fzmp(page.inner_text("body")) > before + 0.01, 15, "the FZMP to move")
    assert any(s.mode == "EXECUTING" for s in states)
    page.screenshot(path=ARTIFACTS / "3-executing.png")

    # 6. to its end: the heading says IDLE, the plan is done and its ghost gone, and the bar is at the target
    page.get_by_text("IDLE", exact=True).wait_for(timeout=90_000)
    page.get_by_text(re.compile(r"executed: the bar ended at \(.*\), \d\.\d cm from the target")).first.wait_for(timeout=5_000)
    body = page.inner_text("body")
    assert re.search(r"done: plan \S+ executed: the bar ended", body), body  # the plan is marked done...
    assert not re.search(r"Step \d+/\d+ \(", body), body  # ...and its ghost no longer steps through it
    assert states[-1].mode == "IDLE"
    ended = schema.unpack(states[-1].object, 3)[:2]
    assert np.linalg.norm(ended - goal) <= scene.goal_tolerance, ended  # measured on the wire
    page.screenshot(path=ARTIFACTS / "4-done.png")

    # 7. drag on, 20 cm further, beyond the reach: amber, the gap named, and approving it takes a confirmation
    here, beyond = target, target + [0.0, 0.20, 0.0]
    since = len(goals)
    drag(page, pixel(here + [off, off, 0.0], world), pixel(beyond + [off, off, 0.0], world))
    short = _released(stack, goals, since, "the goal beyond the reach")
    assert short.feasible and short.final_error > scene.goal_tolerance and short.binding
    page.get_by_text(re.compile(r"ends \d+\.\d cm short of the target")).first.wait_for(timeout=10_000)
    page.screenshot(path=ARTIFACTS / "5-short.png")
    wait_for(lambda: approve.is_enabled(), 10, "Approve to be enabled")
    approve.click()
    confirm = page.get_by_role("button", name=re.compile(r"Approve, \d+\.\d cm short"))
    confirm.wait_for(timeout=10_000)
    time.sleep(0.5)
    assert states[-1].mode == "IDLE"  # not before the confirmation
    confirm.click()

    # 8. Abort mid-motion: the bridge holds, latched. Clicked once the wire shows the arms MOVED rad from
    # the plan's start (so that step 9's replan starts elsewhere), not when the page shows EXECUTING:
    # a loaded runner's page lags by seconds, and its abort has come after the motion's end
    start_q = schema.unpack(short.start_q, robot.nq)
    wait_for(
        lambda: states[-1].mode == "EXECUTING" and np.linalg.norm(schema.unpack(states[-1].q, robot.nq) - start_q) > MOVED,
        10,
        f"the arms {MOVED} rad into the motion, on the wire",
    )
    # force: a real click at the button, without Playwright's wait for the button to be stable over
    # two animation frames first, which a person's click does not wait for (here a frame takes 0.5-1 s
    # in software WebGL while the stack's processes hold both cores: the click alone took 6-13 s)
    abort = page.get_by_role("button", name="Abort")
    abort.wait_for()
    on_bus: list[int] = []  # when the app's Abort reached the bus (ns, this machine's clock, as the bridge's stamps)
    stack.owned.enter_context(stack.session.declare_subscriber(stack.keys.abort, lambda _s: on_bus.append(time.time_ns())))
    k, clicked = stack.mark() - 1, time.time_ns()  # from the last state before the click: was it still moving?
    abort.click(force=True)
    held = stack.wait_mode("ABORTED", 10, since=k)
    late = (held.stamp_ns - clicked) / 1e9
    print(f"Abort click -> the app's Abort on the bus {(on_bus[0] - clicked) / 1e9:.2f} s -> the bridge ABORTED {late:.2f} s")
    page.get_by_text("ABORTED", exact=True).wait_for(timeout=10_000)
    modes = [s.mode for s in states[k:]]
    ended = modes[: modes.index("ABORTED")]
    assert "IDLE" not in ended, f"the motion ended before the abort reached the bridge ({late:.1f} s after the click)"
    assert f"aborted by {FIRST}" in states[-1].fault  # the logged-in user's name, not the browser's
    assert states[-1].phase < len(short.waypoints), states[-1].phase  # short of the path's end: [start, waypoints…]
    page.screenshot(path=ARTIFACTS / "6-aborted.png")

    # 9. Reset (confirmed), then Replan: the same goal, planned again from where the abort left the robot
    page.get_by_role("button", name="Reset…").click()
    page.get_by_role("button", name="Reset", exact=True).click()
    page.get_by_text("IDLE", exact=True).wait_for(timeout=10_000)
    held = schema.unpack(states[-1].q, robot.nq)
    n = len(plans)
    replan = page.get_by_role("button", name="Replan")
    wait_for(lambda: replan.is_enabled(), 10, "Replan to be enabled")
    replan.click()
    wait_for(lambda: len(plans) > n, 30, "the replanned preview")
    again = plans[-1]
    np.testing.assert_allclose(schema.unpack(again.goal, 2), schema.unpack(short.goal, 2))
    assert again.goal_id > short.goal_id
    np.testing.assert_allclose(schema.unpack(again.start_q, robot.nq), held, atol=5e-3)  # from the measured configuration
    assert np.linalg.norm(schema.unpack(again.start_q, robot.nq) - start_q) > MOVED  # not the aborted plan's start
    page.screenshot(path=ARTIFACTS / "7-replanned.png")


@pytest.fixture
def valkyrie(valkyrie_compiled):
    return valkyrie_compiled


#: links of Valkyrie whose visual meshes the page must receive: the arms, the hands, the body, the legs
VALKYRIE_LINKS = (
    "leftForearmLink",
    "rightForearmLink",
    "leftPalm",
    "rightPalm",
    "torso",
    "pelvis",
    "leftFoot",
    "rightKneePitchLink",
)


def test_valkyrie_in_chromium_meshes_drag_preview_approve_execute(tmp_path, valkyrie):
    """`glovebox up --scene valkyrie`: the page receives Valkyrie's meshes; a drag 5 cm forward is
    previewed as reaching its target, approved, and executed to it, measured on the wire."""
    from playwright.sync_api import sync_playwright

    world, scene = valkyrie, valkyrie.scene
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    stack = Stack(tmp_path, segment_time=0.8, up=("--scene", "valkyrie"))
    frames = []  # (receipt, time.time() s, frame) of every websocket frame the page receives: the bus's clock
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=chromium(), headless=True, args=FLAGS)
            page = browser.new_page(viewport=VIEW)
            page.on(
                "websocket",
                lambda ws: ws.on("framereceived", lambda f: isinstance(f, bytes) and frames.append((time.time(), f))),
            )
            try:
                log_in(page, up_login(stack.logs["up"]))
                page.get_by_text("planner alive · bridge alive").wait_for(timeout=60_000)
                page.get_by_text("IDLE", exact=True).wait_for(timeout=10_000)
                time.sleep(1.5)
                # Valkyrie's own meshes, under the live robot and the ghost
                sent = b"".join(viser_metadata(f) for _, f in frames)
                for link in VALKYRIE_LINKS:
                    assert b"/robot/" in sent and link.encode() in sent, link
                assert b"/ghost/" in sent and b"left_port" in sent and b"right_port" in sent
                page.screenshot(path=ARTIFACTS / "valkyrie-1-loaded.png")
                _overlay_in_view(page, world, frames, schema.unpack(stack.states[-1].zmp, 2))

                z, off = world.work_height, GIZMO_SCALE / 4
                start = np.array([*scene.object_start, z])
                target = start + [0.0, 0.05, 0.0]
                drag(page, pixel(start + [off, off, 0.0], world), pixel(target + [off, off, 0.0], world))
                wait_for(lambda: stack.plans, 60, "the planner's preview of the dragged goal")
                page.get_by_text(re.compile(r"Plan \S+: feasible, reaches the target")).wait_for(timeout=20_000)
                plan = stack.plans[-1]
                goal = schema.unpack(plan.goal, 2)
                assert np.linalg.norm(goal - target[:2]) < 0.03, goal
                assert len(plan.joint_names) == 14 and plan.final_error <= scene.goal_tolerance
                page.screenshot(path=ARTIFACTS / "valkyrie-2-preview.png")

                approve = page.get_by_role("button", name="Approve")
                wait_for(lambda: approve.is_enabled(), 10, "Approve to be enabled")
                approve.click()
                # a page drawing a frame a second in software WebGL may draw only the end of a 4 s motion (CI: the
                # app's EXECUTING reached the page's websocket for 4 s and was never drawn): the page is asked for
                # the motion or its end, and the app for the EXECUTING it sent
                page.get_by_text(re.compile(r"^EXECUTING$|executed: the bar ended at")).first.wait_for(timeout=20_000)
                page.screenshot(path=ARTIFACTS / "valkyrie-3-executing.png")
                page.get_by_text(re.compile(r"executed: the bar ended at")).first.wait_for(timeout=30_000)
                assert any(b"## EXECUTING" in viser_metadata(f) for _, f in frames), "the app sent the page no EXECUTING"
                assert stack.states[-1].mode == "IDLE", (stack.states[-1].mode, stack.states[-1].fault)
                moving = [st.stamp_ns / 1e9 for st in stack.states if st.mode == "EXECUTING"]
                _top_view_in_motion(frames, world, moving[0], moving[-1])
                ended = schema.unpack(stack.states[-1].object, 3)
                assert np.linalg.norm(ended[:2] - goal) <= scene.goal_tolerance, ended
                assert abs(ended[2] - z) <= scene.goal_tolerance, ended  # at the working height
                page.screenshot(path=ARTIFACTS / "valkyrie-4-done.png")
            except Exception:
                _keep_evidence(page, stack, "valkyrie-failed", frames, clock=time.time)
                raise
            finally:
                browser.close()
    finally:
        stack.close()
    _valkyrie_recording_reads_back(tmp_path, world, plan)


def _tinted(color, share: float = 1 / 3):
    """A test for pixels `color` colours: its own channel over the other two by `share` of its own margin at
    least. A third keeps the safe circle (GREEN) seen through the translucent robot (SEE_THROUGH of a grey) and
    under the reach map's red squares (30 %), and leaves out those squares' green (30 % GREEN) over the floor."""
    c = int(np.argmax(color))
    margin = share * (color[c] - max(v for i, v in enumerate(color) if i != c))
    return lambda rgb: rgb[..., c].astype(int) - np.delete(rgb, c, axis=-1).max(axis=-1).astype(int) > margin


def _overlay_in_view(page, world, frames, zmp: np.ndarray) -> None:
    """From the default camera, the floor overlay is not hidden: every mesh of the live robot reaches the page
    translucent (its messages), and the safe circle and the ZMP marker show green where the camera projects
    them (the screenshot), the support polygon dark along its edges."""
    from io import BytesIO

    from PIL import Image

    robot = [m for _, m, _ in viser_messages(frames) if str(m.get("name", "")).startswith("/robot/")]
    opacities = [m["props"]["opacity"] for m in robot if isinstance(m.get("props"), dict) and "opacity" in m["props"]]
    assert len(opacities) > 40 and max(opacities) == SEE_THROUGH, opacities  # the URDF's visual meshes, all see-through
    rgb = np.asarray(Image.open(BytesIO(page.screenshot())).convert("RGB"))
    scene, half = world.scene, 4  # px: the 2-px lines, and the projection's rounding

    def near(p, test) -> bool:
        u, v = (int(round(c)) for c in pixel(p, world))
        return bool(test(rgb[max(v - half, 0) : v + half + 1, max(u - half, 0) : u + half + 1]).any())

    a = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    ring = np.column_stack(
        [scene.zmp_desired[0] + scene.safe_radius * np.cos(a), scene.zmp_desired[1] + scene.safe_radius * np.sin(a)]
    )
    seen = [near([*p, 0.0], _tinted(GREEN)) for p in ring]
    # three quarters: where a foot and a reach square both lie over the circle, the two layers' tint is under the test's
    assert sum(seen) >= 12, f"the safe circle shows at {sum(seen)} of 16 points: {seen}"
    # the FZMP's marker (RED) is drawn over the ZMP's where the two are one, as at rest
    assert near([*zmp, 0.0], lambda x: _tinted(GREEN)(x) | _tinted(RED)(x)), f"the ZMP marker at {zmp} does not show"
    v = scene.support_polygon
    edges = (v + np.roll(v, -1, axis=0)) / 2
    dark = [near([*p, 0.0], lambda x: x.max(axis=-1) < 140) for p in edges]
    assert all(dark), f"the support polygon's edges show at {dark}"


def _top_view_in_motion(frames, world, t0: float, t1: float) -> None:
    """During the motion (t0 to t1, the bridge's clock, s) the page received the top view at least 5 times a
    second, each with the scene's safe circle and the ZMP inside it."""
    scene = world.scene
    views = _top_view(frames, t0, t1)
    rate = len(views) / (t1 - t0)
    print(f"top view on the wire in the motion: {len(views)} in {t1 - t0:.1f} s, {rate:.1f}/s")
    assert rate >= 5, f"{len(views)} top views in the {t1 - t0:.1f} s motion: {rate:.1f}/s"
    labels = [label for label, _, _ in SERIES]
    zmp_at, circle_at = 1 + labels.index("ZMP"), 1 + labels.index("safe circle r_s")
    for _, data in views:
        x, zmp, circle = data[0], data[zmp_at], data[circle_at]
        (i,) = np.nonzero(np.isfinite(zmp))
        assert len(i) == 1, i
        far = np.linalg.norm([x[i[0]], zmp[i[0]]] - scene.zmp_desired)
        assert far <= scene.safe_radius, f"the top view's ZMP {far:.4f} m from the centre, r_s {scene.safe_radius}"
        ok = np.isfinite(circle)
        r = np.hypot(x[ok] - scene.zmp_desired[0], circle[ok] - scene.zmp_desired[1])
        np.testing.assert_allclose(r, scene.safe_radius, atol=1e-9)


def _valkyrie_recording_reads_back(tmp_path, world, plan) -> None:
    """The session's recording, as `glovebox report` and `glovebox replay` read it: Valkyrie's 14 joints."""
    import json
    import threading

    from app.replay import Timeline, replay
    from glovebox.harness import free_port
    from records import recording
    from records.summary import report

    (path,) = (tmp_path / "recordings").glob("*.mcap")
    assert recording.scene_of(path, None).robot.name == "valkyrie.toml"  # the scene attached to the recording
    text = report(path, tmp_path / "report")
    assert f"Motion of plan {plan.plan_id}" in text
    summary = json.loads((tmp_path / "report" / "summary.json").read_text())
    assert summary["ended_in"] == "IDLE" and summary["zmp_margin_min_m"] >= 0
    for name in ("configurations.png", "zmp.png", "forces.png"):
        assert (tmp_path / "report" / name).stat().st_size > 10_000
    records = list(recording.read(path))
    tl = Timeline(records, world.robot, world.candidates)
    last = [r for r in tl.records if r.topic == "state"][-1]
    tl.seek(tl.duration)
    np.testing.assert_array_equal(tl.sup.live.q, schema.unpack(last.message.q, 14))
    # the replay's GUI, Valkyrie's meshes and all, comes up and stops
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
    stop.set()
    t.join(10)
    assert errors == []
