"""GUI benchmark, in a real headless Chromium against `glovebox up`.

    python -m benchmarks.gui [--drags 10]

- Release → preview: from the browser's own pointerup on the target gizmo to the
  preview's text appearing in the page, both on the browser's clock. The target
  alternates between the paper path's end and 1 cm beside it, so each drag plans
  the paper's 9 waypoints from the start. Side by side: the planner with `--solver
  sqp` (ours) and `--solver ipopt`, and ours in a page at half resolution
  (`?fixedDpr=0.5`, viser's option for a browser without a GPU).
- On Valkyrie (`--scene valkyrie`), beside the paper scene in the same run: the same
  figures with its visual meshes in the page, each drag 15 cm forward, leaning (FORWARD).
- While dragging: one slow drag (3 s) to the first target, the previews on the wire and the end
  bar's distinct places drawn in the page (decoded from its websocket frames), per second.
- State → browser: while a plan executes, how many of the app's batches with the
  live status arrive a second (the bridge publishes state at 100 Hz; the app draws
  at 25 Hz), and how many times a second the status text changes in the page; the
  same for the top view (its updates on the wire, and new data drawn in the page, by
  viser's uPlot testpoint), counted over the bridge's motion as the bus sees it.
- Draw only what moved: Valkyrie again with `--draw-every-pose` (every link's pose at
  every state, as viser's update_cfg sends it), the before, in the same run.
"""

from __future__ import annotations

import argparse
import re
import tempfile
import time
from pathlib import Path

import numpy as np

from app.gui import GIZMO_SCALE, TOP_VIEW_TITLE
from benchmarks.markdown import write_section
from glovebox.harness import (
    FLAGS,
    VIEW,
    Stack,
    chromium,
    drag,
    goto,
    log_in,
    pixel,
    up_login,
    viser_metadata,
    viser_updates,
    wait_for,
)
from planner.world import load_world
from planner_service.config import PlannerConfig

WATCH = """(title) => {
  window.__release = []; window.__seen = []; window.__live = []; window.__frames = 0; window.__tops = 0;
  // the top view's uPlot (viser's testpoints, by its title): a new data array drawn, counted once a frame
  let lastTop = null;
  const top = () => {
    const plots = (window.__viserTestpoints && window.__viserTestpoints.uplots) || {};
    for (const k in plots) {
      const c = plots[k].chart, t = c.root.querySelector('.u-title');
      if (t && t.textContent === title && c.data !== lastTop) { lastTop = c.data; window.__tops++; }
    }
  };
  const frame = () => { window.__frames++; top(); requestAnimationFrame(frame); }; requestAnimationFrame(frame);
  document.addEventListener('pointerup', () => window.__release.push(Date.now()), true);
  let last = '', lastLive = '';
  new MutationObserver(() => {
    const text = document.body.innerText;
    const m = text.match(/Plan (\\S+): (feasible|NOT feasible)/);
    if (m && m[1] !== last) { last = m[1]; window.__seen.push(Date.now()); }
    const z = text.match(/bridge state \\d+ ms old/);
    if (z && z[0] !== lastLive) { lastLive = z[0]; window.__live.push(Date.now()); }
  }).observe(document.body, {subtree: true, childList: true, characterData: true});
}"""


#: s of the motion over which the page's updates are counted (less if the motion ends sooner)
COUNT_S = 3.0
#: the slow drag over which the previews that follow the mouse are counted: steps, and s between them
#: (3 s in all, the mouse moving to the first target as a supervisor drags)
SLOW_DRAG = (60, 0.05)
#: where the drags go, from the bar's start (m): the paper's path end; on Valkyrie 15 cm forward,
#: which it reaches leaning on both rims (~250 N each), so each preview plans the lean and the
#: execution whose live rates are measured carries it
FORWARD = {"paper": None, "valkyrie": np.array([0.0, 0.15])}


def top_view_updates(meta: bytes, uuid: list[str]) -> int:
    """How many updates of the top view's data one batch carries; `uuid` is [the top view's], found in the
    batch that makes it (by its title)."""
    import msgspec

    if not uuid and TOP_VIEW_TITLE.encode() not in meta:
        return 0
    n = 0
    for m in msgspec.msgpack.decode(meta).get("messages", []):
        props = m.get("props") if isinstance(m.get("props"), dict) else {}
        if props.get("title") == TOP_VIEW_TITLE:
            uuid[:] = [m["uuid"]]
        if uuid and m.get("uuid") == uuid[0] and isinstance(m.get("updates"), dict) and "data" in m["updates"]:
            n += 1
    return n


