"""The top view's cost per state, in the app's process, beside the three live plots it joins.

    python -m benchmarks.topview [--states 2000]

Each scene's GUI on a viser server with no browser, fed the bridge's states one by one:
per state, the time to build and send the top view (`Gui.draw_top_view`: the Balance, its
aligned data, the message queued) and its bytes as viser sends them (the binary
buffers: float64, one x and one y per series), against the same for the three live
plots (`Gui._plots`, holding every state fed).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import viser

from app.gui import Body, Gui
from app.supervisor import Supervisor
from benchmarks.markdown import write_section
from planner.world import load_world
from wire import schema


class _Nothing:
    def send_goal(self, goal) -> None: ...
    def approve(self, plan_id, digest, who):
        return False, "benchmark"

    def abort(self, who, reason) -> None: ...
    def reset(self, who) -> None: ...
    def record(self, text) -> None: ...


def _state(seq: int, n: int, k: int, zmp) -> schema.State:
    z = schema.pack
    return schema.State(
        seq=seq, stamp_ns=time.time_ns(), mode="EXECUTING", mode_since_ns=0, plan_id="", q=z(np.zeros(n)),
        tau=z(np.ones(n)), contact_forces=z(np.zeros((k, 3))), contact_points=z(np.zeros((k, 3))), gamma=z(np.zeros(k)),
        zmp=z(zmp), fzmp=z(2 * np.asarray(zmp)), zmp_distance=float(np.linalg.norm(zmp)), object=z(np.zeros(3)),
        hands=z(np.zeros((2, 3))), phase=0.0, fault="", clamped=[], accepted=0, rejected=0, last_reject="", tilt=0.0,
        riding=False, ridden_ms=0.0,
    )  # fmt: skip


def run(scene_name: str, states: int) -> dict:
    w = load_world(scene_name)
    r = w.robot
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        sup = Supervisor(r.joint_names, [c.arm for c in w.candidates], r.effort_limit, plot_period=0.0)
        g = Gui(server, w.scene, Body.of(r), w.candidates, w.work_height, sup, _Nothing())
        n, k = len(r.joint_names), len(w.candidates)
        top, plots = [], []
        for i in range(states):
            a = 2 * np.pi * i / 200
            sup.on_state(_state(i, n, k, 0.5 * w.scene.safe_radius * np.array([np.cos(a), np.sin(a)])))
            g._live(sup.live)  # the trails, as a refresh grows them
            t = time.perf_counter()
            g.draw_top_view()
            top.append(time.perf_counter() - t)
            t = time.perf_counter()
            g._plots()
            plots.append(time.perf_counter() - t)
        top_bytes = sum(a.nbytes for a in g.top_view.data)
        plot_bytes = sum(a.nbytes for p in (g.plot_force, g.plot_tau, g.plot_zmp) for a in p.data)
    finally:
        server.stop()
    return {
        "scene": scene_name,
        "top_ms": 1e3 * np.median(top),
        "top_p95": 1e3 * np.percentile(top, 95),
        "plots_ms": 1e3 * np.median(plots),
        "top_bytes": top_bytes,
        "plot_bytes": plot_bytes,
        "points": len(g.top_view.data[0]),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--states", type=int, default=2000)
    args = ap.parse_args()
    rows = [run(s, args.states) for s in ("paper", "valkyrie")]
    lines = [
        f"`python -m benchmarks.topview --states {args.states}`, {time.strftime('%Y-%m-%d')}. The app's process, no browser;",
        "per state; the trails full (40 points each) after the first 40, the live plots holding every state fed",
        f"(up to {args.states}; the app keeps 600, 30 s at 20 a second).",
        "",
        "| scene | top view per state, median (ms) | p95 | top view bytes per update | x points | the three live plots per "
        "update, median (ms) | their bytes per update |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['scene']} | {r['top_ms']:.3f} | {r['top_p95']:.3f} | {r['top_bytes']} | {r['points']} | "
            f"{r['plots_ms']:.3f} | {r['plot_bytes']} |"
        )
    v = rows[1]
    lines += [
        "",
        f"At the top view's 10 updates a second (TOP_VIEW_PERIOD_S) on Valkyrie: {10 * v['top_ms']:.1f} ms of the app's "
        f"second and {10 * v['top_bytes'] / 1e3:.0f} kB/s to each browser; the live plots, 5 a second: "
        f"{5 * v['plot_bytes'] / 1e3:.0f} kB/s (top view / plots per update: {v['top_bytes'] / v['plot_bytes']:.2f}x in bytes).",
    ]
    text = "\n".join(lines)
    print(text)
    write_section("Top view (`python -m benchmarks.topview`)", text)


if __name__ == "__main__":
    main()
