"""Reference planar paths of a robot's reference point, with exact derivatives.

A path is a function of time r(t) = (x(t), y(t)) in metres and seconds.
``derivatives(t)`` returns r, r', r'' and r''' stacked in an array of shape
(4, len(t), 2).  ``flat_outputs`` turns them into the flat outputs of a
differential drive: heading beta = atan2(y', x'), speed v = |r'|, turn rate
omega = (x'y'' - y'x'') / v**2 and its derivative, which needs the jerk r'''.
"""
from __future__ import annotations

import inspect
import os
import warnings
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import BSpline, make_interp_spline
from scipy.sparse import block_diag, csr_array, vstack
from scipy.sparse.linalg import spsolve

from ..errors import AppellError

#: Below this speed (m/s) the heading of a differential drive is undefined.
MIN_SPEED = 1e-6


def _times(t) -> np.ndarray:
    return np.atleast_1d(np.asarray(t, dtype=float))


def _positive(name: str, value: float) -> float:
    value = float(value)
    if not np.isfinite(value) or value <= 0:
        raise AppellError(f"{name} must be a positive number, got {value:g}")
    return value


class PlanarPath(ABC):
    """A planar path r(t) of the reference point, defined for 0 <= t <= duration."""

    duration: float

    @abstractmethod
    def derivatives(self, t) -> np.ndarray:
        """Position, velocity, acceleration and jerk at times t: shape (4, len(t), 2)."""

    def position(self, t) -> np.ndarray:
        """Position (x, y) at times t: shape (len(t), 2)."""
        return self.derivatives(t)[0]

    def rest_ends(self) -> tuple:
        """The ends at which the path is at rest by design (RestEnd; none by default)."""
        return ()


