"""The contact-implicit NLP of one waypoint (Eqs. 5-6), in casadi.

Variables x = [δθ, γ̃, ψ, s̃], scaled so each is O(1): γ = F γ̃ with F = m_o g, and
s = S s̃ with S = 1e-3 N·m; ψ are the candidates' own (a round rim's angle, one per
forearm; the paper's edges have none). Parameters p = [θ_k, p_o^d (x, y), w3, m, μ,
the grasp's reference] (+ terminal ones, below): m the contact mode's mask and μ = 1
when it is given (0: the full NLP, below).

    minimise  w1‖p_o^d − p_o‖² + w2‖δθ‖² + w3 s            (Eq. 6, the paper's)
              + w_f ‖γ/F‖²                                  (ours: least force)
              + w_b (Σγ_left − Σγ_right)²/F²                (ours: --balance uniform)
              + w_a ‖x̂ × (p_R − p_L)/2‖²                   (ours: the bar level and lateral)
    subject to
        g(q) = 0                     the hands keep their grasp on the bar
        φ(q, ψ) ≥ 0, contact rows    non-penetration, contact on the link (Eq. 5;
                                     planner.physics.contact, planner.physics.rim)
        γ ≥ 0, s ≥ 0,  s − γᵀφ ≥ 0    relaxed complementarity (Eqs. 5-6)
        γ ≤ γ_max                     what a port's edge or rim may carry (ours; the scene's max_support_force)
        r_s² − ‖p_R^d − p_R‖² ≥ 0     ZMP in the safe circle (Eqs. 1-4)
        r_o² − ‖p_o^d − p_o‖² ≥ 0     object within tolerance
        θ_min ≤ θ_k + δθ ≤ θ_max     joint limits
        wall: elbows behind it, wrists and hands in front of it
        |τ(q, γ)| ≤ τ_max            the effort limits on the torque streamed, less a margin (ours)

with q = θ_k + δθ. Two robots, one NLP (`Robot.planar`, planner.nlp.constraints):
- the paper's planar arms: g(q) = (‖p_h2 − p_h1‖² − L²)/2L in the arm plane, and p_o its (x, y);
- spatial arms (Valkyrie): g(q) the 6-D weld of the grasp frames, and p_o^d at the scene's
  working height (a 3-D error).

The torque is the one the robot is sent (Options.controller, planner.physics.controller):
- "equilibrium" (the default): τ = τ_g + τ_S + τ_h, exactly, on both robots. It holds
  the planned frictionless support forces and the bar, so what the rows bound is what
  the joints carry;
- "paper", Eq. 10, τ = τ_g + τ_S + N_S τ_h: on the planar arms written conservatively,
  |τ_S| + ‖τ_h‖ ≤ τ_max (N_S does not lengthen τ_h, so |(τ_S + N_S τ_h)_j| ≤ |τ_S,j| + ‖τ_h‖),
  on spatial arms exactly. N_S depends on which supports are active: the mode's mask m
  (a parameter, exact for the mode); the full NLP, which IPOPT solves without a mode,
  uses the smooth m_k = γ_k / (γ_k + ε), ε = MASK_FORCE. The conservative row is
  infeasible on Valkyrie at once: at the start, holding the 30 kg bar, ‖τ_h‖ = 121 N·m,
  far above the wrists' 14 N·m.

The terminal variant (`terminal=True`, the settle phase and the closest point,
planner.planning.settle) has the same variables and rows, with p extended by [w_o, w_m, ρ, d]:

    minimise  w_o‖g − p_o‖² + w_m‖δθ‖² + w3 s + w_f ‖γ/F‖² (+ w_b …, w_a …)
    with r_o's row replaced by
        ρ² − ‖g − p_o‖² ≥ 0            never farther from the goal g than ρ (the error at θ_k)
        d² − ‖p_o − p_o(θ_k)‖² ≥ 0      the bar moves at most d in one step

θ_k itself satisfies every row (ρ's with equality), so each step has a feasible point.

A contact mode (one bool per candidate) pins the complementarity through bounds:
active → φ = 0, inactive → γ = 0. Then γᵀφ ≡ 0, s is fixed at 0 and the
complementarity row is dropped (its bounds freed). What is left is a smooth NLP
whose constraints are regular, which SQP solves in a few iterations; the full NLP,
where γᵀφ ≤ s meets φ ≥ 0 and γ ≥ 0 at γ = φ = 0, violates every constraint
qualification (it is an MPCC) and SQP's QPs go degenerate on it.
"""

