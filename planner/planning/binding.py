"""What holds the bar back at its closest point: the binding constraints, in words.

1. Reach first. The closest point of the arms alone (the grasp and the joint limits,
   nothing else) from where the settle ended: if it is no more than REACH_GAP
   nearer, the bar is where the arms can take it, and the answer is "reach". This
   has to come first: at a stretched arm the constraint qualification fails, the
   multipliers are not unique, and they blamed the ZMP where relaxing it gains
   nothing.
2. Otherwise the multipliers of the settle's last solve. With its cost ≈ w_o e², a
   row with bound b and multiplier λ gives ∂e/∂b = −λ / (2 e w_o): the first-order
   gain of relaxing it. Each is told per a natural unit (1 cm of ZMP radius, of
   distance to an edge or to the wall; 1 N·m of torque; 0.1 rad of joint range; a
   tenth of a link), and those under MIN_BINDING_GAIN are left out.

Checked by perturbation on the closest points of the work plane: each named row,
relaxed by its unit and the closest point solved again, gains what its multiplier
says to first order, in the same order.
"""

from __future__ import annotations

import numpy as np

from planner.nlp import STEP_LIMIT, ContactNLP, Solution
from planner.planning.problems import Problems
from planner.planning.results import Binding
from planner.planning.settle import SETTLE_W_OBJECT

#: m: a row binds when relaxing it by its unit brings the bar at least this much closer (a tenth of the
#: gain that keeps a settle step, MIN_STEP_GAIN: a row is named well before it could move the bar a step)
MIN_BINDING_GAIN = 2e-4
#: m: the bar is where the arms can take it when their own closest point is no nearer than this
REACH_GAP = 1e-3
#: rows that are not constraints of the world: the grasp is the task, the rest the settle's own,
#: and a rim's "nearest rim point" rows define its variable ψ (planner.physics.rim): relaxing them means nothing
SETTLE_ROWS = ("grasp", "the bar no farther from the goal", "the bar's step", "object within r_o")
MODEL_ROWS = ("complementarity", "nearest rim point")
#: a rim's row: the forearm's axis crosses the wall on its mesh (planner.physics.rim)
MESH_AT_WALL = "the forearm's mesh at the wall "


