import numpy as np
import pytest

from planner.planning import FIRST_SEGMENT_MIN, interpolate, phase_at, segment_times


def test_the_first_segment_is_as_long_as_its_move():
    qs = np.array([[0.0, 0.0], [0.01, 0.0], [0.11, 0.0], [0.21, 0.05]])  # start, then 3 waypoints 0.1 rad apart
    d = segment_times(qs, 0.5)
    np.testing.assert_allclose(d, [0.05, 0.5, 0.5])
    still = segment_times(np.array([[0.0], [0.0], [0.1]]), 0.5)
    assert still[0] == pytest.approx(0.5 * FIRST_SEGMENT_MIN)


def test_phase_runs_through_each_segment_in_its_time():
    d = np.array([0.1, 0.5, 0.5])
    assert phase_at(0.0, d) == 0.0
    assert phase_at(0.05, d) == pytest.approx(0.5)
    assert phase_at(0.1, d) == pytest.approx(1.0)
    assert phase_at(0.35, d) == pytest.approx(1.5)
    assert phase_at(1.1, d) == 3.0 and phase_at(5.0, d) == 3.0


def test_interpolation_is_linear_between_path_points():
    qs = np.array([[0.0], [1.0], [3.0]])
    assert interpolate(qs, 0.25)[0] == 0.25 and interpolate(qs, 1.5)[0] == 2.0 and interpolate(qs, 2.0)[0] == 3.0
