"""What a robot file describes, as objects: the chassis, the wheels and their motors,
the trailers, the payloads and the passive castors, held by a :class:`RobotSpec`; and
the transformations that return another robot (:func:`with_slope`, :func:`with_payload`).

The robot file's loader and validation (:mod:`appell.robots.spec`) make these objects,
and the stages after it (:mod:`appell.robots.build`, :mod:`appell.robots.mobility`)
read them, so neither has to import the other to know a robot's shape.  The objects
are also importable from :mod:`appell.robots.spec`, their documented home.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import sympy as sp

from ..errors import RobotFileError
from ..symbolic.system import Parameter


@dataclass(frozen=True)
class Chassis:
    mass: sp.Expr
    yaw_inertia: sp.Expr
    center_of_mass: tuple[sp.Expr, sp.Expr]
    center_of_mass_height: sp.Expr


@dataclass(frozen=True)
class Motor:
    """A driven wheel's DC motor and gearbox (SI units; expressions of the parameters).

    The rotor turns ``gear_ratio`` times as fast as the wheel relative to the chassis;
    the gearbox passes ``gear_efficiency`` of the motor torque times the ratio to the
    wheel.  ``inductance`` 0 means the current follows the voltage at once.
    """
    resistance: sp.Expr
    inductance: sp.Expr
    torque_constant: sp.Expr
    back_emf_constant: sp.Expr
    rotor_inertia: sp.Expr
    rotor_diametral_inertia: sp.Expr
    gear_ratio: sp.Expr
    gear_efficiency: sp.Expr
    max_voltage: sp.Expr | None = None
    max_current: sp.Expr | None = None


@dataclass(frozen=True)
class Wheel:
    """A wheel: ``kind`` is 'fixed', 'castor' (off-centred orientable), 'steered' (centred
    orientable: its steering angle ``swivel`` about a vertical axis through its contact,
    turned by the input ``steering_torque`` or free) or 'swedish' (a fixed hub with free
    rollers on its rim, their axes at ``roller_angle`` to the wheel's axle: 90 degrees an
    omni wheel, 45 a mecanum wheel).

    ``position`` is the contact point of a fixed or Swedish wheel, or the swivel axis of
    a castor, in the chassis frame (x forward, y left, origin at the reference point).
    """
    name: str
    kind: str
    position: tuple[sp.Expr, sp.Expr]
    orientation: sp.Expr
    radius: sp.Expr
    mass: sp.Expr
    spin_inertia: sp.Expr
    diametral_inertia: sp.Expr
    driven: bool
    angle: str
    torque: str | None
    normal_load: str
    rolling_resistance: sp.Expr
    trail: sp.Expr = sp.Integer(0)
    swivel: str | None = None
    fork_mass: sp.Expr = sp.Integer(0)
    fork_yaw_inertia: sp.Expr = sp.Integer(0)
    friction_coefficient: sp.Expr | None = None   # tyre-ground mu, for the slip check
    motor: Motor | None = None                    # a driven wheel's DC motor and gearbox
    roller_angle: sp.Expr | None = None           # a Swedish wheel's rollers, rad
    steering_torque: str | None = None            # a steered wheel's steering input


@dataclass(frozen=True)
class Trailer:
    """A passive trailer on a ball hitch behind the body in front of it (the chassis for
    the first, else the trailer before it in the file).

    Its frame has its origin on the ground below the hitch, x along the trailer towards
    the hitch; ``hitch`` is where the ball sits in the frame of the body in front,
    ``center_of_mass`` the trailer's in its own frame, and ``heading`` names its absolute
    heading (the coordinate).  Its wheels are fixed and passive, positions in its frame.
    ``relative`` (Python API only) makes the coordinate the articulation angle instead.
    """
    name: str
    heading: str
    hitch: tuple[sp.Expr, sp.Expr]
    mass: sp.Expr
    yaw_inertia: sp.Expr
    center_of_mass: tuple[sp.Expr, sp.Expr]
    center_of_mass_height: sp.Expr
    wheels: tuple[Wheel, ...]
    relative: bool = False


#: Past this articulation (rad) a trailer has folded: it jackknifes.
JACKKNIFE = math.pi / 2


def articulation_angles(spec, names, q) -> np.ndarray:
    """(samples, trailers): each trailer's heading relative to the body in front of it,
    wrapped to [-pi, pi), along samples q (rows in the order of ``names``)."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    front = q[:, list(names).index(spec.pose[2])]
    out = []
    for t in spec.trailers:
        heading = q[:, list(names).index(t.heading)]
        heading = front + heading if t.relative else heading
        out.append((heading - front + math.pi) % (2 * math.pi) - math.pi)
        front = heading
    return np.column_stack(out) if out else np.empty((len(q), 0))