from __future__ import annotations

import copy
import os
import sys
import time
from contextlib import contextmanager
from dataclasses import dataclass
from functools import cache

import casadi as ca
import numpy as np
import pinocchio as pin

from planner.errors import PlanningError
from planner.model import Grasp, Kinematics, Robot
from planner.nlp.compiled import compiled
from planner.nlp.constraints import Constraint, contact_rows, eq10_symbolic, equilibrium_symbolic, grasp_rows, wall_rows
from planner.nlp.solution import SLACK_SCALE, ContactMode, Layout, Params, Solution
from planner.physics import CONTROLLERS, SupportCandidate, arm_chains, statics
from planner.scene import Scene

#: casadi 3.8's eigen-clip/eigen-reflect abort mid-solve on this NLP (a failed
#: step with no status), and "regularize" needs ~10x the iterations; qpOASES
#: handles the indefinite Hessian of the mode-fixed NLP on its working set.
CONVEXIFY = "none"
#: SQP stopping tolerances: primal well inside the check's 1e-6 (planner.physics.check.TOL);
#: dual relative to gradients of O(w1) = O(1e3)
TOL_PRIMAL = 1e-9
TOL_DUAL = 1e-6
#: largest joint change in one waypoint (rad): a trust region that keeps every
#: linearisation near its point, and a physical bound between 5 cm waypoints
STEP_LIMIT = 0.4
#: the equilibrium's torque rows keep this share of each effort limit free: the stream interpolates
#: q and γ linearly between waypoints, and τ(q, γ) is not linear, so a waypoint at its limit
#: leaves the stream beside it up to 0.2 % over (Valkyrie, measured; tests/planner/test_valkyrie.py)
TORQUE_MARGIN = 0.01
#: N: ε of the full NLP's smooth support mask γ/(γ + ε) in N_S (spatial arms; a mode gives it exactly)
MASK_FORCE = 1e-2
#: SQP iterations per mode-fixed solve, by Robot.planar: the paper's first waypoint needs 21;
#: Valkyrie's solves converge in 2-12, and a lower cap ends sooner the solves past its reach,
#: which fail in every mode whatever the cap (BENCHMARKS.md, Planner)
MAX_ITER = {True: 30, False: 15}
SOLVERS = ("sqp", "ipopt")
BALANCES = ("none", "uniform")
SETTLES = ("staged", "single")
#: the QP solvers of casadi 3.8's wheels that SQP may take, with the options each runs with here.
#: qpOASES is the product's (BENCHMARKS.md, QP solvers: the others are slower or reach less on
#: this NLP, whose Hessian is not convexified); osqp and hpipm refuse its structure.
QP_SOLVERS = {
    "qpoases": {"printLevel": "none"},
    "qrqp": {"print_iter": False, "print_header": False, "print_info": False},
    "daqp": {},
    "piqp": {},
    "proxqp": {},
    "osqp": {"osqp": {"verbose": False}},
    "hpipm": {},
}


@dataclass(frozen=True)
class Terminal:
    """The terminal NLP's parameters: its weights, the radius it stays within, the step it may take.

    Attributes:
        w_object: w_o, on ‖g − p_o‖² (m⁻²).
        w_motion: w_m, on ‖δθ‖² (rad⁻²).
        radius: ρ (m): the bar ends no farther than this from the goal.
        bar_step: d (m): the bar moves at most this far.
    """

    w_object: float
    w_motion: float
    radius: float
    bar_step: float


