import numpy as np
import pytest

from bridge.errors import BridgeError
from bridge.sim import SimRobot
from planner.physics import Controller


def _run(planner, paper_plan, **kw):
    ctrl = Controller(planner.robot, planner.scene, planner.candidates)
    sim = SimRobot(planner.robot, planner.scene, planner.candidates, planner.q_start, **kw)
    out = []
    for w in paper_plan["waypoints"]:
        q, gamma = np.array(w["q"]), np.array([c["gamma"] for c in w["contacts"]])
        sim.command(q, ctrl(q, gamma))
        out.append((w, sim.measure()))
    return out


def test_nominal_run_reproduces_the_planned_supports_and_zmp(planner, paper_plan):
    for w, m in _run(planner, paper_plan):
        np.testing.assert_allclose(m.gamma, [c["gamma"] for c in w["contacts"]], atol=1e-6)
        np.testing.assert_allclose(m.zmp, w["zmp"], atol=1e-6)
        np.testing.assert_allclose(m.fzmp, w["fzmp"], atol=1e-9)
        np.testing.assert_array_equal(m.q, w["q"])


def test_a_heavier_bar_than_planned_pushes_the_zmp_out(planner, paper_plan):
    center, r_s = planner.scene.zmp_desired, planner.scene.safe_radius
    nominal = [np.linalg.norm(m.zmp - center) for _, m in _run(planner, paper_plan)]
    heavy = [np.linalg.norm(m.zmp - center) for _, m in _run(planner, paper_plan, bar_mass=14.0)]
    assert max(nominal) <= r_s
    assert min(heavy[1:]) > r_s
    assert all(h > n for h, n in zip(heavy, nominal))


def test_noise_is_on_the_measurement_not_the_physics(planner, paper_plan):
    (w, m), *_ = _run(planner, paper_plan, q_noise=1e-3, seed=1)
    assert 0 < np.abs(m.q - w["q"]).max() < 6e-3


def test_a_bad_bar_mass_is_refused(planner):
    with pytest.raises(BridgeError, match="bar mass must be a finite number"):
        SimRobot(planner.robot, planner.scene, planner.candidates, planner.q_start, bar_mass=float("nan"))
