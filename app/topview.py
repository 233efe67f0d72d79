"""The top view of the balance (the paper's Fig. 4, live) as uPlot data: no viser, no physics.

uPlot's aligned mode draws series y(x) over one x array, sorted. A top view is not a
function of x, so each shape is split into x-monotone pieces: the support polygon and
the safe circle into their upper and lower chains, the trails and markers into points.
Every piece gets the indices of its own points in the union of all x; elsewhere its y
is NaN, which uPlot skips (no point, and a line goes on to the next finite one).

Every value comes from the scene file (polygon, centre, r_s) or from the messages
(the ZMP and FZMP of the bridge's states, the preview's planned ZMP); m, in the
product's frame (x to the robot's right, y forward).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

#: the top view's margin around what it shows, as a fraction of its span: the markers' dots stay whole
MARGIN = 0.1
#: m: its ranges are rounded out to this, so a trail that moves a little does not resend the scales
RANGE_STEP = 0.05
#: points per half of the safe circle: its chord sags r(1 − cos(π/2N)), 0.1 mm at r_s = 0.15 m
CIRCLE_POINTS = 32


def chains(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A convex polygon's (N, 2) vertices, in loop order, as two chains with x non-decreasing,
    from its leftmost vertex to its rightmost, one each way round: together its whole outline."""
    v = np.asarray(vertices, float)
    s = int(np.lexsort((v[:, 1], v[:, 0]))[0])  # leftmost, the lowest of those
    loop = np.roll(v, -s, axis=0)
    loop = np.vstack([loop, loop[:1]])  # closed
    k = 1
    while k < len(loop) and loop[k, 0] >= loop[k - 1, 0]:
        k += 1
    return loop[:k], loop[k - 1 :][::-1]


def halves(center: np.ndarray, radius: float, n: int = CIRCLE_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """A circle's upper and lower halves, (n + 1, 2) each, x increasing."""
    a = np.linspace(np.pi, 0.0, n + 1)
    x, y = center[0] + radius * np.cos(a), radius * np.sin(a)
    return np.column_stack([x, center[1] + y]), np.column_stack([x, center[1] - y])


def aligned(pieces: Sequence[np.ndarray]) -> tuple[np.ndarray, ...]:
    """(x, y_1, …, y_n) for uPlot's aligned mode from n pieces of (k_i, 2) points: x the union of
    the pieces' x, sorted stably (a chain's points stay in their order), each y NaN off its piece."""
    pieces = [np.asarray(p, float).reshape(-1, 2) for p in pieces]
    xs = np.concatenate([p[:, 0] for p in pieces])
    order = np.argsort(xs, kind="stable")
    where = np.empty_like(order)
    where[order] = np.arange(len(order))
    ys, start = [], 0
    for p in pieces:
        y = np.full(len(xs), np.nan)
        y[where[start : start + len(p)]] = p[:, 1]
        ys.append(y)
        start += len(p)
    return (xs[order], *ys)


def ranges(pieces: Sequence[np.ndarray]) -> tuple[tuple[float, float], tuple[float, float]]:
    """The x and y ranges (m) that hold every point of the pieces, with MARGIN, equal in span (so a
    metre is as long across as forward, in a square plot) and rounded out to RANGE_STEP."""
    p = np.concatenate([np.asarray(q, float).reshape(-1, 2) for q in pieces])
    p = p[np.all(np.isfinite(p), axis=1)]
    lo, hi = p.min(axis=0), p.max(axis=0)
    half = (1 + MARGIN) * max(hi - lo) / 2
    mid = (lo + hi) / 2
    out = []
    for c in mid:
        a = np.floor((c - half) / RANGE_STEP) * RANGE_STEP
        b = np.ceil((c + half) / RANGE_STEP) * RANGE_STEP
        out.append((float(a), float(b)))
    (x0, x1), (y0, y1) = out
    grow = (x1 - x0) - (y1 - y0)  # rounding can leave them unequal: widen the narrower, on both sides
    if grow > 0:
        y0, y1 = y0 - grow / 2, y1 + grow / 2
    elif grow < 0:
        x0, x1 = x0 + grow / 2, x1 - grow / 2
    return (x0, x1), (y0, y1)


@dataclass(frozen=True)
class Balance:
    """What the top view shows, each (k, 2) m; a piece with no points is drawn as none."""

    polygon: np.ndarray  # the support polygon's vertices, in loop order (the scene file)
    center: np.ndarray  # (2,) the desired ZMP, the safe circle's centre (the scene file)
    radius: float  # r_s (the scene file)
    zmp_trail: np.ndarray
    fzmp_trail: np.ndarray
    zmp: np.ndarray  # (0 or 1, 2): the bridge's latest
    fzmp: np.ndarray
    preview: np.ndarray  # the preview's planned ZMP at each waypoint
    planned: np.ndarray  # (0 or 1, 2): the approved plan's at the bridge's phase, while it executes

    def pieces(self) -> list[np.ndarray]:
        """In the order of SERIES."""
        return [
            *chains(self.polygon),
            *halves(self.center, self.radius),
            self.zmp_trail,
            self.fzmp_trail,
            self.preview,
            self.planned,
            self.zmp,
            self.fzmp,
        ]

    def data(self) -> tuple[np.ndarray, ...]:
        return aligned(self.pieces())

    def ranges(self) -> tuple[tuple[float, float], tuple[float, float]]:
        return ranges(self.pieces())


#: the series of `Balance.pieces`, in its order: (label, kind, colour key); kind "line" or "dots" (size px)
SERIES: tuple[tuple[str, str, str], ...] = (
    ("support polygon", "line", "outline"),
    ("support polygon", "line", "outline"),
    ("safe circle r_s", "line", "zmp"),
    ("safe circle r_s", "line", "zmp"),
    ("ZMP trail", "trail", "zmp"),
    ("FZMP trail", "trail", "fzmp"),
    ("preview's planned ZMP", "trail", "preview"),
    ("planned ZMP now", "ring", "zmp"),
    ("ZMP", "dot", "zmp"),
    ("FZMP", "dot", "fzmp"),
)
