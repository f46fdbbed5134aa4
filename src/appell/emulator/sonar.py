"""The sonar ring, emulated: transducers fired in turn, ranges to the world's obstacles.

Like the robot's firmware, the ring fires one transducer every ``cycle`` s in the
robot file's order; each reading waits for the next SIP, which carries every reading
taken since the last (number, range).  Three models of a reading:

* ``echo`` (appell's, the default): the nearest echo strong enough to be heard.  The
  cone of ``beam_width`` is cast as rays; a ray meeting a wall within ``specular_angle``
  of its normal, or the wall's point nearest the transducer lying in the cone (the wave
  meets it head-on there), returns a mirror-like echo, heard from anywhere in range.  A
  wall met more obliquely, at incidence phi, returns only a diffuse echo: real walls are
  rough at the 7 mm wavelength of a 50 kHz sonar, and scatter the sound with intensity
  falling as cos(phi) (Lambert), ``diffuse`` times a mirror's.  With the spreading loss
  1/r^2 and the receiver's threshold set by a head-on wall at ``max_range``, such an echo
  is heard out to max_range sqrt(diffuse cos(phi)): 0.9 m for a wall met at 46 degrees
  (the front transducer of a robot closing on a wall at 14 degrees), 0.3 m at 85.
  This is what lets ARIA's wander, written on real robots, see a wall it approaches
  obliquely.
* ``beam``: the same cone, mirror-like echoes only (``diffuse`` = 0): the specular
  failure of ultrasonic sensors on smooth walls (a robot facing a wall at a shallow
  angle sees nothing), a stricter world than most buildings.
* ``axis`` (MobileSim's): the nearest obstacle on the transducer's axis, whatever the
  angle at which the axis meets it.

Obstacle points are small cylinders, which always echo toward the transducer.

Readings are clamped to [min_range, max_range]; no echo reads max_range (as
MobileSim).  Noise: Gaussian with standard deviation ``noise``, from a generator
seeded per robot, so a run is reproducible.
"""
from __future__ import annotations

import math

import numpy as np

from . import geometry as G

#: Rays across the cone of the beam model (odd: one on the axis).
BEAM_RAYS = 15


class SonarRing:
    """One robot's sonar: ``spec`` an :class:`appell.robots.aria.SonarSpec`."""

    def __init__(self, spec, seed: int = 0, phase: float = 0.0):
        """``phase`` (s): when the first transducer fires; the world staggers its robots'
        rings so that they do not all fire in the same physics step."""
        self.spec = spec
        self.enabled = True
        self.rng = np.random.default_rng(seed)
        self.next_unit = 0
        self.next_time = phase
        self.pending: list[tuple[int, float]] = []
        self.latest = [math.nan] * len(spec.units)      # each transducer's last range
        #: each transducer's last echo as a segment in the world, from where the
        #: transducer was when it fired to its reading (x0, y0, x1, y1); None: no echo
        self.beams: list[tuple[float, float, float, float] | None] = [None] * len(spec.units)
        half = spec.beam_width / 2
        self.offsets = np.linspace(-half, half, BEAM_RAYS)

    def enable(self, on: bool, now: float) -> None:
        """SONAR 1 / 0: firing resumes from the next transducer in turn."""
        if on and not self.enabled:
            self.next_time = now
        self.enabled = bool(on)
        if not on:
            self.pending.clear()

    def update(self, now: float, pose, walls, points, radius: float) -> None:
        """Fire every transducer due by ``now`` from ``pose`` (x, y, theta)."""
        if not self.enabled:
            return
        while self.next_time <= now:
            unit = self.next_unit
            self.latest[unit] = reading = self.reading(unit, pose, walls, points, radius)
            self.beams[unit] = self.beam(unit, pose, reading)
            self.pending.append((unit, reading))
            self.next_unit = (unit + 1) % len(self.spec.units)
            self.next_time += self.spec.cycle
            if len(self.pending) > 4 * len(self.spec.units):   # nobody reads: keep the last
                del self.pending[:len(self.spec.units)]

    def take(self) -> list[tuple[int, float]]:
        """The readings since the last call (for a SIP), oldest first."""
        out, self.pending = self.pending, []
        return out

    def origin(self, unit: int, pose) -> tuple[np.ndarray, float]:
        x, y, theta = pose
        ux, uy, heading = self.spec.units[unit]
        c, s = math.cos(theta), math.sin(theta)
        return np.array([x + c * ux - s * uy, y + s * ux + c * uy]), theta + heading

    def beam(self, unit: int, pose, reading: float):
        """The echo ``reading`` of ``unit`` fired at ``pose`` as a segment in the world
        (x0, y0, x1, y1), or None for no echo (a reading of max range)."""
        if not reading < self.spec.max_range:
            return None
        (x, y), axis = self.origin(unit, pose)
        return (float(x), float(y), float(x + reading * math.cos(axis)),
                float(y + reading * math.sin(axis)))

    def reading(self, unit: int, pose, walls, points, radius: float) -> float:
        """One range, m: noise added, clamped to [min_range, max_range]."""
        origin, axis = self.origin(unit, pose)
        spec = self.spec
        walls = G.near(walls, origin, spec.max_range)
        if len(points):
            points = points[np.hypot(*(points - origin).T) <= spec.max_range + radius]
        if spec.model == "axis":
            exact = axis_range(origin, axis, walls, points, radius)
        else:
            exact = cone_range(origin, axis, walls, points, radius, spec, self.offsets,
                               spec.diffuse if spec.model == "echo" else 0.0)
        if exact < spec.max_range and spec.noise > 0:
            exact += spec.noise * self.rng.standard_normal()
        return float(min(max(exact, spec.min_range), spec.max_range))


