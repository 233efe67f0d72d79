"""The paper's figures (Figs. 3-5), from evaluated configurations.

`glovebox plan` draws them from the planned waypoints, `glovebox report` from the
measured states of an executed motion: the same drawing for both.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Polygon

from planner.physics import ACTIVE_FORCE, Evaluation
from planner.scene import Scene

FILES = ("configurations.png", "zmp.png", "forces.png")


def figures(steps: Sequence[Evaluation], scene: Scene, out: Path) -> None:
    """Write configurations.png (Fig. 3), zmp.png (Fig. 4) and forces.png (Fig. 5) into out.

    Drawn on `Figure` directly, not pyplot: no GUI backend, no global figure state.
    """
    colors = matplotlib.colormaps["coolwarm"](np.linspace(0, 1, len(steps)))
    c = scene.zmp_desired
    polygon = scene.support_polygon

    # Fig. 3: configurations
    fig = Figure(figsize=(7, 7))
    ax = fig.subplots()
    for ev, col in zip(steps, colors):
        for k in ev.contacts:
            a, b = k.link_segment
            ax.plot([a[0], b[0]], [a[1], b[1]], color=col, lw=3, alpha=0.8)
        h = [hand.point for hand in ev.hands]
        ax.plot([h[0][0], h[1][0]], [h[0][1], h[1][1]], color=col, lw=6, alpha=0.5, solid_capstyle="round")
        for k in ev.contacts:
            if k.gamma > ACTIVE_FORCE:
                ax.plot(*k.env_point[:2], "o", color=col, ms=8, mec="k")
    ax.plot(scene.wall_x, [scene.wall_y] * 2, "k-", lw=1, alpha=0.3)
    for port in scene.ports.values():  # seen from above, a port is its diameter in the wall
        ends = port.edges().values()
        ax.plot(list(ends), [scene.wall_y] * 2, "s-", color="0.2", lw=3 if port.round else 0, ms=6)
    ax.add_patch(Polygon(polygon, closed=True, fill=False, ec="0.3"))
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("Fig. 3: forearms and bar per step (blue→red); port edges ■, active contacts ●")
    fig.tight_layout()
    fig.savefig(out / "configurations.png", dpi=110)

    # Fig. 4: ZMP and FZMP
    fig = Figure(figsize=(6, 6))
    ax = fig.subplots()
    ax.add_patch(Polygon(polygon, closed=True, fill=False, ec="0.3", label="support polygon"))
    ax.add_patch(Circle(c, scene.safe_radius, fill=False, ls="--", ec="g", label="safe circle"))
    for i, (ev, col) in enumerate(zip(steps, colors)):
        ax.plot(*ev.zmp, "o", color=col, mec="k", label="ZMP" if i == 0 else None)
        ax.plot(*ev.fzmp, "x", color=col, ms=9, label="FZMP" if i == 0 else None)
    ax.set_aspect("equal")
    ax.legend(loc="lower right")
    ax.set_title("Fig. 4: ZMP (●) and FZMP (×) per step")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    fig.tight_layout()
    fig.savefig(out / "zmp.png", dpi=110)

    # Fig. 5: support force per arm and torque norm against the bar's distance
    dist = [np.linalg.norm(ev.object[:2] - c) for ev in steps]
    arms = sorted({k.arm for k in steps[0].contacts})
    fig = Figure(figsize=(10, 4))
    (a1, a2) = fig.subplots(1, 2)
    for arm in arms:
        f = [np.linalg.norm(sum(k.force for k in ev.contacts if k.arm == arm)) for ev in steps]
        a1.plot(dist, f, "o-", label=f"{arm} arm")
    a1.set_xlabel("bar distance from the base (m)")
    a1.set_ylabel("‖f_S‖ (N)")
    a1.legend()
    a1.set_title("Fig. 5a: support force")
    a2.plot(dist, [np.linalg.norm(ev.tau) for ev in steps], "o-", color="k")
    a2.set_xlabel("bar distance from the base (m)")
    a2.set_ylabel("‖τ‖ (N·m)")
    a2.set_title("Fig. 5b: joint torque")
    fig.tight_layout()
    fig.savefig(out / "forces.png", dpi=110)
