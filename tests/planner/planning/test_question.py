"""The same question gets the same plan, bit for bit, whatever was planned before and in a fresh process."""

import dataclasses
import hashlib
import subprocess
import sys

import numpy as np
import pytest

from planner.nlp import Options
from planner.planning import Question, ReachMapBuilder, canonical


def answer(plan) -> str:
    """The plan's waypoints as bytes (q, γ and status of each), hashed: what "the same plan" means."""
    h = hashlib.sha256()
    for w in plan.waypoints:
        h.update(np.ascontiguousarray(w.q).tobytes() + np.ascontiguousarray(w.gamma).tobytes() + str(w.status).encode())
    return h.hexdigest()


def others(scene, n: int) -> np.ndarray:
    """n goals over the whole work area, the reachable and the unreachable: failed solves renew the solver."""
    rng = np.random.default_rng(7)
    return scene.object_start + rng.uniform([-0.3, -0.1], [0.3, 0.5], size=(n, 2))


def test_canonical_bytes_tell_apart_what_differs():
    assert canonical(0.1) != canonical(float(np.nextafter(0.1, 1.0)))  # one bit apart
    assert canonical(np.array([0.0])) != canonical(np.array([-0.0]))  # the bits, not the value
    assert canonical(np.zeros(2)) != canonical(np.zeros((2, 1)))
    assert canonical({"b": 1, "a": 2}) == canonical({"a": 2, "b": 1})
    with pytest.raises(TypeError, match="no canonical bytes for a object"):
        canonical(object())


def test_the_digest_names_each_part_of_the_question(world):
    base = Question(world.scene, world.q_start, None, np.array([0.0, 0.8]), Options())
    same = Question(world.scene, world.q_start.copy(), None, np.array([0.0, 0.8]), Options())
    assert base.digest() == same.digest()
    q = world.q_start.copy()
    q[0] = np.nextafter(q[0], 1.0)
    variants = [
        dataclasses.replace(base, start=q),
        dataclasses.replace(base, goal=np.array([0.0, 0.81])),
        dataclasses.replace(base, start_gamma=np.zeros(len(world.candidates))),
        dataclasses.replace(base, options=Options(controller="paper")),
        dataclasses.replace(base, scene=dataclasses.replace(world.scene, object_mass=world.scene.object_mass + 1.0)),
        dataclasses.replace(base, reach_start=world.q_start),
    ]
    assert len({v.digest() for v in variants} | {base.digest()}) == len(variants) + 1


def _same_after_others(planner, goal, n_others: int, reach=None):
    first = planner.plan_goal(goal, reach=reach)
    for g in others(planner.scene, n_others):
        planner.plan_goal(g, reach=reach)
    again = planner.plan_goal(goal, reach=reach)
    assert again.question == first.question and len(first.question) == 64
    assert answer(again) == answer(first), "the same goal, after others, got another plan"
    return first


def test_a_goal_after_twenty_others_gets_the_same_plan(planner):
    """Before, qpOASES hot-started from whatever the planner solved last: the 40 cm goal after
    eight others differed from itself (issue 23)."""
    goal = planner.scene.object_start + [0.0, 0.40]
    plan = _same_after_others(planner, goal, 20)
    assert plan.feasible


def test_a_goal_routed_by_a_reach_map_gets_the_same_plan(planner):
    """A map built between the goals (its own solver), finished by the first goal that needs a route."""
    builder = ReachMapBuilder(planner.problems, planner.q_start, np.zeros(len(planner.candidates)))
    for _ in range(40):  # part of the map only: the plan finishes it
        builder.step()
    goal = planner.scene.object_start + [0.25, 0.45]  # outside the straight path's reach
    _same_after_others(planner, goal, 5, reach=builder)
    assert builder.done


def test_a_fresh_process_gets_the_same_plan(planner):
    goal = planner.scene.object_start + [0.1, 0.35]
    for g in others(planner.scene, 3):
        planner.plan_goal(g)
    here = planner.plan_goal(goal)
    code = (
        "import numpy as np; from planner.world import load_world; from planner.planning import Planner;"
        "from tests.planner.planning.test_question import answer;"
        f"p = Planner(load_world('paper')).plan_goal(np.array({list(goal)!r}));"
        "print(p.question, answer(p))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True).stdout
    assert out.split() == [here.question, answer(here)]


def test_valkyrie_goal_after_twenty_others_gets_the_same_plan(valkyrie):
    goal = valkyrie.scene.object_start + [0.0, 0.40]
    _same_after_others(valkyrie, goal, 20)