def axis_range(origin, axis, walls, points, radius) -> float:
    """MobileSim's model: the nearest obstacle on the axis (inf if none)."""
    d = np.array([[math.cos(axis), math.sin(axis)]])
    hits = np.concatenate([G.ray_segment_hits(origin, d, walls).ravel(),
                           G.ray_circle_hits(origin, d, points, radius).ravel(), [np.inf]])
    return float(hits.min())


def cone_range(origin, axis, walls, points, radius, spec, offsets,
               diffuse: float = 0.0) -> float:
    """The nearest echo heard within the cone (inf if none), the echo model with this
    diffuse reflectivity (0: the beam model): see the module docstring."""
    half = spec.beam_width / 2
    best = np.inf
    if len(walls):
        foot = G.closest_points(origin, walls)
        rel = foot - origin
        dist = np.hypot(*rel.T)
        off_axis = np.abs(np.angle(np.exp(1j * (np.arctan2(rel[:, 1], rel[:, 0]) - axis))))
        head_on = dist[(off_axis <= half) & (dist > 0)]
        if head_on.size:
            best = float(head_on.min())
        angles = axis + offsets
        rays = np.column_stack([np.cos(angles), np.sin(angles)])
        t = G.ray_segment_hits(origin, rays, walls)                  # (R, L)
        e = walls[:, 2:] - walls[:, :2]
        normal = np.column_stack([-e[:, 1], e[:, 0]]) / np.hypot(*e.T)[:, None]
        incidence = np.abs(rays @ normal.T)                          # cos of the angle
        mirror = incidence >= math.cos(spec.specular_angle)
        heard = spec.max_range * np.sqrt(diffuse * incidence)        # a diffuse echo's
        t = np.where(mirror | (t <= heard), t, np.inf)
        best = min(best, float(t.min()) if t.size else np.inf)
    if len(points):
        rel = points - origin
        off_axis = np.abs(np.angle(np.exp(1j * (np.arctan2(rel[:, 1], rel[:, 0]) - axis))))
        dist = np.hypot(*rel.T) - radius
        seen = dist[off_axis <= half + np.arcsin(np.minimum(1, radius / np.maximum(
            np.hypot(*rel.T), radius)))]
        if seen.size:
            best = min(best, float(seen.min()))
    return best
