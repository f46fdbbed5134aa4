"""Plane geometry of the emulated world: rays, segments, circles and outlines (SI, numpy).

Walls are segments (x1, y1, x2, y2); obstacle points are circles of a small radius;
a robot's outline is a polygon in its own frame, placed at its pose.  The functions
are vectorized over rays and obstacles and take no decisions of their own.
"""
from __future__ import annotations

import math

import numpy as np


def _cross(ax, ay, bx, by):
    return ax * by - ay * bx


def ray_segment_hits(origin, directions, segments) -> np.ndarray:
    """Distance along each unit ray to each segment: shape (R, L), inf where it misses.

    origin (2,), directions (R, 2) unit vectors, segments (L, 4).
    """
    directions = np.atleast_2d(directions)
    if not len(segments):
        return np.full((len(directions), 0), np.inf)
    ax, ay = segments[:, 0] - origin[0], segments[:, 1] - origin[1]
    ex, ey = segments[:, 2] - segments[:, 0], segments[:, 3] - segments[:, 1]
    dx, dy = directions[:, :1], directions[:, 1:]
    denom = _cross(dx, dy, ex, ey)                           # (R, L)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = _cross(ax, ay, ex, ey) / denom
        s = _cross(ax, ay, dx, dy) / denom
    hit = (denom != 0) & (t >= 0) & (s >= 0) & (s <= 1)
    return np.where(hit, t, np.inf)


def ray_circle_hits(origin, directions, centers, radius: float) -> np.ndarray:
    """Distance along each unit ray to each circle's near side: (R, P), inf where it misses."""
    directions = np.atleast_2d(directions)
    if not len(centers):
        return np.full((len(directions), 0), np.inf)
    cx, cy = centers[:, 0] - origin[0], centers[:, 1] - origin[1]
    along = directions[:, :1] * cx + directions[:, 1:] * cy             # (R, P)
    across2 = cx**2 + cy**2 - along**2
    inside = radius**2 - across2
    with np.errstate(invalid="ignore"):
        t = along - np.sqrt(inside)
    return np.where((inside >= 0) & (t >= 0), t, np.inf)


def closest_points(origin, segments) -> np.ndarray:
    """The point of each segment closest to ``origin``: (L, 2)."""
    a, b = segments[:, :2], segments[:, 2:]
    e = b - a
    length2 = np.einsum("ij,ij->i", e, e)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.einsum("ij,ij->i", origin - a, e) / length2
    s = np.clip(np.nan_to_num(s), 0.0, 1.0)
    return a + s[:, None] * e


def distances(points, segments) -> np.ndarray:
    """The distance from each point (P, 2) to each segment (L, 4): (P, L)."""
    ax, ay = segments[:, 0], segments[:, 1]
    ex, ey = segments[:, 2] - ax, segments[:, 3] - ay
    rx, ry = points[:, :1] - ax, points[:, 1:] - ay
    length2 = ex * ex + ey * ey
    # the foot's place along each segment, clipped to it (a zero-length one: its point)
    s = np.clip((rx * ex + ry * ey) / np.where(length2 > 0, length2, 1.0), 0.0, 1.0)
    return np.hypot(rx - s * ex, ry - s * ey)


def near(segments, center, reach: float) -> np.ndarray:
    """The segments that come within ``reach`` of ``center`` (a cheap bounding-box test
    first, then the exact distance)."""
    if not len(segments):
        return segments
    x0 = np.minimum(segments[:, 0], segments[:, 2])
    x1 = np.maximum(segments[:, 0], segments[:, 2])
    y0 = np.minimum(segments[:, 1], segments[:, 3])
    y1 = np.maximum(segments[:, 1], segments[:, 3])
    box = ((x0 <= center[0] + reach) & (x1 >= center[0] - reach)
           & (y0 <= center[1] + reach) & (y1 >= center[1] - reach))
    candidates = segments[box]
    d = np.hypot(*(closest_points(np.asarray(center, float), candidates) - center).T)
    return candidates[d <= reach]


