"""Planning a path: one contact-implicit NLP per waypoint, each result checked.

A waypoint's solution is evaluated again with Pinocchio's own kinematics (not the
casadi expressions the solver saw) and every constraint is checked there. Any
failure marks the waypoint "failed" with its reasons, and the next waypoint starts
from the last solved one: a failed result is never used as a motion.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from planner import statics
from planner.controller import ACTIVE_FORCE, eq10, hand_points, supports
from planner.errors import PlanningError
from planner.grasp import initial_configuration
from planner.model import Robot
from planner.nlp import ContactNLP, Options, candidates_for
from planner.scene import Scene

#: allowed violation of an equality or inequality, in its own unit (m, N·m)
TOL = 1e-6
#: complementarity allowed at each candidate, γ·φ (N·m)
COMPLEMENTARITY_TOL = 1e-4


@dataclass
class Waypoint:
    index: int
    status: str
    reason: str
    q: np.ndarray
    desired: np.ndarray
    gamma: np.ndarray
    slack: float
    solve_ms: float
    iterations: int
    solver: str
    report: dict = field(default_factory=dict)


def evaluate(robot: Robot, scene: Scene, candidates, q: np.ndarray, gamma: np.ndarray, desired: np.ndarray) -> dict:
    """Everything about one configuration and support-force vector, from Pinocchio."""
    model = robot.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    pin.computeJointJacobians(model, data, q)
    points = hand_points(robot, scene, data)
    z = float(points[0][2])
    center = (points[0] + points[1]) / 2
    h_c = statics.hand_wrenches(points, center, scene.object_wrench)
    on_robot = [(p, -w[:3], -w[3:]) for p, w in zip(points, h_c)]
    com = robot.com(data, q)
    sup = supports(robot, data, candidates, gamma)
    tau, tau_s, tau_h, N_S = eq10(robot, scene, data, sup, gamma, h_c)
    rows = []
    for c, s, g in zip(candidates, sup, gamma):
        a, b = s.geometry.segment
        rows.append(
            {
                "name": c.name,
                "arm": c.arm,
                "link": c.link,
                "env_point": c.env_point.tolist(),
                "link_segment": [a.tolist(), b.tolist()],
                "link_radius": c.radius,
                "phi": float(s.geometry.phi),
                "t": float(s.geometry.t),
                "gamma": float(g),
                "point": s.geometry.surface_point(c.side, c.radius).tolist(),
                "force": s.force.tolist(),
            }
        )
    on_links = [(s.geometry.axis_point, s.force, np.zeros(3)) for s in sup]
    zmp = statics.zmp(com, robot.mass, scene.gravity, on_robot + on_links)
    fzmp = statics.zmp(com, robot.mass, scene.gravity, on_robot)
    return {
        "q": q,
        "com": com,
        "object": {"desired": np.array([*desired, z]), "actual": center},
        "zmp": zmp,
        "fzmp": fzmp,
        "hands": [
            {"arm": arm.name, "frame": arm.palm, "point": p.tolist(), "force": w[:3].tolist(), "moment": w[3:].tolist()}
            for arm, p, w in zip(scene.arms, points, h_c)
        ],
        "contacts": rows,
        "tau": tau,
        "tau_support": tau_s,
        "tau_object": tau_h,
        "nullspace": N_S,
        "palm_y": [float(p[1]) for p in points],
    }


def violations(robot: Robot, scene: Scene, ev: dict, gamma: np.ndarray) -> list[str]:
    """Every constraint the evaluated waypoint breaks, in words."""
    out = []
    q = ev["q"]
    if not np.all(np.isfinite(q)) or not np.all(np.isfinite(gamma)):
        return ["the solver returned non-finite values"]
    for j, name in enumerate(robot.joint_names):
        if q[j] < robot.q_min[j] - 1e-9 or q[j] > robot.q_max[j] + 1e-9:
            out.append(f"joint {name} at {q[j]:.4f} rad is outside [{robot.q_min[j]}, {robot.q_max[j]}]")
        if abs(ev["tau"][j]) > robot.effort_limit[j] + TOL:
            out.append(f"torque of {name} {ev['tau'][j]:.2f} N·m exceeds its limit {robot.effort_limit[j]}")
    hands = [np.array(h["point"]) for h in ev["hands"]]
    grasp = abs(np.linalg.norm(hands[1][:2] - hands[0][:2]) - scene.object_length)
    if grasp > TOL:
        out.append(f"the hands are {grasp:.2e} m off the bar's length: the grasp is lost")
    for c in ev["contacts"]:
        if c["phi"] < -TOL:
            out.append(f"{c['name']}: the link penetrates the edge by {-c['phi']:.2e} m")
        if c["gamma"] < -TOL:
            out.append(f"{c['name']}: the support pulls ({c['gamma']:.2e} N)")
        if c["gamma"] * max(c["phi"], 0.0) > COMPLEMENTARITY_TOL:
            out.append(f"{c['name']}: force {c['gamma']:.2f} N at a distance {c['phi']:.2e} m (γ·φ > {COMPLEMENTARITY_TOL})")
        if c["gamma"] > ACTIVE_FORCE and not (-TOL <= c["t"] <= 1 + TOL):
            out.append(f"{c['name']}: the contact point is off the link")
    margin = np.linalg.norm(ev["zmp"] - scene.zmp_desired)
    if margin > scene.safe_radius + TOL:
        out.append(f"ZMP {margin:.4f} m from the centre, outside the safe circle r_s = {scene.safe_radius}")
    err = np.linalg.norm(ev["object"]["desired"][:2] - ev["object"]["actual"][:2])
    if err > scene.object_tolerance + TOL:
        out.append(f"object {err:.4f} m from its target, beyond r_o = {scene.object_tolerance}")
    return out


class Planner:
    """Plans waypoints of one scene; holds the NLPs so they are built once."""

    def __init__(self, robot: Robot, scene: Scene, options: Options = Options(), q_start: np.ndarray | None = None):
        self.robot, self.scene, self.options = robot, scene, options
        self.q_start = initial_configuration(robot, scene) if q_start is None else np.asarray(q_start, float)
        self.candidates = candidates_for(robot, scene, self.q_start)
        self.nlp = ContactNLP(robot, scene, self.candidates, options)
        self._fallback = None

    def fallback(self) -> ContactNLP:
        if self._fallback is None:
            opts = Options(solver="ipopt", balance=self.options.balance, torque_limits=self.options.torque_limits)
            self._fallback = ContactNLP(self.robot, self.scene, self.candidates, opts)
        return self._fallback

    def solve_waypoint(self, index: int, theta: np.ndarray, desired: np.ndarray, warm: dict | None):
        """Solve, check, and fall back to IPOPT when the first solver's answer does not hold."""
        if not np.all(np.isfinite(desired)) or desired.shape != (2,):
            raise PlanningError(f"waypoint {index}: the target must be two finite numbers (x, y), got {desired!r}")
        attempts = [(self.options.solver, self.nlp)]
        if self.options.solver == "sqp":
            attempts.append(("ipopt", self.fallback()))
        total_ms, iters, reasons = 0.0, 0, []
        for name, problem in attempts:
            res = problem.solve(theta, desired, warm if name == self.options.solver else None)
            total_ms += res["seconds"] * 1e3
            iters += res["iterations"]
            q, gamma, slack = problem.split(res["x"], theta)
            ev = evaluate(self.robot, self.scene, self.candidates, q, gamma, desired)
            broken = violations(self.robot, self.scene, ev, gamma)
            if res["success"] and not broken:
                return Waypoint(index, "solved", "", q, desired, gamma, slack, total_ms, iters, name, ev), res
            why = broken if res["success"] else [f"{name} did not converge ({res['status']})", *broken]
            reasons.append(f"{name}: " + "; ".join(why))
        return Waypoint(index, "failed", " | ".join(reasons), q, desired, gamma, slack, total_ms, iters, name, ev), None

    def plan(self, path: np.ndarray | None = None, start: np.ndarray | None = None, cancelled=None) -> list[Waypoint]:
        """Solve each waypoint of `path` in turn, warm-started from the last solved one.

        `start` is the configuration to plan from (default: the scene's initial grasp).
        `cancelled()` is asked between waypoints; when it says True, planning stops
        and the waypoints so far are returned, so a newer goal never waits.
        """
        path = self.scene.path_xy() if path is None else np.asarray(path, float)
        theta = self.q_start.copy() if start is None else np.asarray(start, float)
        if theta.shape != (self.robot.nq,) or not np.all(np.isfinite(theta)):
            raise PlanningError(f"the start configuration must be {self.robot.nq} finite numbers, got {theta!r}")
        warm, out = None, []
        for k, desired in enumerate(path):
            if cancelled is not None and cancelled():
                break
            wp, res = self.solve_waypoint(k, theta, np.asarray(desired, float), warm)
            out.append(wp)
            if wp.status == "solved":
                theta, warm = wp.q, res
        return out