def what_binds(
    problems: Problems,
    goal: np.ndarray,
    res: Solution,
    nlp: ContactNLP,
    theta: np.ndarray,
    w_object: float = SETTLE_W_OBJECT,
) -> list[Binding]:
    """The constraints holding the bar back at the settle's last solve (res, from θ_k = theta, at the goal's
    weight w_object when it is a settle step), by gain."""
    robot, scene = problems.robot, problems.scene
    ev = problems.checker.evaluate(res.q, res.gamma, goal)
    e = max(ev.object_error, 1e-6)
    reach, q_arms = arms_alone(problems, res.q, goal)
    if e - reach < REACH_GAP:
        return [Binding("reach", _reach_words(problems, q_arms, reach), 0.0, "")]
    # the cost ≈ w e²: the terminal NLP's w_o, or the waypoint NLP's w1 (a path's last solve)
    scale = 1.0 / (2.0 * e * (w_object if nlp.terminal else scene.weights.object))
    out = {}
    for i, row in enumerate(nlp.row_names):
        lam = float(res.lam_g[i])
        if row in SETTLE_ROWS or row.startswith(MODEL_ROWS):
            continue
        if row.startswith("ZMP"):
            # the row is r² − ‖ZMP − centre‖² ≥ 0: relaxing r by dr moves its bound by −2r dr
            gain, unit = -lam * scale * 2 * scene.planning_radius * 0.01, "1 cm"
            words = f"the ZMP at r_s − margin ({float(np.linalg.norm(ev.zmp - scene.zmp_desired)):.3f} m)"
        elif row.startswith("torque limit"):
            joint = row.removeprefix("torque limit ")
            limit = robot.effort_limit[robot.joint_names.index(joint)]
            # Eq. 10's planar row is in N·m; the others are τ/τ_max, so 1 N·m moves their bound by 1/τ_max
            in_newton_metres = robot.planar and nlp.options.controller == "paper"
            gain, unit = abs(lam) * scale / (1.0 if in_newton_metres else limit), "1 N·m"
            words = f"{joint} at its torque limit ({limit:g} N·m)"
        elif row.startswith("phi "):
            name = row.removeprefix("phi ")
            gain, unit = -lam * scale * 0.01, "1 cm"
            words = f"{_candidate(name)}: the forearm against the port's {'rim' if name.endswith('.rim') else 'edge'}"
        elif row.startswith("contact on link "):
            name = row.removeprefix("contact on link ")
            gain, unit = abs(lam) * scale * 0.1, "0.1 of the link"
            # casadi's sign: λ < 0 holds the lower bound (the link's joint end), λ > 0 the upper (its far end)
            end = "elbow" if lam < 0 else "wrist"
            at = f"the rim at the {end} end of the forearm's mesh" if name.endswith(".rim") else None
            words = f"{_candidate(name)}: {at or 'the edge at the end of the forearm'}"
        elif row.startswith(MESH_AT_WALL):
            gain, unit = abs(lam) * scale * 0.1, "0.1 of the link"
            end = "elbow" if lam < 0 else "wrist"
            words = f"{_candidate(row.removeprefix(MESH_AT_WALL))}: the forearm's mesh ends at the wall (its {end} end)"
        elif row.startswith("crosses inside the port "):
            # the row is R² − ‖x_c − c‖² ≥ 0: a port wider by dR moves its bound by 2R dR
            radius = problems.candidates[0].port_radius
            gain, unit = abs(lam) * scale * 2 * radius * 0.01, "1 cm"
            words = f"{_candidate(row.removeprefix('crosses inside the port '))}: the forearm's axis at the port's edge"
        elif "wall" in row:
            gain, unit, words = abs(lam) * scale * 0.01, "1 cm", f"{row} (at y = {scene.wall_y} m)"
        else:
            gain, unit, words = abs(lam) * scale, "1", row
        if gain >= MIN_BINDING_GAIN and gain > out.get(row, Binding(row, words, 0.0, unit)).gain:
            out[row] = Binding(row, words, gain, unit)
    force_scale = nlp.layout.force_scale
    for k, c in enumerate(problems.candidates):
        # γ = F γ̃: relaxing the bound by 10 N moves it by 10 / F in x
        gain = abs(float(res.lam_x[nlp.layout.gamma.start + k])) * scale * 10.0 / force_scale
        if res.gamma[k] >= scene.max_support_force - 1e-6 and gain >= MIN_BINDING_GAIN:
            words = f"{_candidate(c.name)}: at the {scene.max_support_force:g} N a support may carry (max_support_force)"
            out[f"support force {c.name}"] = Binding(f"support force {c.name}", words, gain, "10 N")
    for j, joint in enumerate(robot.joint_names):
        gain = abs(float(res.lam_x[j])) * scale * 0.1
        low, high = res.q[j] <= robot.q_min[j] + 1e-6, res.q[j] >= robot.q_max[j] - 1e-6
        if (low or high) and gain >= MIN_BINDING_GAIN:
            limit = robot.q_min[j] if low else robot.q_max[j]
            out[f"joint {joint}"] = Binding(f"joint {joint}", f"{joint} at its joint limit ({limit:+.2f} rad)", gain, "0.1 rad")
        elif abs(abs(res.q[j] - theta[j]) - STEP_LIMIT) < 1e-6 and gain >= MIN_BINDING_GAIN:
            out[f"step {joint}"] = Binding(f"step {joint}", f"{joint} at the step's trust region", gain, "0.1 rad")
    if not out:
        return [Binding("reach", _reach_words(problems, q_arms, reach), 0.0, "")]
    return sorted(out.values(), key=lambda b: -b.gain)


def arms_alone(problems: Problems, q: np.ndarray, goal: np.ndarray) -> tuple[float, np.ndarray]:
    """m, the closest the arms get the bar to the goal from q, holding it, within their joint
    limits and nothing else; and that configuration."""
    solver, center = problems.arms()
    robot = problems.robot
    p = np.concatenate([goal, q])
    sol = solver(x0=q, p=p, lbx=robot.q_min, ubx=robot.q_max, lbg=0.0, ubg=0.0)
    q_arms = np.asarray(sol["x"]).ravel()
    return float(np.linalg.norm(np.asarray(center(q_arms, p)).ravel())), q_arms


def _candidate(name: str) -> str:
    """ "left_arm/left_port.right_edge" as "the left arm on the left port's right edge"."""
    arm, edge = name.split("/")
    port, side = edge.split(".")
    return f"the {arm.replace('_', ' ')} on the {port.replace('_', ' ')}'s {side.replace('_', ' ')}"


def _reach_words(problems: Problems, q: np.ndarray, reach: float) -> str:
    robot = problems.robot
    limits = [
        f"{n} at its limit ({robot.q_min[j] if q[j] <= robot.q_min[j] + 1e-4 else robot.q_max[j]:+.2f} rad)"
        for j, n in enumerate(robot.joint_names)
        if q[j] <= robot.q_min[j] + 1e-4 or q[j] >= robot.q_max[j] - 1e-4
    ]
    how = "; ".join(limits) if limits else "the arms stretched out"
    return f"reach: holding the bar, the arms alone get it no nearer than {100 * reach:.1f} cm ({how})"