def jackknife_notes(spec, names, t, q) -> list[str]:
    """A note for each trailer that folds past JACKKNIFE along the motion."""
    notes = []
    angles = articulation_angles(spec, names, q)
    for j, trailer in enumerate(spec.trailers):
        i = int(np.argmax(np.abs(angles[:, j])))
        if abs(angles[i, j]) > JACKKNIFE:
            notes.append(f"trailer {trailer.name} folds to {math.degrees(angles[i, j]):.0f} "
                         f"degrees against the body in front at t = {t[i]:.4g} s: past 90 it "
                         "jackknifes (a path of wider turns keeps it straighter)")
    return notes


@dataclass(frozen=True)
class SupportPoint:
    """A passive castor: carries load, its dynamics neglected."""
    name: str
    position: tuple[sp.Expr, sp.Expr]
    normal_load: str


@dataclass(frozen=True)
class Payload:
    """A rigid load fixed to the chassis: mass, centre of mass (chassis frame, z above the
    ground) and principal moments about it along the chassis axes."""
    name: str
    mass: sp.Expr
    center_of_mass: tuple[sp.Expr, sp.Expr, sp.Expr]
    inertia: tuple[sp.Expr, sp.Expr, sp.Expr]


@dataclass(frozen=True)
class RobotSpec:
    name: str
    description: str
    file: str
    parameters: dict[str, Parameter]
    chassis: Chassis
    wheels: tuple[Wheel, ...]
    passive_castors: tuple[SupportPoint, ...]
    pose: tuple[str, str, str]
    independent_speeds: tuple[str, ...]
    gravity: sp.Expr = field(default=sp.Symbol("g", positive=True))
    limits: dict = field(default_factory=dict)   # name -> SI value, see LIMITS
    emulator: Any = None                          # aria.EmulatorSpec: what ARIA clients see
    slope: sp.Expr | None = None                  # [ground] slope: inclination, rad (x uphill)
    payloads: tuple[Payload, ...] = ()            # [[payload]]: loads fixed to the chassis
    trailers: tuple[Trailer, ...] = ()            # [[trailer]]: a chain behind the chassis

    @property
    def all_wheels(self) -> tuple[Wheel, ...]:
        """The chassis's wheels, then each trailer's."""
        return (*self.wheels, *(w for t in self.trailers for w in t.wheels))

    @property
    def input_names(self) -> tuple[str, ...]:
        """The inputs: each driven wheel's torque, then each steering torque, in file order."""
        return (tuple(w.torque for w in self.wheels if w.driven)
                + tuple(w.steering_torque for w in self.wheels if w.steering_torque))

    @property
    def coordinate_names(self) -> tuple[str, ...]:
        """Generalized coordinates q: pose, then each wheel's swivel and spin angles, then
        each trailer's heading and its wheels' angles."""
        names = list(self.pose)
        for w in self.wheels:
            if w.swivel:
                names.append(w.swivel)
            names.append(w.angle)
        for t in self.trailers:
            names += [t.heading, *(w.angle for w in t.wheels)]
        return tuple(names)

    def values(self) -> dict[sp.Symbol, float]:
        """Numeric value of every parameter symbol."""
        return {p.symbol: p.value for p in self.parameters.values()}


