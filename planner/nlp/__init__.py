"""The contact-implicit NLP of one waypoint (Eqs. 5-6): its rows, its problem, its solution, its contact modes.

- `ContactNLP`, `Options`, `Terminal`: the problem, built once and solved many times;
- `Layout`, `Params`, `Solution`, `ContactMode`: what its x and p hold, and what a solve returns;
- `modes`: SQP over contact modes, which the planner solves it with;
- `Constraint`, `grasp_rows`: the rows, as the grasp's inverse kinematics shares them;
- `initial_configuration`: the start, found by inverse kinematics on the same rows.
"""

from planner.nlp import modes
from planner.nlp.constraints import Constraint, grasp_rows
from planner.nlp.problem import BALANCES, QP_SOLVERS, SOLVERS, STEP_LIMIT, TOL_DUAL, ContactNLP, Options, Terminal
from planner.nlp.solution import ContactMode, Layout, Params, Solution
from planner.nlp.start import START_CLEARANCE, initial_configuration

__all__ = [
    "BALANCES",
    "QP_SOLVERS",
    "SOLVERS",
    "START_CLEARANCE",
    "STEP_LIMIT",
    "TOL_DUAL",
    "Constraint",
    "ContactMode",
    "ContactNLP",
    "Layout",
    "Options",
    "Params",
    "Solution",
    "Terminal",
    "grasp_rows",
    "initial_configuration",
    "modes",
]
