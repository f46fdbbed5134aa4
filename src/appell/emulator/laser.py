"""A scanning laser, emulated: what ARIA's ArSimulatedLaser asks a simulator for.

The client sets the scan (start and end angle, increment; ARIA's SRISim commands 36,
37, 38) and switches it on (35: 1 plain packets with the pose, 2 extended ones);
after every SIP the emulator sends the whole scan, ray-cast from the laser's pose
on the robot against the map's walls and points and the other robots.  Reading k
is at start + k increment (counter-clockwise, from the laser's axis); no echo
within ``max_range`` reads ``max_range``.  Noise: Gaussian, seeded per robot.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import geometry as G

MAX_READINGS = 1000


@dataclass
class ScanSettings:
    """One connection's laser: on or off, packet kind, the scan's angles (rad)."""
    on: bool = False
    extended: bool = True
    start: float = -math.pi / 2
    end: float = math.pi / 2
    increment: float = math.radians(1)

    def angles(self) -> np.ndarray:
        lo, hi = min(self.start, self.end), max(self.start, self.end)
        n = min(MAX_READINGS, int(math.floor((hi - lo) / self.increment + 1e-9)) + 1)
        return lo + self.increment * np.arange(n)


class Laser:
    """One robot's laser: ``spec`` an :class:`appell.robots.aria.LaserSpec`."""

    def __init__(self, spec, seed: int = 0):
        self.spec = spec
        self.rng = np.random.default_rng(seed)

    def settings(self) -> ScanSettings:
        s = self.spec
        return ScanSettings(start=s.start, end=s.end, increment=s.increment)

    def scan(self, pose, angles, walls, points, radius: float) -> np.ndarray:
        """Ranges (m) at the laser's ``angles`` from the robot's pose (x, y, theta)."""
        origin, rays = self.rays(pose, angles)
        walls = G.near(walls, origin, self.spec.max_range)
        return self.readings(nearest_hits(origin, rays, walls, points, radius))

    def rays(self, pose, angles) -> tuple[np.ndarray, np.ndarray]:
        """The laser's position in the world and its rays' unit directions (R, 2)."""
        x, y, theta = pose
        s = self.spec
        c, si = math.cos(theta), math.sin(theta)
        origin = np.array([x + c * s.x - si * s.y, y + si * s.x + c * s.y])
        a = theta + s.heading + np.asarray(angles)
        return origin, np.column_stack([np.cos(a), np.sin(a)])

    def readings(self, ranges: np.ndarray) -> np.ndarray:
        """What the laser reads of the true distances ``ranges`` (inf: no echo): its noise
        on an echo within range, ``max_range`` where there is none."""
        s = self.spec
        seen = ranges < s.max_range
        ranges = np.array(ranges, dtype=float)
        if s.noise > 0:
            ranges[seen] += s.noise * self.rng.standard_normal(int(seen.sum()))
        return np.clip(np.where(seen, ranges, s.max_range), 0.0, s.max_range)


def nearest_hits(origin, rays, walls, points, radius: float) -> np.ndarray:
    """Distance along each ray to the nearest wall or point circle (inf where none)."""
    hits = [G.ray_segment_hits(origin, rays, walls), np.full((len(rays), 1), np.inf)]
    if len(points):
        hits.append(G.ray_circle_hits(origin, rays, points, radius))
    return np.concatenate(hits, axis=1).min(axis=1)
