import numpy as np

from planner.physics import Checker, Controller


def test_controller_is_the_plans_torque(planner, paper_plan):
    ctrl = Controller(planner.robot, planner.scene, planner.candidates, law=paper_plan["controller"])
    for w in paper_plan["waypoints"]:
        gamma = np.array([c["gamma"] for c in w["contacts"]])
        np.testing.assert_allclose(ctrl(np.array(w["q"]), gamma), w["tau"], atol=1e-9)


def test_controller_between_waypoints_matches_a_full_evaluation(planner, paper_plan):
    law = paper_plan["controller"]
    ctrl = Controller(planner.robot, planner.scene, planner.candidates, law=law)
    a, b = paper_plan["waypoints"][4], paper_plan["waypoints"][5]
    q = (np.array(a["q"]) + np.array(b["q"])) / 2
    gamma = np.array([(c["gamma"] + d["gamma"]) / 2 for c, d in zip(a["contacts"], b["contacts"])])
    full = Checker(planner.robot, planner.scene, planner.candidates, law=law).evaluate(q, gamma, np.zeros(2))
    np.testing.assert_allclose(ctrl(q, gamma), full.tau, atol=1e-12)
