"""The ZMP with the supports that touch (`Checker.held`), and the stream between a path's points (`between`)."""

import numpy as np
import pytest

from planner.nlp import Options
from planner.physics import CONTACT_TOLERANCE
from planner.planning import Planner, between
from tests.planners import fresh


@pytest.fixture(scope="module")
def leaning(valkyrie_planner):
    """Valkyrie's plan 12 cm forward as planned waypoint by waypoint (not bridged), and its first waypoint that leans."""
    valkyrie = fresh(valkyrie_planner)
    valkyrie.bridged = lambda plan, truncate=True: plan  # the planner as it was before it checked its stream
    try:
        raw = valkyrie.plan_goal(valkyrie.scene.object_start + [0.0, 0.12])
    finally:
        del valkyrie.bridged
    k = next(i for i, w in enumerate(raw.waypoints) if w.gamma.max() > 1.0)
    return raw, k


def test_held_is_the_full_evaluations_zmp_where_the_supports_touch(valkyrie, leaning, world):
    # a planner of its own: the shared one's next plans would start from this plan's QP hot-starts
    paper = Planner(world, Options(solver="sqp"))
    for checker, plan in ((valkyrie.checker, leaning[0]), (paper.checker, paper.plan())):
        for w in plan.waypoints:
            zmp, lost = checker.held(w.q, w.gamma)
            np.testing.assert_allclose(zmp, w.evaluation.zmp, atol=1e-12)
            assert not lost.any()


def test_a_support_off_its_rim_carries_nothing(valkyrie, leaning):
    """The leaning waypoint's forces asked of the configuration before it, whose forearms are still off their rims."""
    plan, k = leaning
    before, lean = plan.waypoints[k - 1], plan.waypoints[k]
    phi = np.array([c.phi for c in before.evaluation.contacts])
    far = (lean.gamma > 1.0) & (phi > CONTACT_TOLERANCE)
    assert far.any(), phi
    zmp, lost = valkyrie.checker.held(before.q, lean.gamma)
    np.testing.assert_array_equal(lost, far)
    unloaded = valkyrie.checker.evaluate(before.q, np.where(far, 0.0, lean.gamma), np.zeros(2))
    np.testing.assert_allclose(zmp, unloaded.zmp, atol=1e-12)


def test_between_finds_a_force_planned_before_its_link_touches(valkyrie, leaning):
    """Between the waypoint before the lean and the lean, the force is interpolated in while the
    forearms are still off their rims: the bar's load stays on the feet, and the ZMP leaves r_s."""
    plan, k = leaning
    scene = valkyrie.scene
    path, gamma = plan.points
    gap = between(valkyrie.checker, path, gamma, scene.safe_radius)
    assert gap is not None and gap.segment == k and k < gap.phase < k + 1 and gap.zmp > scene.safe_radius
    assert gap.missing and "outside" in gap.words(scene.safe_radius) and "not there" in gap.words(scene.safe_radius)
    # the points themselves are inside: only the stream between them is not
    assert all(np.linalg.norm(w.evaluation.zmp - scene.zmp_desired) <= scene.safe_radius for w in plan.waypoints)
    # bridged, the same goal's plan has no gap
    bridged = valkyrie.bridged(plan)
    assert bridged.feasible and len(bridged.waypoints) > len(plan.waypoints)
    assert between(valkyrie.checker, *bridged.points, scene.safe_radius) is None


def test_held_along_a_stream_is_held_at_each_of_its_points(valkyrie, leaning):
    """One batch over the stream into the lean, as `between` checks it, against one call per point:
    the same ZMPs and the same lost supports, loaded rims and unloaded ones alike."""
    plan, k = leaning
    path, gamma = plan.points
    phases = np.linspace(k - 1, k + 1, 23)
    qs = np.array([(1 - p % 1) * path[int(p)] + (p % 1) * path[min(int(p) + 1, len(path) - 1)] for p in phases])
    gs = np.array([(1 - p % 1) * gamma[int(p)] + (p % 1) * gamma[min(int(p) + 1, len(gamma) - 1)] for p in phases])
    zmps, lost = valkyrie.checker.held_along(qs, gs)
    assert lost.any() and not lost.all()  # the stream both loses and keeps its supports
    for q, g, zmp, gone in zip(qs, gs, zmps, lost):
        one, one_lost = valkyrie.checker.held(q, g)
        np.testing.assert_allclose(zmp, one, atol=1e-12)
        np.testing.assert_array_equal(gone, one_lost)