@dataclass(frozen=True)
class Options:
    """How a waypoint is solved; these defaults are the product's (the CLI's flags read them here)."""

    solver: str = "sqp"
    balance: str = "none"
    torque_limits: bool = True
    #: the torque the limits bound, the one streamed: "equilibrium" (the plan's statics) or "paper" (Eq. 10)
    controller: str = "equilibrium"
    #: SQP iterations per mode-fixed solve; None: the robot's (MAX_ITER)
    max_iter: int | None = None
    #: the QP solver SQP takes (QP_SOLVERS)
    qp: str = "qpoases"
    #: the settle phase's stages (planner.planning.settle): "staged", the goal's weight raised once the first
    #: stage stops gaining; "single", the first stage alone (the settle before, for benchmarks.settle)
    settle: str = "staged"

    def __post_init__(self):
        if self.solver not in SOLVERS:
            raise PlanningError(f"solver must be one of {SOLVERS}, got {self.solver!r}")
        if self.balance not in BALANCES:
            raise PlanningError(f"balance must be one of {BALANCES}, got {self.balance!r}")
        if self.controller not in CONTROLLERS:
            raise PlanningError(f"controller must be one of {CONTROLLERS}, got {self.controller!r}")
        if self.qp not in QP_SOLVERS:
            raise PlanningError(f"qp must be one of {tuple(QP_SOLVERS)}, got {self.qp!r}")
        if self.settle not in SETTLES:
            raise PlanningError(f"settle must be one of {SETTLES}, got {self.settle!r}")


@cache
def _devnull() -> int:
    """One descriptor on /dev/null for the process: opening it per solve costs as much as a QP."""
    return os.open(os.devnull, os.O_WRONLY)


