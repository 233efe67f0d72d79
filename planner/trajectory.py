"""The approved path in time: [start_q, waypoint 0, …], linear between its points.

One interpolator for everyone who reads the path at a phase: the planner's stream
computes its commands with it, and the bridge checks them against it.
"""

from __future__ import annotations

import numpy as np

#: the first segment (measured start → waypoint 0) takes at least this share of segment_s
FIRST_SEGMENT_MIN = 0.05


def segment_times(qs: np.ndarray, segment_s: float) -> np.ndarray:
    """Each segment's duration (s) along the path [start_q, waypoint 0, …]: segment_s per waypoint
    step, and the first (from the measured start to waypoint 0, usually a tiny move) in
    proportion to its largest joint step."""
    steps = np.max(np.abs(np.diff(qs, axis=0)), axis=1)
    ref = np.max(steps[1:]) if len(steps) > 1 and np.max(steps[1:]) > 0 else max(steps[0], 1e-9)
    d = np.full(len(steps), segment_s)
    d[0] = segment_s * float(np.clip(steps[0] / ref, FIRST_SEGMENT_MIN, 1.0))
    return d


def phase_at(t: float, durations: np.ndarray) -> float:
    """The phase (fractional path index) at time t (s), given each segment's duration."""
    # python floats, not numpy: the bridge asks this of every command, and for a dozen
    # segments numpy's per-call overhead is most of the time (8 µs against 1.5)
    end = 0.0
    for k, d in enumerate(durations.tolist()):
        start, end = end, end + d
        if t < end:
            return k + (t - start) / d
    return float(len(durations))


def interpolate(values: np.ndarray, phase: float) -> np.ndarray:
    """values (points × m) at a phase, linear between points: 0 is the first point, k the k-th."""
    k = min(int(np.floor(phase)), len(values) - 2)
    s = phase - k
    return (1.0 - s) * values[k] + s * values[k + 1]


def stream_phase(seq: int, rate_hz: float, durations: np.ndarray) -> float:
    """The phase of command seq of a stream at rate_hz: where the path is seq / rate_hz s after the start.

    The planner streams by it and the bridge checks by it: the same arithmetic, so the
    same float.
    """
    return min(phase_at(seq * (1.0 / rate_hz), durations), float(len(durations)))


def stream_length(rate_hz: float, durations: np.ndarray) -> int:
    """The seq of a stream's last command: the first at or past the path's end."""
    return int(np.ceil(float(np.sum(durations)) * rate_hz))
