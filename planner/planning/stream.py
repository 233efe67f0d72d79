"""The approved path in time: [start_q, waypoint 0, …], linear between its points.

One interpolator for everyone who reads the path at a phase: the planner's stream
computes its commands with it, and the bridge checks them against it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.physics import Checker

#: points checked inside each segment of a path (`between`), besides its ends: fewer let a
#: forearm's lift off its rim past CONTACT_TOLERANCE fall between two (Valkyrie, 12 cm forward)
SEGMENT_SAMPLES = 9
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


@dataclass(frozen=True)
class Gap:
    """Where the stream between two checked points of a path leaves the safe circle.

    Attributes:
        segment: i: between the path's points i and i + 1 ([start, waypoint 0, …]).
        phase: where in the path, i + s with s in (0, 1).
        zmp: m, the ZMP's distance from the centre there, with only the supports that touch.
        missing: the candidates whose planned force is not there: their link is farther
            than CONTACT_TOLERANCE from its edge or rim.
    """

    segment: int
    phase: float
    zmp: float
    missing: tuple[str, ...]

    def words(self, limit: float) -> str:
        lost = f"; the force planned on {', '.join(self.missing)} is not there, its link not yet touching" if self.missing else ""
        return (
            f"between points {self.segment} and {self.segment + 1} of the path (phase {self.phase:.2f}) the ZMP is "
            f"{self.zmp:.4f} m from the centre, outside {limit:.4f} m{lost}"
        )


def between(
    checker: Checker, path: np.ndarray, gamma: np.ndarray, limit: float, samples: int = SEGMENT_SAMPLES, first: int = 0
) -> Gap | None:
    """The first point inside a segment of the path (from segment `first` on) where the ZMP leaves `limit` (m), or None.

    The stream interpolates q and γ linearly between the checked points (`interpolate`).
    Inside a segment a support whose link is not within CONTACT_TOLERANCE of its edge or rim
    carries nothing, whatever γ the interpolation asks : the ZMP there is Eqs. 1-2 with the
    supports that touch. A segment that engages a support while the bar moves on can leave
    the circle between two points that are each inside it (Valkyrie's first lean, 3.7 mm out),
    and so can one whose forearm slides along a round rim: joint-space interpolation lifts
    it off the rim between two points that touch it.
    """
    path, gamma = np.asarray(path, float), np.asarray(gamma, float)
    names = [c.name for c in checker.candidates]
    phases = [i + s for i in range(first, len(path) - 1) for s in np.arange(1, samples + 1) / (samples + 1)]
    if not phases:
        return None
    # all at once: a feasible plan is checked to its end anyway, and one batch costs less than a call per point
    zmps, lost = checker.held_along(
        np.array([interpolate(path, ph) for ph in phases]), np.array([interpolate(gamma, ph) for ph in phases])
    )
    distance = np.linalg.norm(zmps - checker.scene.zmp_desired, axis=1)
    out = np.flatnonzero(distance > limit)
    if not len(out):
        return None
    j = int(out[0])
    return Gap(int(phases[j]), float(phases[j]), float(distance[j]), tuple(n for n, a in zip(names, lost[j]) if a))
