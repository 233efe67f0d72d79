"""plan.json and the per-waypoint table of `glovebox plan`."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

import assets
from planner.nlp import Options
from planner.physics import ContactState, HandState
from planner.planning import Plan
from planner.report.figures import figures
from planner.world import World


def _list(x) -> list:
    return np.asarray(x, dtype=float).tolist()


def _contact(c: ContactState) -> dict:
    return {
        "name": c.name,
        "arm": c.arm,
        "link": c.link,
        "env_point": _list(c.env_point),
        "link_segment": _list(c.link_segment),
        "link_radius": c.link_radius,
        "phi": c.phi,
        "t": c.t,
        "gamma": c.gamma,
        "point": _list(c.point),
        "force": _list(c.force),
    }


def _hand(h: HandState) -> dict:
    return {"arm": h.arm, "frame": h.frame, "point": _list(h.point), "force": _list(h.force), "moment": _list(h.moment)}


def plan_document(world: World, options: Options, plan: Plan) -> dict:
    """The plan as plan.json holds it: SI units, world frame, z up."""
    robot, scene = world.robot, world.scene
    rows = []
    for w in plan.waypoints:
        ev = w.evaluation
        rows.append(
            {
                "index": w.index,
                "status": str(w.status),
                "phase": str(w.phase),
                "reason": w.reason,
                "solver": w.solver,
                "q": _list(ev.q),
                "com": _list(ev.com),
                "object": {"desired": _list(ev.object_desired), "actual": _list(ev.object)},
                "zmp": _list(ev.zmp),
                "fzmp": _list(ev.fzmp),
                "slack": w.slack,
                "hands": [_hand(h) for h in ev.hands],
                "contacts": [_contact(c) for c in ev.contacts],
                "tau": _list(ev.tau),
                "tau_support": _list(ev.tau_support),
                "tau_object": _list(ev.tau_object),
                "tau_gravity": _list(ev.tau_gravity),
                "solve_ms": w.solve_ms,
                "iterations": w.iterations,
            }
        )
    weights = scene.weights
    return {
        "scene": scene.name,
        # the SHA-256 of the question this plan answers (planner.planning.question): the same digest, the same plan
        "question": plan.question,
        "urdf": assets.shown(robot.urdf),
        "robot": assets.shown(robot.description or robot.urdf),
        "solver": options.solver,
        "balance": options.balance,
        # every waypoint's tau (and the stream's) is this law's (planner.physics.controller)
        "controller": options.controller,
        "torque_limits": options.torque_limits,
        "feasible": plan.feasible,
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
        "goal_tolerance": scene.goal_tolerance,
        "object_wrench": _list(scene.object_wrench),
        "weights": {
            "w1": weights.object,
            "w2": weights.motion,
            "w3": weights.slack,
            "force": weights.force,
            "balance": weights.balance,
        },
        # where the plan leaves the bar against its goal (the scene's path: its last desired point)
        "goal": _list(plan.goal),
        "final_error": plan.final_error,
        "reached": bool(plan.reached),
        "closest": _list(plan.closest),
        "binding": [{"rule": b.rule, "words": b.words, "gain_m": b.gain, "per": b.unit} for b in plan.binding],
        "settle": plan.settle_reason,
        "waypoints": rows,
    }


def table(doc: dict) -> str:
    """The per-waypoint table printed by `glovebox plan`."""
    c = np.array(doc["zmp_desired"])
    names = [k["name"] for k in doc["waypoints"][0]["contacts"]]
    head = f"{'wp':>2} {'phase':<6} {'status':<7} {'ZMP (x, y)':>16} {'|ZMP-c|':>7} "
    head += f"{'FZMP (x, y)':>16} {'|FZMP-c|':>8} {'obj err':>7} "
    head += " ".join(f"{'γ' + str(i):>7}" for i in range(len(names))) + f" {'‖τ‖':>7} {'ms':>6}"
    lines = [head]
    for w in doc["waypoints"]:
        z, f = np.array(w["zmp"]), np.array(w["fzmp"])
        err = np.linalg.norm(np.array(w["object"]["desired"]) - np.array(w["object"]["actual"]))
        g = " ".join(f"{k['gamma']:7.2f}" for k in w["contacts"])
        lines.append(
            f"{w['index']:>2} {w['phase']:<6} {w['status']:<7} ({z[0]:+.3f}, {z[1]:+.3f}) {np.linalg.norm(z - c):7.4f} "
            f"({f[0]:+.3f}, {f[1]:+.3f}) {np.linalg.norm(f - c):8.4f} {err:7.4f} {g} "
            f"{np.linalg.norm(w['tau']):7.2f} {w['solve_ms']:6.1f}"
        )
        if w["reason"]:
            lines.append(f"   reason: {w['reason']}")
    lines.append("γ (N): " + ", ".join(f"γ{i} = {n}" for i, n in enumerate(names)))
    return "\n".join(lines)


def write(world: World, plan: Plan, doc: dict, out: Path) -> None:
    """plan.json and the paper's three figures into out."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "plan.json").write_text(json.dumps(doc, indent=1))
    figures([w.evaluation for w in plan.waypoints], world.scene, out)
