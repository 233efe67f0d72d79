"""The contact-implicit NLP of one waypoint (Eqs. 5-6): its rows, its problem, its solution."""

from planner.nlp.problem import BALANCES, SOLVERS, ContactNLP, Options, Terminal
from planner.nlp.solution import Layout, Mode, Solution

__all__ = ["BALANCES", "SOLVERS", "ContactNLP", "Layout", "Mode", "Options", "Solution", "Terminal"]