def run(solver: str, drags: int, tmp: Path, query: str = "", scene_name: str = "paper", every_pose: bool = False) -> dict:
    from playwright.sync_api import sync_playwright

    world = load_world(scene_name)
    scene, z, off = world.scene, world.work_height, GIZMO_SCALE / 4
    run_dir = tmp / f"{scene_name}-{solver}-{time.monotonic_ns()}"  # a first run of `glovebox up`: its own $GLOVEBOX_HOME
    run_dir.mkdir()
    # the product's segment time and watchdog; the stack's mTLS bus, as `glovebox up` runs it
    stack = Stack(
        run_dir,
        segment_time=PlannerConfig().segment_s,
        watchdog_ms=None,
        ride_through_ms=None,
        up=("--solver", solver, "--scene", scene_name, *(["--draw-every-pose"] if every_pose else [])),
    )
    port = stack.gui_port
    parts = []
    stamps = {"goal": [], "plan": []}
    try:
        for name in stamps:
            stack.owned.enter_context(
                stack.session.declare_subscriber(
                    getattr(stack.keys, name), lambda _s, name=name: stamps[name].append(time.time() * 1e3)
                )
            )
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=chromium(), headless=True, args=FLAGS)
            page = browser.new_page(viewport=VIEW)
            frames = []  # arrivals of the app's batches that carry the live status (one per refresh)
            tops, top_uuid = [], []  # arrivals of the top view's updates
            raw = []  # (arrival, frame) while the slow drag is counted, to decode the end bar's updates
            counting: list[bool] = []  # [True] while it is

            def on_frame(payload) -> None:
                if not isinstance(payload, bytes):
                    return
                if counting:
                    raw.append((time.monotonic(), payload))
                meta = viser_metadata(payload)
                if b"bridge state" in meta:
                    frames.append(time.monotonic())
                tops.extend([time.monotonic()] * top_view_updates(meta, top_uuid))

            page.on("websocket", lambda ws: ws.on("framereceived", on_frame))
            log_in(page, up_login(stack.logs["up"]))  # the first supervisor's URL; its cookie, then the page asked for
            if query:
                wait_for(lambda: goto(page, f"http://127.0.0.1:{port}/{query}"), 60, "the GUI")
            page.get_by_text("planner alive · bridge alive").wait_for(timeout=60_000)
            time.sleep(1.5)
            page.evaluate(WATCH, TOP_VIEW_TITLE)
            forward = scene.path_displacement if FORWARD[scene_name] is None else FORWARD[scene_name]
            end = np.array([*(scene.object_start + forward), z])
            targets = [end + [0.01 * (k % 2), 0.0, 0.0] for k in range(drags + 1)]
            here = np.array([*scene.object_start, z])
            # a slow drag to the first target: the previews that follow the mouse, on the wire and drawn
            # (the end bar's distinct places in the page), per second of the drag
            counting = [True]
            plans_before, goals_before, down = len(stamps["plan"]), len(stamps["goal"]), time.monotonic()
            down_ms = time.time() * 1e3
            drag(page, pixel(here + [off, off, 0], world), pixel(targets[0] + [off, off, 0], world), *SLOW_DRAG)
            lifted, lifted_ms = time.monotonic(), time.time() * 1e3
            counting.clear()
            drag_s = lifted - down
            wire_previews = sum(down_ms <= t <= lifted_ms for t in stamps["plan"][plans_before:]) / drag_s
            # the page's input rate bounds the rest: a mouse move waits for a page that is drawing a frame
            drag_goals = sum(down_ms <= t <= lifted_ms for t in stamps["goal"][goals_before:]) / drag_s
            ends = {v.tobytes() for v in viser_updates(raw, "/preview_end", "points", down, lifted)}
            drawn_previews = len(ends) / drag_s
            raw.clear()
            wait_for(lambda: page.evaluate("window.__seen.length") > 0, 30, "the slow drag's preview")
            time.sleep(0.5)
            page.evaluate("window.__seen = []; window.__release = []")
            here = targets[0]
            latency = []
            for k, target in enumerate(targets[1 : drags + 1]):
                drag(page, pixel(here + [off, off, 0], world), pixel(target + [off, off, 0], world))
                wait_for(lambda k=k: page.evaluate("window.__seen.length") > k, 30, f"preview {k}")
                release, seen = page.evaluate("[window.__release.at(-1), window.__seen.at(-1)]")
                latency.append(seen - release)
                parts.append((stamps["goal"][-1] - release, stamps["plan"][-1] - stamps["goal"][-1], seen - stamps["plan"][-1]))
                here = target
                time.sleep(0.3)
            # execute the last preview and count the live updates the page shows
            page.get_by_role("button", name="Approve").click()
            # the paper path's end is beyond the reach: approving a plan that ends short takes its confirmation
            confirm = page.get_by_role("button", name=re.compile(r"Approve, \d+\.\d cm short"))
            # counted over the bridge's motion, on the bus: a page that lags shows EXECUTING late, or after the end
            wait_for(lambda: confirm.is_visible() or stack.state.mode == "EXECUTING", 10, "the confirmation, or the motion")
            if confirm.is_visible():
                confirm.click()
            wait_for(lambda: stack.state.mode == "EXECUTING", 10, "the bridge to execute")
            (n0, f0, p0), t0 = page.evaluate("[window.__live.length, window.__frames, window.__tops]"), time.monotonic()
            s0 = stack.state
            while time.monotonic() - t0 < COUNT_S and stack.state.mode == "EXECUTING":
                time.sleep(0.01)
            n1, f1, p1 = page.evaluate("[window.__live.length, window.__frames, window.__tops]")
            t1 = time.monotonic()
            s1 = stack.state  # the rates are of a moving robot only if the bridge executed throughout
            motion = f"{s0.mode} {s0.phase:.2f} → {s1.mode} {s1.phase:.2f}" + (f" ({s1.fault})" if s1.fault else "")
            refused = {k: v - s0.refusals.get(k, 0) for k, v in s1.refusals.items() if v > s0.refusals.get(k, 0)}
            motion += f", commands refused: {refused}" if refused else ""
            live, fps = (n1 - n0) / (t1 - t0), (f1 - f0) / (t1 - t0)
            ws_hz = sum(t0 <= t <= t1 for t in frames) / (t1 - t0)
            top_hz = sum(t0 <= t <= t1 for t in tops) / (t1 - t0)
            top_page_hz = (p1 - p0) / (t1 - t0)
            browser.close()
    finally:
        stack.close()
    return {
        "solver": solver,
        "query": query,
        "scene": scene_name,
        "latency": np.array(latency),
        "live_hz": live,
        "ws_hz": ws_hz,
        "top_hz": top_hz,
        "top_page_hz": top_page_hz,
        "every_pose": every_pose,
        "fps": fps,
        "motion": motion,
        "drag_wire_hz": wire_previews,
        "drag_goals_hz": drag_goals,
        "drag_s": drag_s,
        "drag_drawn_hz": drawn_previews,
        "parts": np.median(np.array(parts), axis=0),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--drags", type=int, default=10)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        # the alternative for a browser without a GPU: viser's own URL option, drawing at half resolution
        # Valkyrie twice: links sent only where they moved (the product), and every link at every state (before)
        runs = (
            ("sqp", "", "paper", False),
            ("sqp", "?fixedDpr=0.5", "paper", False),
            ("ipopt", "", "paper", False),
            ("sqp", "", "valkyrie", False),
            ("sqp", "", "valkyrie", True),
        )
        rows = [run(solver, args.drags, Path(d), query, scene, every) for solver, query, scene, every in runs]
    lines = [
        f"`python -m benchmarks.gui --drags {args.drags}`, {time.strftime('%Y-%m-%d')}. Headless Chromium (software WebGL),",
        "`glovebox up` with the paper scene (each drag plans the paper's 9 waypoints from the start), and with",
        "Valkyrie's (`--scene valkyrie`: its visual meshes in the page; each drag plans 15 cm forward from the start,",
        "leaning on the rims).",
        "",
        "| scene | planner | page | release → preview shown, median (ms) | p95 | max | of which: release → goal | goal → plan "
        "| plan → shown "
        "| live status batches on the wire (1/s) | top views on the wire (1/s) | status text updates in the page (1/s) "
        "| top views drawn in the page (1/s) "
        "| browser frames (1/s) | the bridge over the count (mode, phase) "
        "| while dragging: goals sent / previews on the wire / drawn in the page (1/s), over (s) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        v = r["latency"]
        a, b, c = r["parts"]
        page = f"`{r['query']}`" if r["query"] else "default"
        page += ", `--draw-every-pose` (before)" if r["every_pose"] else ""
        cells = [
            r["scene"],
            f"`--solver {r['solver']}`",
            page,
            *(f"{x:.0f}" for x in (np.median(v), np.percentile(v, 95), v.max(), a, b, c)),
        ]
        rates = [
            f"{r['ws_hz']:.1f}",
            f"{r['top_hz']:.1f}",
            f"{r['live_hz']:.1f}",
            f"{r['top_page_hz']:.1f}",
            f"{r['fps']:.1f}",
            r["motion"],
            f"{r['drag_goals_hz']:.1f} / {r['drag_wire_hz']:.1f} / {r['drag_drawn_hz']:.1f}, over {r['drag_s']:.1f}",
        ]
        lines.append("| " + " | ".join([*cells, *rates]) + " |")
    ours, half, ipopt, valkyrie, before = rows
    sqp = np.median(ours["latency"])
    v_sqp = np.median(valkyrie["latency"])
    lines += [
        "",
        f"Median ratio ipopt/sqp: {np.median(ipopt['latency']) / sqp:.1f}x. Target: release → preview <= 100 ms: "
        + ("met" if sqp <= 100 else f"**not met** ({sqp:.0f} ms)")
        + f"; state → browser >= 20 Hz: {'met' if ours['ws_hz'] >= 20 else '**not met**'} on the wire "
        + f"({ours['ws_hz']:.0f}/s), {'met' if ours['live_hz'] >= 20 else '**not met**'} on screen "
        + f"({ours['live_hz']:.1f}/s: the page draws {ours['fps']:.0f} frames/s with software WebGL; "
        + f"{half['live_hz']:.1f}/s at half resolution, {half['live_hz'] / ours['live_hz']:.1f}x).",
        f"Valkyrie beside the paper scene: release → preview {v_sqp:.0f} ms against {sqp:.0f} ms "
        + f"({v_sqp / sqp:.1f}x); browser frames {valkyrie['fps']:.1f}/s against {ours['fps']:.1f}/s "
        + f"({valkyrie['fps'] / ours['fps']:.2f}x); status text {valkyrie['live_hz']:.1f}/s against {ours['live_hz']:.1f}/s.",
        "Valkyrie, links sent only where they moved / every link at every state (before): status text in the page "
        + f"{valkyrie['live_hz']:.1f} / {before['live_hz']:.1f}/s ({valkyrie['live_hz'] / max(before['live_hz'], 1e-9):.2f}x), "
        + f"browser frames {valkyrie['fps']:.1f} / {before['fps']:.1f}/s, top views on the wire {valkyrie['top_hz']:.1f} / "
        + f"{before['top_hz']:.1f}/s; target status and top view >= 5/s in the page: "
        + ("met" if min(valkyrie["live_hz"], valkyrie["top_page_hz"]) >= 5 else "**not met**")
        + f" (top views drawn {valkyrie['top_page_hz']:.1f} / {before['top_page_hz']:.1f}/s)"
        + f"; release -> preview shown {v_sqp:.0f} / {np.median(before['latency']):.0f} ms.",
        f"Previews while dragging ({SLOW_DRAG[0]} mouse steps, {SLOW_DRAG[1] * 1e3:.0f} ms apart: a mouse move waits for the "
        "page, so the drag lasts as long as its frames let it), drawn in the page: "
        f"paper {ours['drag_drawn_hz']:.1f}/s (target >= 10: {'met' if ours['drag_drawn_hz'] >= 10 else '**not met**'}), "
        f"Valkyrie {valkyrie['drag_drawn_hz']:.1f}/s "
        f"(target >= 3: {'met' if valkyrie['drag_drawn_hz'] >= 3 else '**not met**'}); "
        f"on the wire {ours['drag_wire_hz']:.1f} and {valkyrie['drag_wire_hz']:.1f}/s. Release -> preview targets "
        f"<= 80 / 150 ms: {'met' if sqp <= 80 else '**not met**'} / {'met' if v_sqp <= 150 else '**not met**'}.",
    ]
    text = "\n".join(lines)
    print(text)
    write_section("GUI (`python -m benchmarks.gui`)", text)


if __name__ == "__main__":
    main()
