"""Where the robots of a world start: collision-free poses near the map's starts.

The map's RobotHome objects (else its Docks, else the origin) come first, one robot on
each.  More robots than starts are placed near the last one: first in a queue behind it,
then on rings around it, each pose checked before it is taken:

- the robot's outline touches no wall and no map point;
- its bounding circle keeps clear of every robot placed before it;
- its centre lies within the map's bounds (its walls', points' and starts'), and can be
  seen from the start it queues at (no wall between them), so that a robot is never
  placed outside the building or in another room behind a wall.  A map without a
  RobotHome or Dock has only the origin to start from, and no room to be in sight of.

A map with no room left near its starts is an error that says so, not a robot inside a
wall that can never move.
"""
from __future__ import annotations

import math

import numpy as np

from ..errors import AppellError
from . import geometry as G
from .maps import START_TYPES

#: m between two placed robots' bounding circles
GAP = 0.1
#: rings searched around the last start, each a spacing further out
RINGS = 25
QUEUE = 0.8             # m between robots queued behind the last start (as before)
EMPTY_SPACING = 10.0    # m between the robots of a world without a map


def start_poses(world_map, grid, outline, count: int) -> list[tuple[float, float, float]]:
    """``count`` start poses (x, y, heading) in ``world_map`` for robots of ``outline``
    (K, 2) in their own frame; ``grid`` answers what lies near a place."""
    walled = bool(len(world_map.lines) or len(world_map.points))
    if not walled and not world_map.cairns:
        return [(0.0, -EMPTY_SPACING * i, 0.0) for i in range(count)]
    reach = float(np.hypot(*np.asarray(outline).T).max())
    spacing = 2 * reach + GAP
    starts = world_map.starts()
    # the origin stands in for a map without starts: nothing to be in sight of
    marked = any(c.kind in START_TYPES for c in world_map.cairns)
    x_lo, y_lo, x_hi, y_hi = world_map.bounds() if walled else (-math.inf,) * 2 + (
        math.inf,) * 2
    # the map's own starts are within it, wherever its author put them
    x_lo, x_hi = min([x_lo] + [p[0] for p in starts]), max([x_hi] + [p[0] for p in starts])
    y_lo, y_hi = min([y_lo] + [p[1] for p in starts]), max([y_hi] + [p[1] for p in starts])
    radius = world_map.resolution / 2
    placed: list[tuple[float, float, float]] = []

    def free(pose, anchor) -> bool:
        x, y, _ = pose
        if walled and not (x_lo <= x <= x_hi and y_lo <= y <= y_hi):
            return False
        if any(math.hypot(x - px, y - py) < spacing for px, py, _ in placed):
            return False
        walls = grid.segments_near((x, y), reach)
        points = grid.points_near((x, y), reach + radius)
        if G.polygon_touches(G.placed(outline, pose), walls, points, radius):
            return False
        if marked and anchor is not None and (x, y) != anchor[:2]:
            sight = np.array([[anchor[0], anchor[1], x, y]])
            if G.segments_cross(sight, grid.segments_near(
                    ((x + anchor[0]) / 2, (y + anchor[1]) / 2),
                    math.hypot(x - anchor[0], y - anchor[1]) / 2)):
                return False
        return True

    for i in range(count):
        if i < len(starts) and free(starts[i], None):
            placed.append(starts[i])
            continue
        anchor = starts[min(i, len(starts) - 1)]
        pose = next((p for p in _candidates(anchor, spacing) if free(p, anchor)), None)
        if pose is None:
            raise AppellError(
                f"{world_map.file}: no room for robot {i} of {count} near the start at "
                f"({anchor[0]:g}, {anchor[1]:g}) m: every pose within "
                f"{RINGS * spacing:.1f} m touches a wall, a map point or another robot, "
                "or is out of the start's sight (fewer --robots, or a map with a "
                "RobotHome for each)")
        placed.append(pose)
    return placed


def _candidates(anchor, spacing: float):
    """Poses to try near ``anchor`` (x, y, heading), nearest first: the queue behind
    it, then rings of growing radius, all with the anchor's heading."""
    x, y, theta = anchor
    c, s = math.cos(theta), math.sin(theta)
    for k in range(1, RINGS + 1):
        d = max(k * QUEUE, k * spacing)
        yield x - d * c, y - d * s, theta
    for k in range(1, RINGS + 1):
        r = k * spacing
        n = max(6, int(2 * math.pi * r / spacing))
        for j in range(n):
            a = theta + math.pi + 2 * math.pi * j / n
            yield x + r * math.cos(a), y + r * math.sin(a), theta