#: Steepest slope a robot file may give, rad (80 degrees).
MAX_SLOPE = 80 * math.pi / 180


def with_slope(spec: RobotSpec, slope: float) -> RobotSpec:
    """The robot on a ground inclined by ``slope`` rad (uphill along world x): a parameter
    ``ground_slope`` of that value (or the file's, set to it), the normal loads again."""
    if not math.isfinite(slope) or abs(slope) > MAX_SLOPE:
        raise RobotFileError(spec.file, "ground.slope", f"--slope {slope:g} rad is not a "
                             f"finite angle within +-{MAX_SLOPE:.4g} rad (80 degrees)")
    name = "ground_slope"
    parameters = dict(spec.parameters)
    if name in parameters and spec.slope != parameters[name].symbol:
        raise RobotFileError(spec.file, f"parameters.{name}", "the name is reserved for "
                             "--slope; rename the parameter")
    symbol = sp.Symbol(name, real=True)
    parameters[name] = Parameter(name, symbol, float(slope), "rad", "ground inclination "
                                 "(x uphill)", "given on the command line (--slope)")
    return replace(spec, parameters=parameters, slope=symbol)


def broken_triangle(moments) -> int | None:
    """The principal moment that exceeds the sum of the other two (no rigid body has
    such), or None."""
    for i in range(3):
        if moments[i] > (moments[(i + 1) % 3] + moments[(i + 2) % 3]) * (1 + 1e-12):
            return i
    return None


#: The parameters of a payload slot (:func:`with_payload`): name -> (unit, description).
PAYLOAD_SLOT = {"payload_mass": ("kg", "payload mass"),
                "payload_x": ("m", "payload centre of mass, chassis x"),
                "payload_y": ("m", "payload centre of mass, chassis y"),
                "payload_z": ("m", "payload centre of mass, height"),
                "payload_Ixx": ("kg m^2", "payload moment about chassis x"),
                "payload_Iyy": ("kg m^2", "payload moment about chassis y"),
                "payload_Izz": ("kg m^2", "payload moment about chassis z")}


def payload_slot_values(mass, center_of_mass, inertia) -> dict[str, float]:
    """The slot's parameter values for a payload, by name (in PAYLOAD_SLOT's order)."""
    return dict(zip(PAYLOAD_SLOT, map(float, (mass, *center_of_mass, *inertia))))


def with_payload(spec: RobotSpec, mass: float = 0.0, center_of_mass=(0.0, 0.0, 0.0),
                 inertia=(0.0, 0.0, 0.0), name: str = "load") -> RobotSpec:
    """The robot with one more payload whose figures are parameters ``payload_mass``,
    ``payload_x``, ``payload_y``, ``payload_z``, ``payload_Ixx``, ``payload_Iyy``,
    ``payload_Izz``: a slot that :func:`appell.robots.build.payload_values` fills at run
    time without deriving again (mass 0: the robot as it was)."""
    parameters = dict(spec.parameters)
    symbols = {}
    for key, value in payload_slot_values(mass, center_of_mass, inertia).items():
        if key in parameters:
            raise RobotFileError(spec.file, f"parameters.{key}", "the name is reserved for a "
                                 "payload slot; rename the parameter")
        symbols[key] = sp.Symbol(key, real=True)
        unit, what = PAYLOAD_SLOT[key]
        parameters[key] = Parameter(key, symbols[key], value, unit, what,
                                    "payload slot (appell.robots.spec.with_payload)")
    slot = Payload(name, symbols["payload_mass"],
                   tuple(symbols[k] for k in ("payload_x", "payload_y", "payload_z")),
                   tuple(symbols[k] for k in ("payload_Ixx", "payload_Iyy", "payload_Izz")))
    if any(p.name == name for p in spec.payloads):
        raise RobotFileError(spec.file, "payload", f"a payload is already named {name!r}")
    return replace(spec, parameters=parameters, payloads=(*spec.payloads, slot))
