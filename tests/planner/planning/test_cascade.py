"""The solve cascade: its order, and why each attempt that failed did (planner.planning.cascade), on the paper's NLPs."""

import numpy as np

from planner.nlp import modes
from planner.planning import cascade


def test_the_order_is_sqp_then_ipopt_then_its_polish():
    assert cascade.order("sqp") == ["sqp", "ipopt", modes.POLISHED]
    assert cascade.order("sqp", fallback=False) == ["sqp"]
    assert cascade.order("ipopt") == ["ipopt"]


def _check(planner, desired, broken=()):
    def check(res):
        ev = planner.checker.evaluate(res.q, res.gamma, desired)
        return ev, list(broken)

    return check


def test_the_first_answer_that_verifies_is_taken(planner):
    desired = planner.scene.path_xy()[0]
    tried = []

    def attempt(name, previous):
        tried.append(name)
        return modes.solve(planner.nlp, planner.q_start, desired, None)

    out = cascade.run(cascade.order("sqp"), attempt, _check(planner, desired))
    assert out.solved and out.solver == "sqp" and tried == ["sqp"] and out.reason == ""
    assert out.ms > 0 and out.iterations > 0


def test_every_failure_is_named_and_the_polish_needs_a_converged_ipopt(planner):
    desired = planner.scene.path_xy()[0]
    tried = []

    def attempt(name, previous):
        tried.append(name)
        res = modes.solve(planner.nlp, planner.q_start, desired, None)
        return res

    out = cascade.run(["sqp", "ipopt", modes.POLISHED], attempt, _check(planner, desired, ["ZMP out"]))
    assert not out.solved and tried == ["sqp", "ipopt", modes.POLISHED]
    assert out.reason == "sqp: ZMP out | ipopt: ZMP out | ipopt+sqp: ZMP out"
    assert out.solver == modes.POLISHED and np.all(np.isfinite(out.solution.q))

    tried.clear()
    failed = planner.nlp.solve(planner.q_start, desired + [0.0, 5.0])  # 5 m away: IPOPT cannot converge

    def diverging(name, previous):
        tried.append(name)
        return failed

    out = cascade.run(["sqp", "ipopt", modes.POLISHED], diverging, _check(planner, desired))
    assert not failed.success and tried == ["sqp", "ipopt"]  # nothing to polish
    assert "did not converge" in out.reason
