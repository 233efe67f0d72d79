"""plan.json, the per-waypoint table, and the paper's figures (Figs. 3-5)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from planner.model import REPO_ROOT
from planner.plan import ACTIVE_FORCE, Planner, Waypoint


def _list(x) -> list:
    return np.asarray(x, dtype=float).tolist()


def plan_document(planner: Planner, waypoints: list[Waypoint]) -> dict:
    """The plan as plan.json holds it: SI units, world frame, z up."""
    robot, scene = planner.robot, planner.scene
    try:
        urdf = str(robot.urdf.relative_to(REPO_ROOT))
    except ValueError:
        urdf = str(robot.urdf)
    rows = []
    for w in waypoints:
        ev = w.report
        rows.append(
            {
                "index": w.index,
                "status": w.status,
                "reason": w.reason,
                "solver": w.solver,
                "q": _list(ev["q"]),
                "com": _list(ev["com"]),
                "object": {"desired": _list(ev["object"]["desired"]), "actual": _list(ev["object"]["actual"])},
                "zmp": _list(ev["zmp"]),
                "fzmp": _list(ev["fzmp"]),
                "slack": w.slack,
                "hands": ev["hands"],
                "contacts": ev["contacts"],
                "tau": _list(ev["tau"]),
                "tau_support": _list(ev["tau_support"]),
                "tau_object": _list(ev["tau_object"]),
                "solve_ms": w.solve_ms,
                "iterations": w.iterations,
            }
        )
    weights = scene.weights
    return {
        "scene": scene.name,
        "urdf": urdf,
        "solver": planner.options.solver,
        "balance": planner.options.balance,
        "torque_limits": planner.options.torque_limits,
        "feasible": all(w.status == "solved" for w in waypoints),
        "joint_names": robot.joint_names,
        "effort_limit": _list(robot.effort_limit),
        "robot_mass": robot.mass,
        "object_mass": scene.object_mass,
        "gravity": _list(scene.gravity),
        "support_polygon": _list(scene.support_polygon),
        "zmp_desired": _list(scene.zmp_desired),
        "safe_radius": scene.safe_radius,
        "zmp_margin": scene.zmp_margin,
        "object_tolerance": scene.object_tolerance,
        "object_wrench": _list(scene.object_wrench),
        "weights": {
            "w1": weights.object,
            "w2": weights.motion,
            "w3": weights.slack,
            "force": weights.force,
            "balance": weights.balance,
        },
        "waypoints": rows,
    }


def table(doc: dict) -> str:
    """The per-waypoint table printed by `glovebox plan`."""
    c = np.array(doc["zmp_desired"])
    names = [k["name"] for k in doc["waypoints"][0]["contacts"]]
    head = f"{'wp':>2} {'status':<7} {'ZMP (x, y)':>16} {'|ZMP-c|':>7} {'FZMP (x, y)':>16} {'|FZMP-c|':>8} {'obj err':>7} "
    head += " ".join(f"{'γ' + str(i):>7}" for i in range(len(names))) + f" {'‖τ‖':>7} {'ms':>6}"
    lines = [head]
    for w in doc["waypoints"]:
        z, f = np.array(w["zmp"]), np.array(w["fzmp"])
        err = np.linalg.norm(np.array(w["object"]["desired"]) - np.array(w["object"]["actual"]))
        g = " ".join(f"{k['gamma']:7.2f}" for k in w["contacts"])
        lines.append(
            f"{w['index']:>2} {w['status']:<7} ({z[0]:+.3f}, {z[1]:+.3f}) {np.linalg.norm(z - c):7.4f} "
            f"({f[0]:+.3f}, {f[1]:+.3f}) {np.linalg.norm(f - c):8.4f} {err:7.4f} {g} "
            f"{np.linalg.norm(w['tau']):7.2f} {w['solve_ms']:6.1f}"
        )
        if w["reason"]:
            lines.append(f"   reason: {w['reason']}")
    lines.append("γ (N): " + ", ".join(f"γ{i} = {n}" for i, n in enumerate(names)))
    return "\n".join(lines)


def write(doc: dict, out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    (out / "plan.json").write_text(json.dumps(doc, indent=1))
    figures(doc, out)


def figures(doc: dict, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Polygon

    wps = [w for w in doc["waypoints"]]
    colors = plt.cm.coolwarm(np.linspace(0, 1, len(wps)))
    c = np.array(doc["zmp_desired"])

    # Fig. 3: configurations
    fig, ax = plt.subplots(figsize=(7, 7))
    for w, col in zip(wps, colors):
        for k in w["contacts"]:
            (a, b) = k["link_segment"]
            ax.plot([a[0], b[0]], [a[1], b[1]], color=col, lw=3, alpha=0.8)
        h = [hh["point"] for hh in w["hands"]]
        ax.plot([h[0][0], h[1][0]], [h[0][1], h[1][1]], color=col, lw=6, alpha=0.5, solid_capstyle="round")
        for k in w["contacts"]:
            if k["gamma"] > ACTIVE_FORCE:
                ax.plot(*k["env_point"][:2], "o", color=col, ms=8, mec="k")
    names = {k["name"]: k["env_point"] for k in wps[0]["contacts"]}
    ex = [p[0] for p in names.values()]
    wall_y = list(names.values())[0][1]
    ax.plot([min(ex) - 0.3, max(ex) + 0.3], [wall_y, wall_y], "k-", lw=1, alpha=0.3)
    ax.plot(ex, [wall_y] * len(ex), "ks", ms=6)
    ax.add_patch(Polygon(doc["support_polygon"], closed=True, fill=False, ec="0.3"))
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("Fig. 3: forearms and bar per step (blue→red); port edges ■, active contacts ●")
    fig.tight_layout()
    fig.savefig(out / "configurations.png", dpi=110)
    plt.close(fig)

    # Fig. 4: ZMP and FZMP
    fig, ax = plt.subplots(figsize=(6, 6))
    ax.add_patch(Polygon(doc["support_polygon"], closed=True, fill=False, ec="0.3", label="support polygon"))
    ax.add_patch(Circle(c, doc["safe_radius"], fill=False, ls="--", ec="g", label="safe circle"))
    for i, (w, col) in enumerate(zip(wps, colors)):
        ax.plot(*w["zmp"], "o", color=col, mec="k", label="ZMP" if i == 0 else None)
        ax.plot(*w["fzmp"], "x", color=col, ms=9, label="FZMP" if i == 0 else None)
    ax.set_aspect("equal")
    ax.legend(loc="lower right")
    ax.set_title("Fig. 4: ZMP (●) and FZMP (×) per step")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    fig.tight_layout()
    fig.savefig(out / "zmp.png", dpi=110)
    plt.close(fig)

    # Fig. 5: support force per arm and torque norm against the bar's distance
    dist = [np.linalg.norm(np.array(w["object"]["actual"][:2]) - c) for w in wps]
    arms = sorted({k["arm"] for k in wps[0]["contacts"]})
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    for arm in arms:
        f = [np.linalg.norm(sum(np.array(k["force"]) for k in w["contacts"] if k["arm"] == arm)) for w in wps]
        a1.plot(dist, f, "o-", label=f"{arm} arm")
    a1.set_xlabel("bar distance from the base (m)")
    a1.set_ylabel("‖f_S‖ (N)")
    a1.legend()
    a1.set_title("Fig. 5a: support force")
    a2.plot(dist, [np.linalg.norm(w["tau"]) for w in wps], "o-", color="k")
    a2.set_xlabel("bar distance from the base (m)")
    a2.set_ylabel("‖τ‖ (N·m)")
    a2.set_title("Fig. 5b: joint torque")
    fig.tight_layout()
    fig.savefig(out / "forces.png", dpi=110)
    plt.close(fig)