def placed(outline, pose) -> np.ndarray:
    """The outline's vertices (K, 2), given in the robot's frame, at pose (x, y, theta);
    for poses (N, 3), every robot's at once: (N, K, 2)."""
    pose = np.asarray(pose, dtype=float)
    x, y, theta = (pose[..., k, None] for k in range(3))
    c, s = np.cos(theta), np.sin(theta)
    return np.stack([x + c * outline[:, 0] - s * outline[:, 1],
                     y + s * outline[:, 0] + c * outline[:, 1]], axis=-1)


def edges(polygon) -> np.ndarray:
    """The closed polygon's edges as segments: (K, 4); for polygons (N, K, 2), (N, K, 4)."""
    return np.concatenate([polygon, np.roll(polygon, -1, axis=-2)], axis=-1)


def segments_cross(first, second) -> bool:
    """Does any segment of ``first`` (N, 4) touch any of ``second`` (M, 4)?"""
    if not len(first) or not len(second):
        return False
    p, r = first[:, None, :2], first[:, None, 2:] - first[:, None, :2]
    q, s = second[None, :, :2], second[None, :, 2:] - second[None, :, :2]
    qp = q - p
    denom = _cross(r[..., 0], r[..., 1], s[..., 0], s[..., 1])
    t_num = _cross(qp[..., 0], qp[..., 1], s[..., 0], s[..., 1])
    u_num = _cross(qp[..., 0], qp[..., 1], r[..., 0], r[..., 1])
    with np.errstate(divide="ignore", invalid="ignore"):
        t, u = t_num / denom, u_num / denom
    proper = (denom != 0) & (t >= 0) & (t <= 1) & (u >= 0) & (u <= 1)
    # parallel and overlapping (collinear): treated as touching
    collinear = (denom == 0) & (t_num == 0)
    if np.any(collinear):
        rr = np.einsum("...i,...i->...", r, r)
        with np.errstate(divide="ignore", invalid="ignore"):
            t0 = np.einsum("...i,...i->...", qp, r) / rr
            t1 = t0 + np.einsum("...i,...i->...", s, r) / rr
        overlap = (np.maximum(t0, t1) >= 0) & (np.minimum(t0, t1) <= 1)
        proper |= collinear & overlap
    return bool(np.any(proper))


def inside(polygon, points) -> np.ndarray:
    """Which points (P, 2) lie inside the polygon (K, 2) (even-odd rule)."""
    if not len(points):
        return np.zeros(0, dtype=bool)
    x, y = points[:, 0:1], points[:, 1:2]
    a, b = polygon, np.roll(polygon, -1, axis=0)
    straddle = (a[:, 1] > y) != (b[:, 1] > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        cross_x = a[:, 0] + (y - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
    return np.count_nonzero(straddle & (x < cross_x), axis=1) % 2 == 1


def polygon_touches(polygon, segments, circles=None, radius: float = 0.0) -> bool:
    """Does the polygon (K, 2) overlap any segment (L, 4) or circle (P, 2) of ``radius``?"""
    if len(segments) and (segments_cross(edges(polygon), segments)
                          or np.any(inside(polygon, segments[:, :2]))):
        return True
    if circles is not None and len(circles):
        if np.any(inside(polygon, circles)):
            return True
        if np.any(distances(circles, edges(polygon)) <= radius):
            return True
    return False


def compose(a, b) -> tuple[float, float, float]:
    """The pose ``b`` (x, y, theta), given in the frame of pose ``a``, in a's parent frame."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return (a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], a[2] + b[2])


def frame_origin(pose, reading) -> tuple[float, float, float]:
    """The frame in which a robot at ``pose`` reads ``reading`` (both x, y, theta): the
    origin o with compose(o, reading) == pose (where odometry's (0, 0, 0) lies)."""
    theta = pose[2] - reading[2]
    c, s = math.cos(theta), math.sin(theta)
    return (pose[0] - c * reading[0] + s * reading[1],
            pose[1] - s * reading[0] - c * reading[1], theta)