@dataclass(frozen=True)
class Facing(PlanarPath):
    """A path whose heading is its own: beta(t) = start + rate t whatever the direction
    of travel.  Only a holonomic base (Campion type (3,0)) can follow one: it strafes and
    turns at once; for any other robot the rolling constraints forbid it (inverse
    dynamics says so)."""
    path: PlanarPath
    start: float = 0.0
    rate: float = 0.0

    @property
    def duration(self) -> float:
        return self.path.duration

    def derivatives(self, t) -> np.ndarray:
        return self.path.derivatives(t)

    def rest_ends(self) -> tuple:
        return self.path.rest_ends()

    def heading(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(beta, beta', beta'') at times t."""
        t = _times(t)
        return self.start + self.rate * t, np.full(len(t), self.rate), np.zeros(len(t))


def facing(path: PlanarPath, start: float = 0.0, rate: float = 0.0) -> Facing:
    """``path`` with the heading held at ``start`` rad and turned at ``rate`` rad/s."""
    start, rate = float(start), float(rate)
    if not (np.isfinite(start) and np.isfinite(rate)):
        raise AppellError(f"a heading and its rate must be finite, got {start:g}, {rate:g}")
    return Facing(path, start, rate)


# ---------------------------------------------------------------- closed forms

def _rotating(t, amplitude, rate, phase):
    """k-th derivatives (k = 0..3) of amplitude * sin(rate t + phase): shape (4, len(t)).

    d^k/dt^k sin(w t + p) = w^k sin(w t + p + k pi/2).
    """
    k = np.arange(4)[:, None]
    return amplitude * rate**k * np.sin(rate * t + phase + k * np.pi / 2)


@dataclass(frozen=True)
class Line(PlanarPath):
    """Straight line at constant speed: r(t) = start + speed t (cos heading, sin heading)."""

    speed: float
    heading: float
    start: tuple[float, float]
    duration: float

    def derivatives(self, t) -> np.ndarray:
        t = _times(t)
        u = np.array([np.cos(self.heading), np.sin(self.heading)])
        d = np.zeros((4, t.size, 2))
        d[0] = np.asarray(self.start, float) + self.speed * t[:, None] * u
        d[1] = self.speed * u
        return d


@dataclass(frozen=True)
class Circle(PlanarPath):
    """Counter-clockwise circle: r(t) = center + R (cos theta, sin theta), theta = -pi/2 + (v/R) t.

    It starts directly below its centre, heading +x.
    """

    radius: float
    speed: float
    center: tuple[float, float]
    duration: float

    def derivatives(self, t) -> np.ndarray:
        t = _times(t)
        rate = self.speed / self.radius
        x = _rotating(t, self.radius, rate, 0.0)           # R cos(theta) = R sin(theta + pi/2)
        y = _rotating(t, self.radius, rate, -np.pi / 2)    # R sin(theta)
        d = np.stack([x, y], axis=-1)
        d[0] += np.asarray(self.center, float)
        return d


@dataclass(frozen=True)
class FigureEight(PlanarPath):
    """Lemniscate of Gerono: x = a sin(w t), y = (a/2) sin(2 w t), w = 2 pi / period.

    It starts at the origin (its crossing point) heading pi/4 and is closed
    after one period.  Its squared speed is (a w)**2 (cos**2 wt + cos**2 2wt),
    and cos wt and cos 2wt never vanish together, so the speed never vanishes:
    it lies between a w sqrt(7)/4 (at cos**2 wt = 3/8) and a w sqrt(2).  Its
    smallest radius of curvature is about 0.2088 a (at |sin wt| = 0.7833,
    the shoulders of the lobes); at the tips x = +-a it is a.
    """

    size: float
    period: float

    @property
    def duration(self) -> float:
        return self.period

    @property
    def rate(self) -> float:
        return 2 * np.pi / self.period

    @property
    def min_speed(self) -> float:
        return self.size * self.rate * np.sqrt(7) / 4

    @property
    def max_speed(self) -> float:
        return self.size * self.rate * np.sqrt(2)

    @property
    def min_curvature_radius(self) -> float:
        return 0.2087556544508869 * self.size

    def derivatives(self, t) -> np.ndarray:
        t = _times(t)
        x = _rotating(t, self.size, self.rate, 0.0)
        y = _rotating(t, self.size / 2, 2 * self.rate, 0.0)
        return np.stack([x, y], axis=-1)


def line(speed: float = 0.3, heading: float = 0.0, start=(0.0, 0.0),
         duration: float = 10.0) -> Line:
    """Straight line from ``start`` (m) at ``speed`` (m/s) along ``heading`` (rad)."""
    return Line(_positive("line speed", speed), float(heading),
                (float(start[0]), float(start[1])), _positive("line duration", duration))


def circle(radius: float = 0.5, speed: float = 0.2, center=None,
           duration: float | None = None) -> Circle:
    """Counter-clockwise circle of ``radius`` (m) at ``speed`` (m/s).

    Without ``center`` the circle is centred at (0, radius): it starts at the
    origin heading +x.  With a ``center`` it starts directly below it, heading
    +x.  ``duration`` defaults to one lap, 2 pi radius / speed.
    """
    radius = _positive("circle radius", radius)
    speed = _positive("circle speed", speed)
    center = (0.0, radius) if center is None else (float(center[0]), float(center[1]))
    lap = 2 * np.pi * radius / speed
    duration = lap if duration is None else _positive("circle duration", duration)
    return Circle(radius, speed, center, duration)


def figure_eight(size: float = 1.0, period: float = 20.0) -> FigureEight:
    """Lemniscate of Gerono of half-width ``size`` (m) run once every ``period`` (s).

    See FigureEight for its speed bounds and smallest radius of curvature.
    """
    return FigureEight(_positive("figure-eight size", size),
                       _positive("figure-eight period", period))


# ------------------------------------------------------------------ waypoints

QUINTIC_POINTS = 6
QUINTIC = 5
#: How a waypoint spline ends: "moving" (zero jerk, the default) or "rest".
ENDS = ("moving", "rest")
#: Zero 3rd and 4th derivatives at both ends: the "natural" quintic spline.
_NATURAL = ([(3, [0.0, 0.0]), (4, [0.0, 0.0])], [(3, [0.0, 0.0]), (4, [0.0, 0.0])])


@dataclass(frozen=True)
class RestEnd:
    """An end of a path where it is at rest, straight: r' = 0, r''' = 0, r'' = alpha d.

    ``time`` is the end's path time, ``side`` +1 at the start and -1 at the end
    (the sign of t - time inside the path), ``reach`` how far from ``time`` the
    path is the quintic ``r(time) + alpha d s^2/2 + r'''' s^4/24 + r''''' s^5/120``
    (s = t - time), whose derivatives at the end are ``acceleration`` (r''),
    ``snap`` and ``crackle``.
    """

    time: float
    side: int
    reach: float
    acceleration: np.ndarray
    snap: np.ndarray
    crackle: np.ndarray

    def slowed(self, k: float) -> RestEnd:
        """The same end of the path r(t / k)."""
        return RestEnd(self.time * k, self.side, self.reach * k, self.acceleration / k**2,
                       self.snap / k**4, self.crackle / k**5)

    def flat(self, t):
        """(beta, v, v', omega, omega', r', r'') at path times t within ``reach`` of the end.

        The quotients of :func:`flat_outputs` cancel here (v ~ s, v x a ~ s^3), so
        they are taken in the frame (d, n) of the heading with the powers of s
        divided out: v = s (V_d, s^2 V_n), a = (a_d, s^2 A_n), j = (j_d, s J_n),
        which leaves omega = s X / W and omega' = (V_d J_n - s V_n j_d)/W - 2XY/W^2
        with W = |v|^2/s^2, X = (v x a)/s^3, Y = (v.a)/s.  At s = 0 they give the
        limits: heading d, omega = 0, omega' = n.r''''/(3 alpha).
        """
        alpha = float(np.hypot(*self.acceleration))
        d = self.acceleration / alpha
        n = np.array([-d[1], d[0]])
        s_d, s_n, p_d, p_n = self.snap @ d, self.snap @ n, self.crackle @ d, self.crackle @ n
        s = np.asarray(t, dtype=float) - self.time
        beyond = self.side * s < 0                 # outside the path: it stays at rest
        s = np.where(beyond, 0.0, s)
        V_d = alpha + s_d * s**2 / 6 + p_d * s**3 / 24
        V_n = s_n / 6 + p_n * s / 24
        a_d = alpha + s_d * s**2 / 2 + p_d * s**3 / 6
        A_n = s_n / 2 + p_n * s / 6
        j_d = s_d * s + p_d * s**2 / 2
        J_n = s_n + p_n * s / 2
        W = V_d**2 + s**4 * V_n**2
        X = V_d * A_n - V_n * a_d
        Y = V_d * a_d + s**4 * V_n * A_n
        sign = np.where(s == 0, self.side, np.sign(s))
        beta = np.arctan2(d[1], d[0]) + np.arctan2(sign * s**2 * V_n, sign * V_d)
        vel = np.outer(s * V_d, d) + np.outer(s**3 * V_n, n)
        acc = np.outer(a_d, d) + np.outer(s**2 * A_n, n)
        v_dot = sign * Y / np.sqrt(W)
        omega_dot = (V_d * J_n - s * V_n * j_d) / W - 2 * X * Y / W**2
        v_dot[beyond], omega_dot[beyond], acc[beyond] = 0.0, 0.0, 0.0
        return beta, np.abs(s) * np.sqrt(W), v_dot, s * X / W, omega_dot, vel, acc


@dataclass(frozen=True)
class SplinePath(PlanarPath):
    """Quintic B-spline through timed waypoints; time 0 is the first waypoint."""

    spline: BSpline
    t0: float
    duration: float
    ends: str = "moving"

    def derivatives(self, t) -> np.ndarray:
        """As PlanarPath's; a path that ends at rest stays at rest outside 0..duration."""
        t = _times(t)
        if self.ends != "rest":
            return np.stack([self.spline(t + self.t0, nu) for nu in range(4)])
        d = np.stack([self.spline(np.clip(t, 0.0, self.duration) + self.t0, nu)
                      for nu in range(4)])
        d[1:, (t < 0) | (t > self.duration)] = 0.0
        return d

    def rest_ends(self) -> tuple[RestEnd, ...]:
        if self.ends != "rest":
            return ()
        knots, k = self.spline.t, QUINTIC
        ends = ((knots[0], 1, knots[k + 1] - knots[0]), (knots[-1], -1, knots[-1] - knots[-k - 2]))
        return tuple(RestEnd(at - self.t0, side, reach,
                             *(self.spline(at, nu) for nu in (2, 4, 5)))
                     for at, side, reach in ends)


def _check_waypoints(t, x, y, where: str = "", label=lambda i: f"waypoint {i}"):
    """Raise AppellError unless t, x, y are finite, t strictly increasing, >= 6 points."""
    prefix = f"{where}: " if where else ""
    for name, a in (("t", t), ("x", x), ("y", y)):
        bad = np.flatnonzero(~np.isfinite(a))
        if bad.size:
            raise AppellError(f"{prefix}{label(bad[0])}, column {name!r}: "
                              f"{a[bad[0]]} is not a finite number (NaN or infinity)")
    if len(t) < QUINTIC_POINTS:
        raise AppellError(f"{prefix}{len(t)} waypoints: a quintic spline needs "
                          f"at least {QUINTIC_POINTS}")
    back = np.flatnonzero(np.diff(t) <= 0)
    if back.size:
        i = back[0] + 1
        raise AppellError(f"{prefix}{label(i)}, column 't': t = {t[i]:g} does not follow "
                          f"t = {t[i - 1]:g}; times must be strictly increasing")


def _rest_rows(knots, at: float, along) -> np.ndarray:
    """The 6 rest conditions at ``at`` as rows acting on (c_x, c_y): r' = 0, r''' = 0,
    n.r'' = 0 and d.r'''' = 0, with d the unit vector ``along`` and n normal to it."""
    m = len(knots) - QUINTIC - 1
    basis = BSpline(knots, np.eye(m), QUINTIC)
    d1, d2, d3, d4 = (basis(at, nu) for nu in (1, 2, 3, 4))
    zero = np.zeros(m)
    normal = (-along[1], along[0])
    return np.array([np.r_[d1, zero], np.r_[zero, d1], np.r_[d3, zero], np.r_[zero, d3],
                     np.r_[normal[0] * d2, normal[1] * d2],
                     np.r_[along[0] * d4, along[1] * d4]])


def _resting_spline(t, xy, prefix: str) -> BSpline:
    """The quintic spline through (t, xy) that starts and ends at rest, moving straight.

    A differential drive at rest has no heading from its velocity, and r' = 0
    alone leaves it turning on the spot there (omega -> (r'' x r''')/(2|r''|^2)).
    With r''' = 0 and the normal part of r'' zero as well, the heading tends to
    the direction d of the chord to the neighbouring waypoint and omega to 0:
    both wheels stand still.  Those conditions fall unevenly on the two
    directions (three across d, two along it), and imposed with the natural
    spline's knots they excite the spline's growing modes (speeds of 5 m/s
    between waypoints 0.5 m apart); a knot added in the middle of the first and
    of the last interval gives each end two more coefficients, taken by these
    and d.r'''' = 0.  One sparse system for both columns.
    """
    first, last = (t[0] + t[1]) / 2, (t[-2] + t[-1]) / 2
    knots = np.r_[[t[0]] * (QUINTIC + 1), first, t[1:-1], last, [t[-1]] * (QUINTIC + 1)]
    values = BSpline.design_matrix(t, knots, QUINTIC)
    ends = []
    for at, chord, name in ((t[0], xy[1] - xy[0], "first"), (t[-1], xy[-1] - xy[-2], "last")):
        length = np.hypot(*chord)
        if not length > 0:
            raise AppellError(f"{prefix}the {name} two waypoints coincide: a path that "
                              "starts and ends at rest heads along the chord between them")
        ends.append(_rest_rows(knots, at, chord / length))
    system = vstack([block_diag([values, values]), csr_array(np.vstack(ends))]).tocsc()
    rhs = np.r_[xy[:, 0], xy[:, 1], np.zeros(12)]
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore")                   # MatrixRankWarning: checked below
        c = spsolve(system, rhs)
    scale = 1 + np.abs(xy).max()
    if not (np.all(np.isfinite(c)) and np.abs(system @ c - rhs).max() <= 1e-9 * scale):
        raise AppellError(f"{prefix}no quintic spline through these waypoints starts and "
                          "ends at rest (the end conditions are singular)")
    spline = BSpline(knots, c.reshape(2, -1).T, QUINTIC)
    for at, name in ((t[0], "start"), (t[-1], "end")):
        if not np.hypot(*spline(at, 2)) > 1e-9 * scale / (t[-1] - t[0]) ** 2:
            raise AppellError(f"{prefix}the spline has no acceleration at its {name}: "
                              "the heading of a robot at rest there is undefined")
    return spline


def waypoints(t, x, y, ends: str = "moving", where: str = "") -> SplinePath:
    """Quintic spline through the timed waypoints (t[i], x[i], y[i]).

    ``ends="moving"`` (the default): zero 3rd and 4th derivatives at both ends
    (zero jerk), so the robot starts and ends moving at the spline's own
    velocity.  ``ends="rest"``: zero velocity at both ends, with acceleration and
    jerk along the chord to the neighbouring waypoint, so the robot starts from
    rest heading along the first chord and stops heading along the last one,
    both wheels at rest (:func:`_resting_spline`).  Either way position to jerk
    are continuous and so are the torques of the inverse dynamics.  The path's
    time starts at 0 at the first waypoint: waypoint i is reached at t[i] - t[0],
    and duration = t[-1] - t[0].  ``where`` prefixes error messages (a file).
    """
    if ends not in ENDS:
        raise AppellError(f"waypoints: ends must be {' or '.join(ENDS)}, not {ends!r}")
    t, x, y = (np.asarray(a, dtype=float).reshape(-1) for a in (t, x, y))
    if not len(t) == len(x) == len(y):
        raise AppellError(f"waypoints: t, x, y have lengths {len(t)}, {len(x)}, {len(y)}")
    _check_waypoints(t, x, y, where)
    xy = np.column_stack([x, y])
    if ends == "rest":
        spline = _resting_spline(t, xy, f"{where}: " if where else "")
    else:
        spline = make_interp_spline(t, xy, k=QUINTIC, bc_type=_NATURAL)
    return SplinePath(spline, float(t[0]), float(t[-1] - t[0]), ends)


def load_waypoints(path, ends: str = "moving") -> SplinePath:
    """Quintic-spline path from a CSV file whose header names columns t, x, y.

    ``ends`` as in :func:`waypoints`.
    Other columns are ignored; whitespace around names and values and blank
    lines are tolerated.  Errors name the file, the line and the column
    (:func:`appell.tables.read_table`).
    """
    from ..tables import read_table
    table = read_table(path, "txy", "waypoint table")
    t, x, y = (table.column(c) for c in "txy")
    _check_waypoints(t, x, y, table.file, lambda i: f"line {table.lines[i]}")
    return waypoints(t, x, y, ends, table.file)


# ------------------------------------------------------------------- registry

PATHS = {"line": line, "circle": circle, "figure8": figure_eight,
         "figure-eight": figure_eight}


def builtin_path(name: str, **options) -> PlanarPath:
    """A built-in path by name ("line", "circle", "figure8" or "figure-eight")."""
    try:
        make = PATHS[name]
    except KeyError:
        raise AppellError(f"unknown path {name!r}; built-in paths: "
                          f"{', '.join(PATHS)}") from None
    known = list(inspect.signature(make).parameters)
    unknown = [k for k in options if k not in known]
    if unknown:
        raise AppellError(f"path {name!r} has no option {unknown[0]!r}; "
                          f"options: {', '.join(known)}")
    return make(**options)


def path_from(trajectory, option: str = "--trajectory", ends: str | None = None,
              **options) -> PlanarPath:
    """A PlanarPath as given, a built-in path by name, or the waypoints of a CSV file.

    ``ends`` ("moving" or "rest", :func:`waypoints`) applies to waypoints only;
    ``facing`` and ``facing_rate`` (rad, rad/s) give the path its own heading
    (:func:`facing`), for a holonomic base.
    """
    if "facing" in options or "facing_rate" in options:
        start, rate = options.pop("facing", 0.0), options.pop("facing_rate", 0.0)
        return facing(path_from(trajectory, option, ends, **options), start, rate)
    if isinstance(trajectory, PlanarPath):
        if ends is not None:
            raise AppellError("ends applies to waypoint files only, not to a path object")
        return trajectory
    if trajectory in PATHS:
        if ends is not None:
            raise AppellError(f"{option} {trajectory}: --ends applies to waypoint files only")
        return builtin_path(trajectory, **options)
    if os.path.isfile(trajectory):        # False (not an OSError) for a name too long
        if options:
            raise AppellError(f"{option} {trajectory}: --{next(iter(options))} applies to "
                              "the built-in paths only")
        return load_waypoints(trajectory, ends or "moving")
    raise AppellError(f"{option}: {trajectory!r} is not {', '.join(PATHS)} or an existing "
                      "CSV file")


# --------------------------------------------------------------- flat outputs

def heading(vel) -> np.ndarray:
    """Heading beta = atan2(y', x'), unwrapped so that it is continuous in time."""
    return np.unwrap(np.arctan2(vel[:, 1], vel[:, 0]))


def speed(vel) -> np.ndarray:
    """Speed v = |r'|."""
    return np.hypot(vel[:, 0], vel[:, 1])


def speed_rate(vel, acc) -> np.ndarray:
    """Tangential acceleration v' = (x'x'' + y'y'') / v."""
    return np.einsum("ij,ij->i", vel, acc) / speed(vel)


def _cross(a, b) -> np.ndarray:
    return a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]


def turn_rate(vel, acc) -> np.ndarray:
    """Turn rate omega = beta' = (x'y'' - y'x'') / v**2."""
    return _cross(vel, acc) / speed(vel) ** 2


def turn_acceleration(vel, acc, jerk) -> np.ndarray:
    """omega' = (x'y''' - y'x''') / v**2 - 2 (x'y'' - y'x'')(x'x'' + y'y'') / v**4."""
    v2 = speed(vel) ** 2
    return _cross(vel, jerk) / v2 - 2 * _cross(vel, acc) * np.einsum("ij,ij->i", vel, acc) / v2**2


@dataclass(frozen=True)
class FlatOutputs:
    """Flat outputs of a differential drive along a path, one entry per time."""

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    beta: np.ndarray
    v: np.ndarray
    v_dot: np.ndarray
    omega: np.ndarray
    omega_dot: np.ndarray
    xdot: np.ndarray
    ydot: np.ndarray
    xddot: np.ndarray
    yddot: np.ndarray

    @property
    def betadot(self) -> np.ndarray:
        return self.omega

    @property
    def betaddot(self) -> np.ndarray:
        return self.omega_dot

    @property
    def pose(self) -> np.ndarray:
        """(x, y, beta): shape (len(t), 3)."""
        return np.column_stack([self.x, self.y, self.beta])

    @property
    def pose_rate(self) -> np.ndarray:
        """(x', y', beta'): shape (len(t), 3)."""
        return np.column_stack([self.xdot, self.ydot, self.omega])

    @property
    def pose_acceleration(self) -> np.ndarray:
        """(x'', y'', beta''): shape (len(t), 3)."""
        return np.column_stack([self.xddot, self.yddot, self.omega_dot])


#: The largest turn of the heading between two samples (rad): beyond it the unwrapped
#: heading and every integral over the samples (work, energy) cannot be trusted.
MAX_TURN_PER_SAMPLE = 0.5


def check_resolution(flat: FlatOutputs) -> None:
    """The samples must follow the heading: it turns at most MAX_TURN_PER_SAMPLE between two
    (AppellError if not: the unwrapped heading and the integrals over the samples would be
    wrong)."""
    t, omega = flat.t, flat.omega
    if len(t) < 2:
        return
    turn = np.abs(omega[:-1]) * np.diff(t)
    i = int(np.argmax(turn))
    if not turn[i] <= MAX_TURN_PER_SAMPLE:
        raise AppellError(f"the path turns at {abs(omega[i]):.3g} rad/s at t = {t[i]:.6g} s: "
                          f"{turn[i]:.3g} rad between samples {t[i + 1] - t[i]:g} s apart "
                          f"(at most {MAX_TURN_PER_SAMPLE:g}); sample it more finely (--dt) or "
                          "make it gentler (a larger radius or size, a lower speed)")


def flat_outputs(path: PlanarPath, t, min_speed: float = MIN_SPEED) -> FlatOutputs:
    """Flat outputs of a differential drive following ``path`` at the sorted times t.

    beta is unwrapped along t, so t must sample the path finely enough that
    the heading turns by less than pi between samples (:func:`check_resolution`).
    Raises AppellError at the first time the speed is below ``min_speed`` (m/s):
    there the heading, a flat output of the differential drive, is undefined --
    except next to an end where the path rests by design (``path.rest_ends()``),
    where the outputs come from the end's own polynomial (:meth:`RestEnd.flat`).
    """
    t = _times(t)
    pos, vel, acc, jerk = path.derivatives(t)
    v = speed(vel)
    ends = [(end, np.abs(t - end.time) <= end.reach) for end in path.rest_ends()]
    rest = np.zeros(len(t), dtype=bool)
    for _, near in ends:
        rest |= near
    if isinstance(path, Facing):       # its own heading: defined at rest too
        rest |= v < min_speed
    stops = np.flatnonzero((v < min_speed) & ~rest)
    if stops.size:
        raise AppellError(f"path stops at t = {t[stops[0]]:.6g} s: the heading of a "
                          "differential-drive robot is undefined where its speed is zero")
    with np.errstate(divide="ignore", invalid="ignore"):     # the rest ends: replaced below
        beta, omega = np.arctan2(vel[:, 1], vel[:, 0]), turn_rate(vel, acc)
        v_dot, omega_dot = speed_rate(vel, acc), turn_acceleration(vel, acc, jerk)
    for end, near in ends:
        beta[near], v[near], v_dot[near], omega[near], omega_dot[near], vel[near], acc[near] \
            = end.flat(t[near])
    if isinstance(path, Facing):
        beta, omega, omega_dot = path.heading(t)
        # the speed's rate at rest is the size of the acceleration (it starts along it)
        v_dot = np.where(v < min_speed, speed(acc), np.nan_to_num(v_dot))
    return FlatOutputs(t=t, x=pos[:, 0], y=pos[:, 1], beta=np.unwrap(beta), v=v,
                       v_dot=v_dot, omega=omega, omega_dot=omega_dot,
                       xdot=vel[:, 0], ydot=vel[:, 1], xddot=acc[:, 0], yddot=acc[:, 1])
