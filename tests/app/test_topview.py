"""The top view's uPlot data: each shape x-monotone, in its place, and nothing invented."""

import numpy as np

from app.topview import SERIES, Balance, aligned, chains, halves, ranges

SQUARE = np.array([[-0.2, -0.1], [0.2, -0.1], [0.2, 0.1], [-0.2, 0.1]])


def _pieces(data) -> list[np.ndarray]:
    """Each series' finite points, (k, 2), in the order uPlot draws them."""
    x = data[0]
    return [np.column_stack([x[np.isfinite(y)], y[np.isfinite(y)]]) for y in data[1:]]


def test_a_polygon_is_two_chains_of_rising_x_that_make_its_outline():
    for start in range(4):  # wherever its loop starts
        a, b = chains(np.roll(SQUARE, start, axis=0))
        assert np.all(np.diff(a[:, 0]) >= 0) and np.all(np.diff(b[:, 0]) >= 0)
        np.testing.assert_array_equal(a[0], b[0])  # both from the leftmost vertex...
        np.testing.assert_array_equal(a[-1], b[-1])  # ...to the rightmost
        edges = {tuple(map(tuple, e)) for c in (a, b) for e in zip(c[:-1], c[1:])}
        loop = {tuple(map(tuple, e)) for e in zip(SQUARE, np.roll(SQUARE, -1, axis=0))}
        assert {tuple(sorted(e)) for e in edges if e[0] != e[1]} == {tuple(sorted(e)) for e in loop}


def test_a_circle_is_two_halves_on_it():
    up, down = halves(np.array([0.05, -0.02]), 0.07)
    for h in (up, down):
        np.testing.assert_allclose(np.hypot(h[:, 0] - 0.05, h[:, 1] + 0.02), 0.07)
        assert np.all(np.diff(h[:, 0]) > 0)
    assert up[:, 1].min() >= -0.02 - 1e-12 and down[:, 1].max() <= -0.02 + 1e-12


def test_aligned_data_keeps_every_point_of_every_piece_in_order():
    trail = np.array([[0.1, 0.0], [-0.1, 0.02], [0.1, 0.04], [0.0, 0.0]])  # back and forth in x
    pieces = [*chains(SQUARE), trail, np.zeros((0, 2)), np.array([[0.0, 0.05]])]
    data = aligned(pieces)
    assert np.all(np.diff(data[0]) >= 0) and len(data) == 1 + len(pieces)
    got = _pieces(data)
    for p, g in zip(pieces[:2], got[:2]):  # the chains: the same points, in the same order
        np.testing.assert_array_equal(p, g)
    # the trail: the same points (uPlot draws its dots in x order; no line joins them)
    assert sorted(map(tuple, got[2])) == sorted(map(tuple, trail))
    assert len(got[3]) == 0 and np.array_equal(got[4], [[0.0, 0.05]])


def test_the_ranges_hold_everything_square():
    (x0, x1), (y0, y1) = ranges([SQUARE, np.array([[0.5, 0.3]])])
    assert x0 <= -0.2 and x1 >= 0.5 and y0 <= -0.1 and y1 >= 0.3
    assert np.isclose(x1 - x0, y1 - y0)


def test_a_balance_draws_the_scene_and_the_messages_values_only():
    zmp, fzmp, planned = np.array([[0.01, 0.02]]), np.array([[0.0, 0.2]]), np.array([[0.02, 0.03]])
    b = Balance(SQUARE, np.zeros(2), 0.07, np.zeros((3, 2)), np.ones((2, 2)), zmp, fzmp, np.zeros((5, 2)), planned)
    got = dict(zip([label for label, _, _ in SERIES], _pieces(b.data())))  # a repeated label: its last piece
    np.testing.assert_array_equal(got["ZMP"], zmp)
    np.testing.assert_array_equal(got["FZMP"], fzmp)
    np.testing.assert_array_equal(got["planned ZMP now"], planned)
    assert len(got["preview's planned ZMP"]) == 5 and len(got["FZMP trail"]) == 2
    np.testing.assert_allclose(np.hypot(*got["safe circle r_s"].T), 0.07)
