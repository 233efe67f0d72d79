"""Convex polygons on the ground: the support polygon's hull, centroid and inscribed circle."""

from __future__ import annotations

import numpy as np


def hull(points: np.ndarray) -> np.ndarray:
    """The convex hull of 2-D points, counter-clockwise, no repeated or collinear point (Andrew's monotone chain)."""
    pts = sorted(map(tuple, np.round(np.asarray(points, dtype=float), 12)))

    def turn(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list = []
    upper: list = []
    for p in pts:
        while len(lower) >= 2 and turn(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and turn(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def centroid(vertices: np.ndarray) -> np.ndarray:
    """The area centroid of a simple polygon (counter-clockwise)."""
    x, y = vertices[:, 0], vertices[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    area = cross.sum() / 2.0
    return np.array([((x + xn) * cross).sum(), ((y + yn) * cross).sum()]) / (6.0 * area)


def inscribed_radius(vertices: np.ndarray, point: np.ndarray) -> float:
    """m: the distance from a point inside a convex polygon to its nearest edge."""
    a = np.asarray(vertices, dtype=float)
    t = np.roll(a, -1, axis=0) - a
    n = np.column_stack([t[:, 1], -t[:, 0]]) / np.linalg.norm(t, axis=1)[:, None]
    return float(np.min(np.abs(np.sum(n * (np.asarray(point) - a), axis=1))))
