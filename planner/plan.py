"""Planning a path: one contact-implicit NLP per waypoint, each result checked.

A waypoint's solution is evaluated again with Pinocchio's own kinematics (not the
casadi expressions the solver saw) and every constraint is checked there. Any
failure marks the waypoint "failed" with its reasons, and the next waypoint starts
from the last solved one: a failed result is never used as a motion.

With `--solver sqp` the answer comes from SQP over contact modes (planner.modes);
IPOPT on the full NLP is the safety net when that answer does not verify.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import pinocchio as pin

from planner import contact, controller, modes, statics
from planner.controller import ACTIVE_FORCE
from planner.errors import PlanningError
from planner.grasp import initial_configuration
from planner.model import Robot
from planner.nlp import ContactNLP, Options, candidates_for
from planner.scene import Scene

__all__ = ["ACTIVE_FORCE", "Checker", "Planner", "Waypoint", "evaluate", "violations"]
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


class Checker:
    """Eqs. 1-5 and 8 on numbers that come from Pinocchio, as one compiled function.

    Inputs are what Pinocchio gives at a configuration: each candidate's joint pose
    (R, p) and axis, the palm points and the CoM, plus γ. The equations are the
    shared ones of planner.contact and planner.statics (built once on symbols, so
    a check costs one call instead of hundreds of small casadi operations); the
    kinematics are Pinocchio's, not the casadi chain the solver saw. Inputs and
    outputs are packed in one vector each: casadi's per-argument call overhead
    would otherwise cost more than the equations.
    """

    #: per candidate: φ, t, axis point (3), force (3), surface point (3), segment (3 + 3)
    ROW = 2 + 5 * 3

    def __init__(self, robot: Robot, scene: Scene, candidates: list[contact.Candidate]):
        self.robot, self.scene, self.candidates = robot, scene, candidates
        nc = len(candidates)
        poses = [(ca.SX.sym(f"R{k}", 3, 3), ca.SX.sym(f"p{k}", 3), ca.SX.sym(f"a{k}", 3)) for k in range(nc)]
        hands = [ca.SX.sym(f"hand{i}", 3) for i in range(len(scene.arms))]
        com, gamma = ca.SX.sym("com", 3), ca.SX.sym("gamma", nc)
        center = (hands[0] + hands[1]) / 2
        h_c = statics.hand_wrenches(hands, center, scene.object_wrench)
        on_robot = [(h, -w[:3], -w[3:]) for h, w in zip(hands, h_c)]
        rows, supports = [], []
        for k, (c, (R, p, axis)) in enumerate(zip(candidates, poses)):
            geo = contact.geometry(c, R, p, axis)
            f = geo.force(c.side, gamma[k])
            supports.append((geo.axis_point, f, ca.DM.zeros(3)))
            rows.append(ca.vertcat(geo.phi, geo.t, geo.axis_point, f, geo.surface_point(c.side, c.radius), *geo.segment))
        zmp = statics.zmp(com, robot.mass, scene.gravity, on_robot + supports)
        fzmp = statics.zmp(com, robot.mass, scene.gravity, on_robot)
        inputs = [ca.vec(x) for pose in poses for x in pose] + hands + [com, gamma]
        self.fun = ca.Function("check", [ca.vertcat(*inputs)], [ca.vertcat(*rows, *h_c, zmp, fzmp)])
        self.data = robot.model.createData()
        self.palms = [(arm, robot.frame_id(arm.palm)) for arm in scene.arms]

    def evaluate(self, q: np.ndarray, gamma: np.ndarray, desired: np.ndarray) -> dict:
        """Everything about one configuration and support-force vector, from Pinocchio."""
        robot = self.robot
        model, data = robot.model, self.data
        pin.framesForwardKinematics(model, data, q)
        pin.computeJointJacobians(model, data, q)
        hands = [(arm, fid, np.array(data.oMf[fid].translation)) for arm, fid in self.palms]
        z = float(hands[0][2][2])
        center = (hands[0][2] + hands[1][2]) / 2
        com = robot.com(data, q)
        z_axis = np.array([0.0, 0.0, 1.0])
        packed = []
        for c in self.candidates:
            M = data.oMi[c.joint]
            packed += [M.rotation.ravel(order="F"), M.translation, M.rotation @ z_axis]
        packed += [h[2] for h in hands] + [com, gamma]
        out = np.asarray(self.fun(np.concatenate(packed))).ravel()
        nc, row = len(self.candidates), self.ROW
        rows = out[: nc * row].reshape(nc, row)
        h_c = [out[nc * row + 6 * i : nc * row + 6 * i + 6] for i in range(len(hands))]
        zmp, fzmp = out[-4:-2], out[-2:]

        contacts, jacobians, forces = [], [], []
        for k, c in enumerate(self.candidates):
            phi, t, point, f, surface, a, b = rows[k, 0], rows[k, 1], *rows[k, 2:].reshape(5, 3)
            M = data.oMi[c.joint]
            J6 = pin.getJointJacobian(model, data, c.joint, pin.LOCAL_WORLD_ALIGNED)
            jacobians.append(J6[:3] - pin.skew(point - M.translation) @ J6[3:])
            forces.append(f)
            contacts.append(
                {
                    "name": c.name,
                    "arm": c.arm,
                    "link": c.link,
                    "env_point": c.env_point.tolist(),
                    "link_segment": [a.tolist(), b.tolist()],
                    "link_radius": c.radius,
                    "phi": float(phi),
                    "t": float(t),
                    "gamma": float(gamma[k]),
                    "point": surface.tolist(),
                    "force": f.tolist(),
                }
            )
        tau, tau_s, tau_h, N_S = controller.eq10(robot, self.scene, data, jacobians, forces, gamma, h_c)
        return {
            "q": q,
            "com": com,
            "object": {"desired": np.array([*desired, z]), "actual": center},
            "zmp": zmp,
            "fzmp": fzmp,
            "hands": [
                {"arm": h[0].name, "frame": h[0].palm, "point": h[2].tolist(), "force": w[:3].tolist(), "moment": w[3:].tolist()}
                for h, w in zip(hands, h_c)
            ],
            "contacts": contacts,
            "tau": tau,
            "tau_support": tau_s,
            "tau_object": tau_h,
            "nullspace": N_S,
            "palm_y": [float(h[2][1]) for h in hands],
        }


def evaluate(robot: Robot, scene: Scene, candidates, q: np.ndarray, gamma: np.ndarray, desired: np.ndarray) -> dict:
    """Checker.evaluate without a prebuilt Checker (builds one: slow, for one-off use)."""
    return Checker(robot, scene, candidates).evaluate(q, gamma, desired)


def violations(robot: Robot, scene: Scene, ev: dict, gamma: np.ndarray) -> list[str]:
    """Every constraint the evaluated waypoint breaks, in words."""
    out = []
    q = ev["q"]
    if not np.all(np.isfinite(q)) or not np.all(np.isfinite(gamma)):
        return ["the solver returned non-finite values"]
    q_min, q_max, effort = robot.q_min, robot.q_max, robot.effort_limit
    for j, name in enumerate(robot.joint_names):
        if q[j] < q_min[j] - 1e-9 or q[j] > q_max[j] + 1e-9:
            out.append(f"joint {name} at {q[j]:.4f} rad is outside [{q_min[j]}, {q_max[j]}]")
        if abs(ev["tau"][j]) > effort[j] + TOL:
            out.append(f"torque of {name} {ev['tau'][j]:.2f} N·m exceeds its limit {effort[j]}")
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
        self.checker = Checker(robot, scene, self.candidates)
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
        attempts = [self.options.solver] + (["ipopt"] if self.options.solver == "sqp" else [])
        total_ms, iters, reasons = 0.0, 0, []
        for name in attempts:
            # the fallback NLP is built on first need: building it costs ~30 SQP solves
            problem = self.nlp if name == self.options.solver else self.fallback()
            if name == "sqp":
                res = modes.solve(problem, theta, desired, warm)
            else:
                res = problem.solve(theta, desired, warm if name == self.options.solver else None)
            total_ms += res["seconds"] * 1e3
            iters += res["iterations"]
            q, gamma, slack = problem.split(res["x"], theta)
            ev = self.checker.evaluate(q, gamma, desired)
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