@contextmanager
def silenced_stdout():
    """File descriptor 1 to /dev/null: qpOASES prints from C (its licence banner when a
    solver is built, whatever its printLevel), and would garble the CLI's table."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        os.dup2(_devnull(), 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


@dataclass(frozen=True)
class _Symbols:
    """The symbols every block of rows is written in: x's and p's parts, and the kinematics at q = θ_k + δθ."""

    x: ca.SX
    p: ca.SX
    dtheta: ca.SX
    gamma_s: ca.SX  # γ̃
    gamma: ca.SX  # N
    own: ca.SX  # ψ
    slack: ca.SX  # N·m
    theta: ca.SX
    p_des: ca.SX
    w_slack: ca.SX
    mask_given: ca.SX
    fixed: ca.SX
    reference: ca.SX
    kin: Kinematics


class ContactNLP:
    """One waypoint's NLP, built once per (robot, scene, options) and solved many times.

    `grasp` is the hold the grasp rows keep (planner.model.Grasp, the world's): spatial
    arms need it; the planar hold keeps the scene's bar length.
    """

    def __init__(
        self,
        robot: Robot,
        scene: Scene,
        candidates: list[SupportCandidate],
        options: Options = Options(),
        terminal: bool = False,
        grasp: Grasp | None = None,
    ):
        self.robot, self.scene, self.options, self.terminal = robot, scene, options, terminal
        self.candidates = list(candidates)
        self.chains = arm_chains(robot, scene, self.candidates)
        self.planar = robot.planar
        if grasp is None and not self.planar:
            raise PlanningError("a spatial robot's NLP needs the world's grasp, which its 6-D weld keeps")
        self.reference = np.array([scene.object_length]) if grasp is None else grasp.reference(self.planar)
        n, nc = robot.nq, len(self.candidates)
        self.n, self.nc = n, nc
        self.layout = Layout(n, nc, scene.object_mass * float(-scene.gravity[2]), sum(c.extra for c in self.candidates))
        self.params_layout = Params(n, nc, len(self.reference), terminal)

        sym = self._symbols()
        cons = Constraint()
        geos, phi = self._grasp_and_contact_rows(sym, cons)
        hands, center, h_c = self._hands(sym)
        self._zmp_row(sym, geos, hands, h_c, cons)
        wall_rows(robot, scene, sym.kin, self.chains, cons)
        self._torque_rows(sym, geos, hands, h_c, cons)
        # the bar's rows last: every row before them is the same in the waypoint and the
        # terminal NLP, so a solution of one warm-starts the other row for row (planner.nlp.modes)
        obj_err, w_object, w_motion = self._bar_rows(sym, center, cons)
        cost = self._cost(sym, obj_err, w_object, w_motion, hands)

        x, p = sym.x, sym.p
        self.x, self.p = x, p
        self.f = cost
        self.g = ca.vertcat(*cons.rows)
        self.lbg = np.array(cons.lb, dtype=float)
        self.ubg = np.array(cons.ub, dtype=float)
        self.row_names = cons.names
        self.phi_rows = np.array([cons.names.index(f"phi {c.name}") for c in self.candidates])
        self.complementarity_row = cons.names.index("complementarity s - gamma.phi")
        #: rows a support force relaxes: the ZMP circle and the torque limits (planner.nlp.modes)
        self.relaxable_rows = np.array([i for i, r in enumerate(cons.names) if r.startswith(("ZMP", "torque limit"))], int)
        self.phi_fun = ca.Function("phi", [x, p], [phi])
        self.g_fun = ca.Function("g", [x, p], [self.g])
        self.f_fun = ca.Function("f", [x, p], [cost])
        self.nlp = {"x": x, "p": p, "f": cost, "g": self.g}
        self._derivatives = None
        self._solver = self._make_solver(options.solver)
        #: whether `_solver` has solved since it was built: its qpOASES then holds a working set
        self._used = False
        #: SQP solvers built ahead (`prepare`), each as new: a fresh one then costs nothing
        self._spares: list[ca.Function] = []

    def _symbols(self) -> _Symbols:
        lay, par = self.layout, self.params_layout
        x = ca.SX.sym("x", lay.size)
        p = ca.SX.sym("p", par.size)
        gamma_s, theta, dtheta = x[lay.gamma], p[par.theta], x[lay.dtheta]
        return _Symbols(
            x=x,
            p=p,
            dtheta=dtheta,
            gamma_s=gamma_s,
            gamma=lay.force_scale * gamma_s,
            own=x[lay.own],
            slack=SLACK_SCALE * x[lay.slack],
            theta=theta,
            p_des=p[par.desired],
            w_slack=p[par.w_slack],
            mask_given=p[par.mask],
            fixed=p[par.fixed],
            reference=p[par.grasp],
            kin=Kinematics(self.robot, theta + dtheta),
        )

    def _grasp_and_contact_rows(self, sym: _Symbols, cons: Constraint) -> tuple[list, ca.SX]:
        """g(q) = 0 (the grasp); φ ≥ 0 and the contact rows (Eq. 5); s − γᵀφ ≥ 0 (Eqs. 5-6). Returns (geometries, φ)."""
        grasp_rows(self.robot, sym.kin, self.chains, sym.reference, cons)
        geos = contact_rows(sym.kin, self.candidates, cons, sym.own)
        phi = ca.vertcat(*[g.phi for g in geos])
        cons.add(sym.slack - ca.dot(sym.gamma, phi), 0.0, ca.inf, "complementarity s - gamma.phi")
        return geos, phi

    def _hands(self, sym: _Symbols) -> tuple[list, ca.SX, list]:
        """The palms, the bar's centre between them, and h_C, the bar's wrench shared between the hands (Eq. 3)."""
        hands = [sym.kin.frame(c.palm).p for c in self.chains]
        center = (hands[0] + hands[1]) / 2
        return hands, center, statics.hand_wrenches(hands, center, self.scene.object_wrench)

    def _zmp_row(self, sym: _Symbols, geos, hands, h_c, cons: Constraint) -> None:
        """r_s² − ‖p_R^d − p_R‖² ≥ 0, with r_s less the planning margin (Eqs. 1-4)."""
        robot, scene = self.robot, self.scene
        on_robot = statics.on_robot(hands, h_c)
        supports = [(geo.axis_point, geo.force(sym.gamma[k]), ca.DM.zeros(3)) for k, geo in enumerate(geos)]
        zmp = statics.zmp(sym.kin.com(), robot.mass, scene.gravity, on_robot + supports)
        zmp_err = zmp - ca.DM(scene.zmp_desired)
        cons.add(scene.planning_radius**2 - ca.sumsqr(zmp_err), 0.0, ca.inf, "ZMP in the safe circle, less the margin")

    def _torque_rows(self, sym: _Symbols, geos, hands, h_c, cons: Constraint) -> None:
        """The effort limits on the streamed τ: the equilibrium's, exact; or Eq. 10's, conservative for the planar arms
        and exact for spatial ones (module docstring)."""
        robot, kin, gamma = self.robot, sym.kin, sym.gamma
        if not self.options.torque_limits:
            return
        if self.options.controller == "equilibrium":
            tau = equilibrium_symbolic(kin, robot, self.chains, self.candidates, geos, gamma, h_c, self.scene.gravity)
            bound = 1.0 - TORQUE_MARGIN
            for j in range(self.n):
                cons.add(tau[j] / robot.effort_limit[j], -bound, bound, f"torque limit {robot.joint_names[j]}")
            return
        if self.planar:
            tau_s = 0
            for k, (c, geo) in enumerate(zip(self.candidates, geos)):
                tau_s = tau_s + kin.jacobian(c.joint, geo.axis_point)[:3, :].T @ (-geo.force(gamma[k]))
            tau_h = 0
            for i, chain in enumerate(self.chains):
                tau_h = tau_h + kin.jacobian(chain.palm_joint, hands[i]).T @ h_c[i]
            margin = ca.sqrt(ca.sumsqr(tau_h) + 1e-12)
            limit = robot.effort_limit
            for j in range(self.n):
                name = f"torque limit {robot.joint_names[j]}"
                cons.add(tau_s[j] + margin, -ca.inf, limit[j], name)
                cons.add(tau_s[j] - margin, -limit[j], ca.inf, name)
            return
        mask = sym.fixed * sym.mask_given + (1 - sym.fixed) * gamma / (gamma + MASK_FORCE)
        tau = eq10_symbolic(kin, robot, self.chains, self.candidates, geos, gamma, h_c, mask, self.scene.gravity)["tau"]
        for j in range(self.n):
            cons.add(tau[j] / robot.effort_limit[j], -1.0, 1.0, f"torque limit {robot.joint_names[j]}")

    def _bar_rows(self, sym: _Symbols, center, cons: Constraint) -> tuple[ca.SX, ca.SX, ca.SX]:
        """r_o's row (a waypoint), or the terminal NLP's two (module docstring). Returns (p_o^d − p_o, w_o, w_m)."""
        robot, scene = self.robot, self.scene
        obj_err = self._object_error(sym.p_des, center)
        if not self.terminal:
            cons.add(scene.object_tolerance**2 - ca.sumsqr(obj_err), 0.0, ca.inf, "object within r_o")
            return obj_err, scene.weights.object, scene.weights.motion
        w_object, w_motion, radius, bar_step = (sym.p[i] for i in range(*self.params_layout.tail.indices(sym.p.numel())))
        cons.add(radius**2 - ca.sumsqr(obj_err), 0.0, ca.inf, "the bar no farther from the goal")
        before = Kinematics(robot, sym.theta)
        center_before = (before.frame(self.chains[0].palm).p + before.frame(self.chains[1].palm).p) / 2
        moved = center[:2] - center_before[:2] if self.planar else center - center_before
        cons.add(bar_step**2 - ca.sumsqr(moved), 0.0, ca.inf, "the bar's step")
        return obj_err, w_object, w_motion

    def _cost(self, sym: _Symbols, obj_err, w_object, w_motion, hands) -> ca.SX:
        """Eq. 6's cost, and ours: least force, the balance between the arms, the bar level (module docstring)."""
        w, gamma_s = self.scene.weights, sym.gamma_s
        cost = w_object * ca.sumsqr(obj_err) + w_motion * ca.sumsqr(sym.dtheta) + sym.w_slack * sym.slack
        cost = cost + w.force * ca.sumsqr(gamma_s)
        if self.options.balance == "uniform":
            left = sum(gamma_s[k] for k in self.chains[0].candidates)
            right = sum(gamma_s[k] for k in self.chains[1].candidates)
            cost = cost + w.balance * (left - right) ** 2
        if w.axis > 0:
            # the bar's ends' offset from a level, lateral bar about its centre: a tilt θ moves each by (L/2) sin θ
            cost = cost + w.axis * ca.sumsqr(ca.cross(ca.DM([1.0, 0.0, 0.0]), (hands[1] - hands[0]) / 2))
        return cost

    def reset(self) -> None:
        """A solver as new, unless this one has not solved since it was built.

        qpOASES hot-starts every QP from the last one it solved, in memory casadi's
        sqpmethod never renews (its QP solver's memory 0), so the next solve is then the
        one a newly built NLP would make, whatever was solved before. A spare built by
        `prepare` is taken first: building costs ~10 ms, about a third of a paper plan.
        """
        if self._used:
            self._solver, self._used = self._fresh(), False

    def prepare(self, spares: int) -> bool:
        """Build one SQP solver ahead, off the critical path, if fewer than `spares` wait; whether it did."""
        if self.options.solver != "sqp" or len(self._spares) >= spares:
            return False
        self._spares.append(self._make_solver("sqp"))
        return True

    def instance(self) -> ContactNLP:
        """The same NLP with a solver of its own: what it solves never changes what this one answers
        (the reach map is built between goals, and a goal's plan must not depend on how far it got)."""
        other = copy.copy(self)
        other._solver, other._used, other._spares = self._make_solver(self.options.solver), False, []
        return other

    def _fresh(self) -> ca.Function:
        return self._spares.pop() if self._spares else self._make_solver(self.options.solver)

    def _object_error(self, p_des, center):
        """p_o^d − p_o: in the arm plane (planar), or in 3-D at the scene's working height."""
        if self.planar:
            return p_des - center[:2]
        return ca.vertcat(p_des - center[:2], self.scene.object_height - center[2])

    def start_x(self, theta: np.ndarray, gamma: np.ndarray | None = None) -> np.ndarray:
        """x at θ_k itself: δθ = 0, the given forces (default none), each rim's ψ at its point nearest the forearm."""
        lay = self.layout
        x = lay.zeros()
        if gamma is not None:
            x[lay.gamma] = np.asarray(gamma, dtype=float) / lay.force_scale
        if lay.extra:
            model = self.robot.model
            data = model.createData()
            pin.forwardKinematics(model, data, np.asarray(theta, dtype=float))
            own = [c.geometry(data.oMi[c.joint].rotation, data.oMi[c.joint].translation).psi for c in self.candidates if c.extra]
            x[lay.own] = own
        return x

    def bounds(self, theta: np.ndarray, step_limit: float = STEP_LIMIT) -> tuple[np.ndarray, np.ndarray]:
        """The box on x: joint limits and the step limit on δθ; 0 ≤ γ ≤ the scene's max_support_force; s̃ ≥ 0."""
        extra = self.layout.extra
        gamma_max = np.full(self.nc, self.scene.max_support_force / self.layout.force_scale)
        lbx = np.concatenate(
            [np.maximum(self.robot.q_min - theta, -step_limit), np.zeros(self.nc), np.full(extra, -np.inf), [0.0]]
        )
        ubx = np.concatenate([np.minimum(self.robot.q_max - theta, step_limit), gamma_max, np.full(extra + 1, np.inf)])
        return lbx, ubx

    def phi(self, x: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """φ (m) of every candidate at q = θ + δθ."""
        terminal = Terminal(0.0, 0.0, 1.0, 1.0) if self.terminal else None  # φ does not depend on them
        return np.asarray(self.phi_fun(x, self.params(theta, np.zeros(2), terminal=terminal))).ravel()

    def rows(
        self, x: np.ndarray, theta: np.ndarray, p_des: np.ndarray, mode: ContactMode | None = None, terminal=None
    ) -> np.ndarray:
        """g(x) at θ_k = theta: every row's value (a warm start reads φ from it)."""
        return np.asarray(self.g_fun(x, self.params(theta, p_des, terminal=terminal, mode=mode))).ravel()

    def _make_solver(self, kind: str):
        common = {"print_time": False, "error_on_fail": False}
        if kind == "ipopt":
            # no bound relaxation: γ ≥ 0 and the joint limits then hold exactly
            ipopt = {"ipopt.print_level": 0, "ipopt.sb": "yes", "ipopt.bound_relax_factor": 0.0}
            return ca.nlpsol("ipopt", "ipopt", self.nlp, {**common, **ipopt})
        opts = {
            **common,
            "qpsol": self.options.qp,
            "qpsol_options": {**QP_SOLVERS[self.options.qp], "error_on_fail": False},
            "hessian_approximation": "exact",
            "convexify_strategy": CONVEXIFY,
            "max_iter": self.options.max_iter or MAX_ITER[self.planar],
            "tol_pr": TOL_PRIMAL,
            "tol_du": TOL_DUAL,
            "min_step_size": 1e-14,
            "print_header": False,
            "print_iteration": False,
            "print_status": False,
        }
        with silenced_stdout():
            return self._make_sqp(opts)

    def _make_sqp(self, opts: dict):
        if self._derivatives is None:
            plain = ca.nlpsol("sqp", "sqpmethod", self.nlp, opts)
            # the derivatives SQP evaluates every iteration, as C (planner.nlp.compiled)
            name = "terminal_nlp" if self.terminal else "waypoint_nlp"
            self._derivatives = compiled([plain.get_function("nlp_hess_l"), plain.get_function("nlp_jac_fg")], name)
        hess, jac = self._derivatives
        return ca.nlpsol("sqp", "sqpmethod", self.nlp, {**opts, "hess_lag": hess, "jac_fg": jac})

    def params(
        self,
        theta: np.ndarray,
        p_des: np.ndarray,
        w_slack: float | None = None,
        terminal: Terminal | None = None,
        mode: ContactMode | None = None,
    ) -> np.ndarray:
        """p for θ_k = theta and p_o^d = p_des (the goal g, terminal): `Params` says what each entry is."""
        w3 = self.scene.weights.slack if w_slack is None else w_slack
        if self.terminal != (terminal is not None):
            raise PlanningError("a terminal NLP is solved with its Terminal parameters, a waypoint NLP without")
        tail = [] if terminal is None else [terminal.w_object, terminal.w_motion, terminal.radius, terminal.bar_step]
        mask = np.zeros(self.nc) if mode is None else np.array(mode, dtype=float)
        return self.params_layout.pack(theta, p_des, w3, mask, 0.0 if mode is None else 1.0, self.reference, tail)

    def solve(
        self,
        theta: np.ndarray,
        p_des: np.ndarray,
        x0: np.ndarray | None = None,
        multipliers: tuple[np.ndarray, np.ndarray] | None = None,
        w_slack: float | None = None,
        mode: ContactMode | None = None,
        terminal: Terminal | None = None,
        step_limit: float = STEP_LIMIT,
    ) -> Solution:
        """Solve once from x0 (default: `start_x`, δθ = 0 and γ = 0, the paper's start), θ_k = theta, p_o^d = p_des.

        `multipliers` (lam_x, lam_g) warm-start SQP's duals. `mode` (one bool per
        candidate) pins the contact state through bounds alone: an active candidate
        gets φ = 0, an inactive one γ = 0, and s = 0 with the complementarity row freed
        (γᵀφ ≡ 0 there). The full NLP is `mode=None`. A terminal NLP takes its
        `terminal` parameters, p_des its goal.
        """
        lay = self.layout
        lbx, ubx = self.bounds(theta, step_limit)
        lbg, ubg = self.lbg, self.ubg
        if mode is not None:
            lbg, ubg = lbg.copy(), ubg.copy()
            lbg[self.complementarity_row], ubg[self.complementarity_row] = -np.inf, np.inf
            ubx[lay.slack] = 0.0
            for k, active in enumerate(mode):
                if active:
                    ubg[self.phi_rows[k]] = 0.0
                else:
                    ubx[lay.gamma.start + k] = 0.0
        args = {"p": self.params(theta, p_des, w_slack, terminal, mode), "lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": ubg}
        # inside the box: θ_k may sit a rounding error past a joint limit, and an
        # SQP step of 1e-8 is below what the QP solvers resolve
        args["x0"] = np.clip(self.start_x(theta) if x0 is None else x0, lbx, ubx)
        if multipliers is not None and self.options.solver == "sqp":
            args["lam_x0"], args["lam_g0"] = multipliers
        t0 = time.perf_counter()
        self._used = True
        if self.options.solver == "sqp":
            # qpOASES reports each infeasible QP on stdout, printLevel "none" or not
            with silenced_stdout():
                sol = self._solver(**args)
        else:
            sol = self._solver(**args)
        elapsed = time.perf_counter() - t0
        try:
            stats = self._solver.stats()
        except RuntimeError as exc:
            # casadi's sqpmethod can fail to build its own stats after a QP failure
            # ("construction from null"); that is a failed solve, never a crash.
            stats = {"success": False, "return_status": f"no solver stats ({exc})".splitlines()[0]}
        if not stats.get("success", False) and self.options.solver == "sqp":
            # casadi's qpOASES interface hot-starts every QP from the last one and,
            # after a failed QP, keeps failing ("previous QP is not solved"): start afresh
            self._solver, self._used = self._fresh(), False
        x = np.asarray(sol["x"]).ravel()
        return Solution(
            x=x,
            q=lay.q(x, theta),
            gamma=lay.forces(x),
            slack=lay.slack_value(x),
            g=np.asarray(sol["g"]).ravel(),
            lam_x=np.asarray(sol["lam_x"]).ravel(),
            lam_g=np.asarray(sol["lam_g"]).ravel(),
            success=bool(stats.get("success", False)),
            status=str(stats.get("return_status", "")),
            iterations=int(stats.get("iter_count", -1)),
            seconds=elapsed,
            mode=mode,
        )
