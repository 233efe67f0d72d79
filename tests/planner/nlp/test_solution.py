"""The NLP's vectors sliced in one place: `Layout` for x, `Params` for p, as the problem builds and solves them."""

import casadi as ca
import numpy as np
import pytest

from planner.errors import PlanningError
from planner.nlp import ContactNLP, Options, Params, Terminal


def test_params_packs_what_each_slice_reads(planner):
    nlp = planner.nlp
    theta, goal = planner.q_start + 0.01, np.array([0.1, 0.9])
    p = nlp.params(theta, goal, w_slack=7.0, mode=(True,) + (False,) * (nlp.nc - 1))
    par = nlp.params_layout
    assert len(p) == par.size == nlp.p.numel()
    np.testing.assert_array_equal(p[par.theta], theta)
    np.testing.assert_array_equal(p[par.desired], goal)
    assert p[par.w_slack] == 7.0 and p[par.fixed] == 1.0
    np.testing.assert_array_equal(p[par.mask], [1.0] + [0.0] * (nlp.nc - 1))
    np.testing.assert_array_equal(p[par.grasp], nlp.reference)
    assert par.tail.stop - par.tail.start == 0


def test_a_terminal_nlps_tail_is_its_terminal_parameters(planner, world):
    nlp = planner.terminal_nlp("sqp")
    p = nlp.params(planner.q_start, np.zeros(2), terminal=Terminal(1.0, 2.0, 3.0, 4.0))
    np.testing.assert_array_equal(p[nlp.params_layout.tail], [1.0, 2.0, 3.0, 4.0])
    assert len(p) == nlp.p.numel()


def test_the_problem_reads_theta_where_params_puts_it(planner):
    """Rows evaluated at δθ = 0 depend on θ_k through p's slice alone: moving θ_k moves φ as moving q does."""
    nlp = planner.nlp
    x = nlp.start_x(planner.q_start)
    moved = planner.q_start.copy()
    moved[0] += 0.05
    phi_moved = nlp.phi(x, moved)
    shifted = x.copy()
    shifted[nlp.layout.dtheta.start] += 0.05
    np.testing.assert_allclose(phi_moved, nlp.phi(shifted, planner.q_start), atol=1e-12)


def test_a_p_of_the_wrong_length_is_refused():
    with pytest.raises(PlanningError, match="p has 4 entries where its layout has 7"):
        Params(n=1, k=1, reference=1).pack([0.0], [0.0], 0.0, [], 0.0, [])


def test_a_waypoint_nlp_refuses_terminal_parameters(planner):
    with pytest.raises(PlanningError, match="terminal NLP is solved with its Terminal parameters"):
        planner.nlp.params(planner.q_start, np.zeros(2), terminal=Terminal(1.0, 1.0, 1.0, 1.0))


def test_the_rows_are_the_same_waypoint_and_terminal_but_the_bars(world):
    """The terminal NLP warm-starts from a waypoint's solution row for row (planner.nlp.modes): every row before the bar's."""
    args = (world.robot, world.scene, list(world.candidates), Options(solver="ipopt"))
    waypoint, terminal = ContactNLP(*args, grasp=world.grasp), ContactNLP(*args, terminal=True, grasp=world.grasp)
    assert waypoint.row_names[:-1] == terminal.row_names[:-2]
    assert waypoint.row_names[-1] == "object within r_o"
    assert terminal.row_names[-2:] == ["the bar no farther from the goal", "the bar's step"]
    assert isinstance(terminal.p, ca.SX)
