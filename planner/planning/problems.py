"""The NLPs a plan solves in one world, each built once, on first need, and the check they share.

- the waypoint NLP (Eq. 6) in the planner's solver, built at once;
- the same NLP in IPOPT, the fallback of the solve cascade (planner.planning.cascade);
- the terminal NLP per solver, of the settle phase, the reach map and the closest point;
- the arms-alone NLP of what binds (planner.planning.binding): the grasp and the joint limits, nothing else.

Building a NLP costs as much as ~30 SQP solves, and its C derivatives are compiled
(planner.nlp.compiled), so every module that solves asks these for it.
"""

from __future__ import annotations

import dataclasses

import casadi as ca

from planner.model import Kinematics
from planner.nlp import Constraint, ContactNLP, Options, grasp_rows
from planner.physics import Checker
from planner.world import World

#: fresh SQP solvers kept ready per NLP: a Valkyrie plan that ends at the edge of reach
#: renews its solver after each of its ~15 failed solves (ContactNLP.solve)
SPARES = 16


class Problems:
    """The NLPs and the checker of one world and set of options."""

    def __init__(self, world: World, options: Options = Options()):
        self.world, self.options = world, options
        self.robot, self.scene, self.candidates = world.robot, world.scene, list(world.candidates)
        self.q_start = world.q_start
        self.waypoint = ContactNLP(self.robot, self.scene, self.candidates, options, grasp=world.grasp)
        self.checker = Checker(self.robot, self.scene, self.candidates, grasp=world.grasp, law=options.controller)
        self._fallback: ContactNLP | None = None
        #: the terminal NLPs built so far, by solver (`terminal` builds them)
        self.terminals: dict[str, ContactNLP] = {}
        self._arms: tuple[ca.Function, ca.Function] | None = None

    def _built(self) -> list[ContactNLP]:
        return [nlp for nlp in (self.waypoint, self._fallback, *self.terminals.values()) if nlp is not None]

    def reset(self) -> None:
        """Every NLP built so far as if new (`ContactNLP.reset`): the next solve does not depend on those before."""
        for nlp in self._built():
            nlp.reset()

    def prepare(self, spares: int = SPARES) -> bool:
        """One solver built ahead (`ContactNLP.prepare`) for the first NLP short of `spares`; whether
        one was. A caller that waits for a question calls it until False, a goal waiting at most one build."""
        return any(nlp.prepare(spares) for nlp in self._built())

    def _options(self, solver: str) -> Options:
        return dataclasses.replace(self.options, solver=solver)

    def fallback(self) -> ContactNLP:
        """The waypoint NLP in IPOPT (the planner's own when its solver is IPOPT)."""
        if self.options.solver == "ipopt":
            return self.waypoint
        if self._fallback is None:
            self._fallback = ContactNLP(self.robot, self.scene, self.candidates, self._options("ipopt"), grasp=self.world.grasp)
        return self._fallback

    def for_solver(self, solver: str) -> ContactNLP:
        """The waypoint NLP that `solver` ("sqp" or "ipopt") solves."""
        return self.fallback() if solver == "ipopt" else self.waypoint

    def terminal(self, solver: str) -> ContactNLP:
        """The terminal NLP (planner.nlp, `terminal=True`) in `solver`."""
        if solver not in self.terminals:
            self.terminals[solver] = ContactNLP(
                self.robot, self.scene, self.candidates, self._options(solver), terminal=True, grasp=self.world.grasp
            )
        return self.terminals[solver]

    def arms(self) -> tuple[ca.Function, ca.Function]:
        """min ‖g − p_o(q)‖² + 1e-6‖q − q_0‖² s.t. the grasp, within the joint limits: IPOPT, and p_o − g.

        Its parameters are p = [g (x, y), q_0]. The grasp rows are the NLP's (the planar
        hold, or the 6-D weld); the error is in the arm plane, or in 3-D at the scene's
        working height.
        """
        if self._arms is None:
            robot, scene = self.robot, self.scene
            q, p = ca.SX.sym("q", robot.nq), ca.SX.sym("p", 2 + robot.nq)
            kin, chains = Kinematics(robot, q), self.waypoint.chains
            center = (kin.frame(chains[0].palm).p + kin.frame(chains[1].palm).p) / 2
            rows = Constraint()
            grasp_rows(robot, kin, chains, ca.DM(self.waypoint.reference), rows)
            error = center[:2] - p[:2] if robot.planar else ca.vertcat(center[:2] - p[:2], center[2] - scene.object_height)
            problem = {"x": q, "p": p, "f": ca.sumsqr(error) + 1e-6 * ca.sumsqr(q - p[2:]), "g": ca.vertcat(*rows.rows)}
            opts = {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes", "ipopt.bound_relax_factor": 0.0}
            self._arms = (ca.nlpsol("arms", "ipopt", problem, {**opts, "ipopt.tol": 1e-10}), ca.Function("c", [q, p], [error]))
        return self._arms
