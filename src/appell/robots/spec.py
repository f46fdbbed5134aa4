"""Robot files: the TOML schema, its loader and its validation.

A robot file describes a wheeled mobile robot on level ground: named parameters
(value, unit, description, source), a chassis, wheels (fixed or castor) and
passive castors (support points whose dynamics are neglected, as in the paper).
Geometry and inertia are written as expressions of the parameters, so the
symbolic model keeps the symbols.  See ``docs/robot-file.md``.

Every problem is reported as a :class:`~appell.errors.RobotFileError` naming the
file, the key and the reason.

A robot file is untrusted input (files are shared like URDFs): expressions are parsed
by :mod:`appell.robots.expressions`, never evaluated as code; names must be identifiers
(:data:`NAME_PATTERN`), because they become symbols and reach generated C and Python;
free text has no control characters; and every size is bounded (the file, the number
of wheels, castors and parameters, the digits of a number) so that no file can make
the loader hang or run out of memory.

The objects a file becomes (:class:`RobotSpec` and its parts) are defined in
:mod:`appell.robots.parts` and importable from here too.
"""
from __future__ import annotations

import keyword
import math
import re
import unicodedata
from pathlib import Path
from typing import Any

import numpy as np
import sympy as sp

from ..errors import RobotFileError
from ..symbolic.system import Parameter
from .aria import parse_emulator
from .build import normal_load_parameters
from .expressions import MAX_LITERAL_DIGITS, RESERVED_NAMES, ExpressionError, \
    check_irrationals, evaluate, parse_expression, quote
from .mobility import fixed_wheel_rows
from .source import MAX_FILE_BYTES, builtin_robots, read_robot_text, toml_document
from .parts import (JACKKNIFE, MAX_SLOPE, PAYLOAD_SLOT, Chassis, Motor, Payload, RobotSpec,
                    SupportPoint, Trailer, Wheel, articulation_angles, broken_triangle,
                    jackknife_notes, payload_slot_values, with_payload, with_slope)

__all__ = [   # the loader's own names, and the parts' from their documented home
    "JACKKNIFE", "LABEL_PATTERN", "LIMITS", "MAX_FILE_BYTES", "MAX_SLOPE", "NAME_PATTERN",
    "PAYLOAD_SLOT", "STANDARD_GRAVITY", "Chassis", "Motor", "Payload", "RobotSpec",
    "SupportPoint", "Trailer", "Wheel", "articulation_angles", "broken_triangle",
    "builtin_robots", "jackknife_notes", "load_robot", "parse_robot", "payload_slot_values",
    "read_robot_text", "with_payload", "with_slope"]

STANDARD_GRAVITY = 9.80665

#: Robot, parameter, coordinate (pose, angle, swivel), torque and load names: ASCII
#: identifiers of at most 32 characters that are not Python keywords.
NAME_PATTERN = re.compile(r"[A-Za-z][A-Za-z0-9_]{0,31}")
#: Wheel and passive-castor names (they become part of symbol names: T1, T01): the same
#: but may start with a digit.
LABEL_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9_]{0,31}")
_NAME_RULE = "a letter, then at most 31 ASCII letters, digits or _, not a Python keyword"
_LABEL_RULE = "at most 32 ASCII letters, digits or _, not starting with _"
MAX_TEXT = 500              # characters of a description, unit or source
MAX_WHEELS = 16
MAX_CASTOR_WHEELS = 6       # each adds two coordinates; six take about 20 s to derive
MAX_PASSIVE_CASTORS = 32
MAX_PARAMETERS = 256
MAX_PAYLOADS = 16
MAX_TRAILERS = 10           # each adds a heading and its wheels; ten take minutes to derive
MAX_TRAILER_WHEELS = 4
# Parameter names that would shadow a function or constant in expressions.
_RESERVED_NAMES = RESERVED_NAMES
# Suffixes of the speed and acceleration symbols made for every coordinate.
_RESERVED_SUFFIXES = ("_dot", "_ddot")


# ----------------------------------------------------------------------------
# Loading

def load_robot(name_or_path: str | Path = "amigobot") -> RobotSpec:
    """Load a built-in robot by name or a robot file by path, validated."""
    text, label = read_robot_text(name_or_path)
    from ..symbolic.model_cache import cached_robot     # parsed once per file content
    return cached_robot(text, label, lambda: parse_robot(toml_document(text, label), label))



# ----------------------------------------------------------------------------
# Parsing and validation

class _Reader:
    """Walks the TOML tree, reporting errors with the file and dotted key."""

    def __init__(self, file: str):
        self.file = file
        self.symbols: dict[str, sp.Symbol] = {}
        self.values: dict[sp.Symbol, float] = {}

    def fail(self, key: str, reason: str):
        raise RobotFileError(self.file, _printable(key), reason)

    def table(self, raw: Any, key: str, required: set[str], optional: set[str]) -> dict:
        if not isinstance(raw, dict):
            self.fail(key, f"must be a table, got {_kind(raw)}")
        unknown = sorted(raw.keys() - required - optional)
        for k in sorted(required - raw.keys()):
            spelt = (f" (the table has the unknown key {_printable(unknown[0], 40)!r}: "
                     "misspelt?)") if unknown else ""
            self.fail(_join(key, k), f"missing required key{spelt}")
        for k in unknown:
            allowed = ", ".join(sorted(required | optional))
            self.fail(_join(key, k), f"unknown key (allowed: {allowed})")
        return raw

    def string(self, raw: Any, key: str) -> str:
        if not isinstance(raw, str):
            self.fail(key, f"must be a string, got {_kind(raw)}")
        return raw

    def identifier(self, raw: Any, key: str) -> str:
        """A name that becomes a symbol (or the model's name): NAME_PATTERN, no keyword."""
        s = self.string(raw, key)
        if not NAME_PATTERN.fullmatch(s) or keyword.iskeyword(s):
            self.fail(key, f"{quote(s, 40)} is not a valid name ({_NAME_RULE})")
        return s

    def label(self, raw: Any, key: str) -> str:
        """A wheel or castor name: it becomes part of symbol names (T1, T01)."""
        s = self.string(raw, key)
        if not LABEL_PATTERN.fullmatch(s):
            self.fail(key, f"{quote(s, 40)} is not a valid name ({_LABEL_RULE})")
        return s

    def text(self, raw: Any, key: str) -> str:
        """Free text (description, unit, source): bounded, without control characters."""
        s = self.string(raw, key)
        if len(s) > MAX_TEXT:
            self.fail(key, f"is {len(s)} characters long (at most {MAX_TEXT})")
        bad = next((c for c in s if unicodedata.category(c).startswith("C")), None)
        if bad is not None:
            self.fail(key, f"contains the control character {bad!r} (no newlines, tabs, "
                      "NUL, escapes or other control and format characters)")
        return s

    def number(self, raw: Any, key: str) -> float:
        if isinstance(raw, bool) or not isinstance(raw, (int, float)):
            self.fail(key, f"must be a number, got {_kind(raw)}")
        if isinstance(raw, int) and abs(raw) >= 10 ** MAX_LITERAL_DIGITS:
            digits = (len(str(abs(raw))) if raw.bit_length() < 14000   # str() stops at
                      else int(raw.bit_length() * math.log10(2)) + 1)    # 4300 digits
            self.fail(key, f"the integer has {digits} digits (at most "
                      f"{MAX_LITERAL_DIGITS}; write large values as floats, 1e30)")
        if not math.isfinite(raw):
            self.fail(key, f"must be finite, got {raw}")
        return float(raw)

    def boolean(self, raw: Any, key: str) -> bool:
        if not isinstance(raw, bool):
            self.fail(key, f"must be true or false, got {_kind(raw)}")
        return raw

    def expr(self, raw: Any, key: str) -> sp.Expr:
        """An expression of the parameters: a number or a string like '-l2'."""
        if isinstance(raw, bool) or not isinstance(raw, (int, float, str)):
            self.fail(key, f"must be a number or an expression string, got {_kind(raw)}")
        if not isinstance(raw, str):
            return sp.nsimplify(self.number(raw, key), rational=True)
        try:
            e = parse_expression(raw, self.symbols)     # parsed, never evaluated as code
        except ExpressionError as exc:
            self.fail(key, str(exc))
        if not isinstance(e, sp.Expr):
            self.fail(key, f"{quote(raw)} is not a scalar expression")
        unknown = sorted(str(s) for s in e.free_symbols if s not in self.values)
        if unknown:
            self.fail(key, f"unknown symbol(s) {', '.join(unknown)} in {quote(raw)}: "
                      "define them in [parameters]")
        self.value(e, key)                  # every expression: a finite real value
        try:
            check_irrationals(e, raw)
        except ExpressionError as exc:
            self.fail(key, str(exc))
        return e

    def vector2(self, raw: Any, key: str) -> tuple[sp.Expr, sp.Expr]:
        if not isinstance(raw, list) or len(raw) != 2:
            self.fail(key, "must be a list of two expressions [x, y] (metres, chassis frame)")
        return self.expr(raw[0], f"{key}[0]"), self.expr(raw[1], f"{key}[1]")

    def value(self, e: sp.Expr, key: str) -> float:
        """The value with the parameters' values put in.

        First in machine floats (:func:`~appell.robots.expressions.evaluate`), which
        cannot take long and refuses a value that overflows (``exp(exp(exp(9)))``, which
        SymPy would evaluate at ever larger precision); then, every step known to be
        finite, with SymPy, as the model will be evaluated.
        """
        try:
            evaluate(e, self.values)
        except ExpressionError as exc:
            self.fail(key, f"does not evaluate to a finite real number: {exc}")
        v = complex(e.subs(self.values).evalf())
        if abs(v.imag) > 1e-12 or not math.isfinite(v.real):
            self.fail(key, f"does not evaluate to a finite real number (got {v})")
        return v.real

    def positive(self, e: sp.Expr, key: str, what: str) -> float:
        v = self.value(e, key)
        if v <= 0:
            self.fail(key, f"{what} must be positive, got {e} = {v:g}")
        return v

    def nonnegative(self, e: sp.Expr, key: str, what: str) -> float:
        v = self.value(e, key)
        if v < 0:
            self.fail(key, f"{what} must not be negative, got {e} = {v:g}")
        return v


def _kind(raw: Any) -> str:
    return {dict: "a table", list: "a list", str: "a string", bool: "a boolean",
            int: "an integer", float: "a number"}.get(type(raw), type(raw).__name__)


def _join(key: str, sub: str) -> str:
    return f"{key}.{sub}" if key else sub


def _printable(key: str, limit: int = 100) -> str:
    """A dotted key fit for a one-line message: control characters escaped, cut short."""
    out = "".join(c if c.isprintable() else repr(c)[1:-1] for c in key)
    return out if len(out) <= limit else out[:limit] + "..."


def _bounded(rd: _Reader, raw: list, key: str, limit: int, what: str) -> list:
    if len(raw) > limit:
        rd.fail(key, f"has {len(raw)} {what} (at most {limit})")
    return raw


def parse_robot(raw: dict, file: str = "<robot>") -> RobotSpec:
    """Validate a parsed TOML document and build a :class:`RobotSpec`."""
    rd = _Reader(file)
    rd.table(raw, "", {"robot", "parameters", "chassis", "wheel"},
             {"passive_castor", "limits", "emulator", "ground", "payload", "trailer"})
    robot = rd.table(raw["robot"], "robot", {"name"},
                     {"description", "pose", "independent_speeds"})
    name = rd.identifier(robot["name"], "robot.name")
    description = rd.text(robot.get("description", ""), "robot.description")

    parameters = _parameters(rd, raw["parameters"])
    chassis = _chassis(rd, raw["chassis"])

    wheels_raw = raw["wheel"]
    if not isinstance(wheels_raw, list) or not wheels_raw:
        rd.fail("wheel", "must be a non-empty array of tables ([[wheel]])")
    _bounded(rd, wheels_raw, "wheel", MAX_WHEELS, "wheels")
    wheels = tuple(_wheel(rd, w, f"wheel[{i}]") for i, w in enumerate(wheels_raw))
    castor_wheels = sum(w.kind in ("castor", "steered") for w in wheels)
    if castor_wheels > MAX_CASTOR_WHEELS:
        rd.fail("wheel", f"has {castor_wheels} castor wheels (at most {MAX_CASTOR_WHEELS}: "
                "each adds a swivel and a spin coordinate, and the derivation's time grows "
                "fast with them)")

    castors_raw = raw.get("passive_castor", [])
    if not isinstance(castors_raw, list):
        rd.fail("passive_castor", "must be an array of tables ([[passive_castor]])")
    _bounded(rd, castors_raw, "passive_castor", MAX_PASSIVE_CASTORS, "passive castors")
    castors = tuple(_support(rd, c, f"passive_castor[{i}]") for i, c in enumerate(castors_raw))

    pose_raw = robot.get("pose", ["x_A", "y_A", "beta"])
    if not isinstance(pose_raw, list) or len(pose_raw) != 3:
        rd.fail("robot.pose", "must list three names [x, y, heading]")
    pose = tuple(rd.identifier(p, f"robot.pose[{i}]") for i, p in enumerate(pose_raw))

    trailers_raw = raw.get("trailer", [])
    if not isinstance(trailers_raw, list):
        rd.fail("trailer", "must be an array of tables ([[trailer]])")
    _bounded(rd, trailers_raw, "trailer", MAX_TRAILERS, "trailers")
    trailers = tuple(_trailer(rd, t, f"trailer[{i}]") for i, t in enumerate(trailers_raw))
    for i, t in enumerate(trailers):
        if t.name in (u.name for u in trailers[:i]):
            rd.fail(f"trailer[{i}].name", f"trailer name {t.name!r} is already used")

    _check_names(rd, parameters, pose, wheels, castors, trailers)

    coords = list(RobotSpec(name, description, file, parameters, chassis, wheels, castors,
                            pose, (), trailers=trailers).coordinate_names)
    default_speeds = [w.angle for w in wheels if w.driven] + [w.swivel for w in wheels
                                                               if w.kind == "steered"]
    speeds_raw = robot.get("independent_speeds", default_speeds)
    if not isinstance(speeds_raw, list) or not speeds_raw:
        rd.fail("robot.independent_speeds", "must be a non-empty list of coordinate names")
    speeds = tuple(rd.identifier(s, f"robot.independent_speeds[{i}]")
                   for i, s in enumerate(speeds_raw))
    for i, s in enumerate(speeds):
        if s not in coords:
            rd.fail(f"robot.independent_speeds[{i}]",
                    f"{s!r} is not a coordinate (coordinates: {', '.join(coords)})")
    if len(set(speeds)) != len(speeds):
        rd.fail("robot.independent_speeds", "lists a coordinate twice")

    gravity = parameters["g"].symbol if "g" in parameters else sp.Symbol("g", positive=True)
    if "g" not in parameters:
        parameters["g"] = Parameter("g", gravity, STANDARD_GRAVITY, "m/s^2",
                                    "gravitational acceleration", "standard gravity (CGPM 1901)")
    values = {p.symbol: p.value for p in parameters.values()}
    limits = _limits(rd, raw.get("limits", {}), values)
    emulator = parse_emulator(rd, raw.get("emulator"), name, limits)
    slope = _ground(rd, raw["ground"]) if "ground" in raw else None
    payloads_raw = raw.get("payload", [])
    if not isinstance(payloads_raw, list):
        rd.fail("payload", "must be an array of tables ([[payload]])")
    _bounded(rd, payloads_raw, "payload", MAX_PAYLOADS, "payloads")
    payloads = tuple(_payload(rd, t, f"payload[{i}]") for i, t in enumerate(payloads_raw))
    names = [p.name for p in payloads]
    if len(set(names)) != len(names):
        rd.fail("payload", "two payloads have the same name")
    spec = RobotSpec(name, description, file, parameters, chassis, wheels, castors, pose,
                     speeds, gravity, limits, emulator, slope, payloads, trailers)
    # The robot must stand: the normal loads follow from its statics (RobotFileError if not).
    normal_load_parameters(spec)
    return spec


#: The [limits] a robot file may give (all optional, SI units): what a feasible reference
#: and a controller must respect.
LIMITS = {
    "max_speed": "largest forward speed of the reference point, m/s",
    "max_acceleration": "largest forward acceleration (and deceleration), m/s^2",
    "max_turn_rate": "largest turn rate, rad/s",
    "max_wheel_torque": "largest drive torque of a motor at its wheel, N m",
}


def _ground(rd: _Reader, raw: Any) -> sp.Expr:
    """[ground]: ``slope``, the ground's inclination in rad (the world x axis uphill)."""
    t = rd.table(raw, "ground", {"slope"}, set())
    slope = rd.expr(t["slope"], "ground.slope")
    if abs(rd.value(slope, "ground.slope")) > MAX_SLOPE:
        rd.fail("ground.slope", f"{slope} = {rd.value(slope, 'ground.slope'):g} rad is steeper "
                f"than {MAX_SLOPE:.4g} rad (80 degrees)")
    return slope


def _limits(rd: _Reader, raw: Any, values) -> dict[str, float]:
    if not isinstance(raw, dict):
        rd.fail("limits", f"must be a table, got {_kind(raw)}")
    out = {}
    for name, entry in raw.items():
        if name not in LIMITS:
            rd.fail(f"limits.{name}", f"unknown limit; the limits are {', '.join(LIMITS)}")
        expr = rd.expr(entry, f"limits.{name}")
        out[name] = rd.positive(expr, f"limits.{name}", name.replace("_", " "))
    return out


def _parameters(rd: _Reader, raw: Any) -> dict[str, Parameter]:
    if not isinstance(raw, dict) or not raw:
        rd.fail("parameters", "must be a non-empty table of parameters")
    if len(raw) > MAX_PARAMETERS:
        rd.fail("parameters", f"has {len(raw)} parameters (at most {MAX_PARAMETERS})")
    out = {}
    for name, entry in raw.items():
        key = f"parameters.{name}"
        rd.identifier(name, key)
        if name in _RESERVED_NAMES:
            rd.fail(key, f"{name!r} is reserved in expressions (functions and constants: "
                    f"{', '.join(sorted(_RESERVED_NAMES, key=str.lower))}); choose another name")
        t = rd.table(entry, key, {"value", "unit", "description", "source"}, set())
        value = rd.number(t["value"], f"{key}.value")
        unit = rd.text(t["unit"], f"{key}.unit")
        desc = rd.text(t["description"], f"{key}.description")
        source = rd.text(t["source"], f"{key}.source")
        if not source.strip():
            rd.fail(f"{key}.source", "must say where the value comes from")
        if name == "g" and value <= 0:
            rd.fail(f"{key}.value", "the gravitational acceleration must be positive, "
                    f"got {value:g}")
        sym = sp.Symbol(name, positive=True) if value > 0 else sp.Symbol(name, real=True)
        out[name] = Parameter(name, sym, value, unit, desc, source)
        rd.symbols[name] = sym
        rd.values[sym] = value
    return out


def _chassis(rd: _Reader, raw: Any) -> Chassis:
    t = rd.table(raw, "chassis", {"mass", "yaw_inertia", "center_of_mass"},
                 {"center_of_mass_height"})
    mass = rd.expr(t["mass"], "chassis.mass")
    rd.positive(mass, "chassis.mass", "mass")
    inertia = rd.expr(t["yaw_inertia"], "chassis.yaw_inertia")
    rd.positive(inertia, "chassis.yaw_inertia", "yaw inertia")
    com = rd.vector2(t["center_of_mass"], "chassis.center_of_mass")
    height = rd.expr(t.get("center_of_mass_height", 0), "chassis.center_of_mass_height")
    rd.nonnegative(height, "chassis.center_of_mass_height", "centre-of-mass height")
    return Chassis(mass, inertia, com, height)


_WHEEL_COMMON = {"name", "type", "radius", "mass", "spin_inertia", "diametral_inertia", "angle",
                 "normal_load"}
_WHEEL_OPTIONAL = {"driven", "torque", "rolling_resistance", "friction_coefficient", "motor"}
_MOTOR_REQUIRED = {"resistance", "torque_constant", "rotor_inertia", "gear_ratio"}
_MOTOR_OPTIONAL = {"inductance", "back_emf_constant", "rotor_diametral_inertia",
                   "gear_efficiency", "max_voltage", "max_current"}
_FIXED_KEYS = {"position"}, {"orientation"}
_CASTOR_KEYS = {"pivot", "trail", "swivel"}, {"fork_mass", "fork_yaw_inertia", "steering_torque"}
_SWEDISH_KEYS = {"position", "roller_angle"}, {"orientation"}
_STEERED_KEYS = {"position", "steering"}, {"steering_torque", "fork_mass", "fork_yaw_inertia"}
_WHEEL_KINDS = {"fixed": _FIXED_KEYS, "castor": _CASTOR_KEYS, "swedish": _SWEDISH_KEYS,
                "steered": _STEERED_KEYS}


def _wheel(rd: _Reader, raw: Any, key: str) -> Wheel:
    if not isinstance(raw, dict):
        rd.fail(key, f"must be a table, got {_kind(raw)}")
    kind = rd.string(raw.get("type", "fixed"), f"{key}.type")
    if kind not in _WHEEL_KINDS:
        rd.fail(f"{key}.type", "must be 'fixed', 'castor', 'steered' or 'swedish', got "
                f"{kind[:40]!r}")
    req, opt = _WHEEL_KINDS[kind]
    t = rd.table(raw, key, (_WHEEL_COMMON - {"type"}) | req, _WHEEL_OPTIONAL | opt | {"type"})
    e = lambda k, default=None: rd.expr(t[k] if default is None else t.get(k, default),
                                        f"{key}.{k}")
    name = rd.label(t["name"], f"{key}.name")
    radius, mass = e("radius"), e("mass")
    rd.positive(radius, f"{key}.radius", "radius")
    rd.positive(mass, f"{key}.mass", "mass")
    spin, diam = e("spin_inertia"), e("diametral_inertia")
    i_spin = rd.positive(spin, f"{key}.spin_inertia", "spin inertia")
    i_diam = rd.positive(diam, f"{key}.diametral_inertia", "diametral inertia")
    # Principal moments (I_d, I_s, I_d) of a body of revolution must obey I_s <= 2 I_d.
    if i_spin > 2 * i_diam * (1 + 1e-12):
        rd.fail(f"{key}.spin_inertia", f"breaks the triangle inequality of the inertia tensor: "
                f"spin {i_spin:g} > 2 x diametral {i_diam:g} kg m^2")
    driven = rd.boolean(t.get("driven", False), f"{key}.driven")
    torque = rd.identifier(t["torque"], f"{key}.torque") if "torque" in t else None
    if driven and torque is None:
        rd.fail(f"{key}.torque", "a driven wheel needs the name of its drive torque")
    if torque is not None and not driven:
        rd.fail(f"{key}.torque", "only a driven wheel has a drive torque (set driven = true)")
    rr = e("rolling_resistance", 0)
    rd.nonnegative(rr, f"{key}.rolling_resistance", "rolling-resistance coefficient")
    mu = e("friction_coefficient") if "friction_coefficient" in t else None
    if mu is not None:
        rd.positive(mu, f"{key}.friction_coefficient", "friction coefficient")
    motor = _motor(rd, t["motor"], f"{key}.motor") if "motor" in t else None
    if motor is not None and not driven:
        rd.fail(f"{key}.motor", "only a driven wheel has a motor (set driven = true)")
    common = dict(friction_coefficient=mu, name=name, kind=kind, radius=radius, mass=mass,
                  spin_inertia=spin, diametral_inertia=diam, driven=driven, motor=motor,
                  angle=rd.identifier(t["angle"], f"{key}.angle"), torque=torque,
                  normal_load=rd.identifier(t["normal_load"], f"{key}.normal_load"),
                  rolling_resistance=rr)
    angle = lambda k, default=None: _exact_angle(rd, e(k, default), f"{key}.{k}")
    if kind == "fixed":
        return Wheel(position=rd.vector2(t["position"], f"{key}.position"),
                     orientation=angle("orientation", 0), **common)
    if kind == "swedish":
        gamma = e("roller_angle")
        value = rd.value(gamma, f"{key}.roller_angle")
        # rollers along the axle (0) would leave the wheel no rolling constraint at all
        if not 1e-3 <= abs(value) <= math.pi / 2 + 1e-12:
            rd.fail(f"{key}.roller_angle", "the rollers' angle to the axle must be within "
                    f"[0.001, pi/2] rad in size (pi/2: omni, pi/4: mecanum), got {value:g}")
        _exact_angle(rd, gamma, f"{key}.roller_angle")
        return Wheel(position=rd.vector2(t["position"], f"{key}.position"),
                     orientation=angle("orientation", 0), roller_angle=gamma, **common)
    fork_mass, fork_inertia = e("fork_mass", 0), e("fork_yaw_inertia", 0)
    rd.nonnegative(fork_mass, f"{key}.fork_mass", "fork mass")
    rd.nonnegative(fork_inertia, f"{key}.fork_yaw_inertia", "fork yaw inertia")
    steer = (rd.identifier(t["steering_torque"], f"{key}.steering_torque")
             if "steering_torque" in t else None)
    fork = dict(orientation=sp.Integer(0), fork_mass=fork_mass, fork_yaw_inertia=fork_inertia,
                steering_torque=steer)
    if kind == "steered":           # a castor without trail: the steering angle is free
        return Wheel(position=rd.vector2(t["position"], f"{key}.position"),
                     swivel=rd.identifier(t["steering"], f"{key}.steering"), **fork, **common)
    # a castor with a steering torque (and a driven spin) is a driven castor
    trail = e("trail")
    rd.positive(trail, f"{key}.trail", "castor trail")
    return Wheel(position=rd.vector2(t["pivot"], f"{key}.pivot"), trail=trail,
                 swivel=rd.identifier(t["swivel"], f"{key}.swivel"), **fork, **common)


def _exact_angle(rd: _Reader, angle: sp.Expr, key: str) -> sp.Expr:
    """A wheel's mounting angle: of the parameters, or a number whose sine and cosine
    are exact (0, pi/6, atan(sqrt(5))).  A number such as 1e-9 or 0.3 would put sin(1e-9)
    and cos(1e-9) into the model: constants outside the simplifier's ring, on which the
    derivation runs for minutes (and a tiny angle also escapes the numerical rank test
    of the constraints, so the derivation does not stop early either)."""
    if angle.free_symbols or not (sp.sin(angle).has(sp.sin, sp.cos)
                                  or sp.cos(angle).has(sp.sin, sp.cos)):
        return angle
    rd.fail(key, f"the angle {quote(str(angle), 40)} is a number whose sine and cosine are "
            "not exact, which makes the derivation of the model run for minutes: give it a "
            f"name and a value in [parameters] ({key.rsplit('.', 1)[-1]} = \"theta\") or "
            "write a multiple of pi such as pi/4")


def _trailer(rd: _Reader, raw: Any, key: str) -> Trailer:
    """[[trailer]]: a passive trailer on a ball hitch, its wheels in [[trailer.wheel]]."""
    t = rd.table(raw, key, {"name", "heading", "hitch", "mass", "yaw_inertia",
                            "center_of_mass", "wheel"}, {"center_of_mass_height"})
    mass, inertia = rd.expr(t["mass"], f"{key}.mass"), rd.expr(t["yaw_inertia"],
                                                               f"{key}.yaw_inertia")
    rd.positive(mass, f"{key}.mass", "trailer mass")
    rd.positive(inertia, f"{key}.yaw_inertia", "trailer yaw inertia")
    height = rd.expr(t.get("center_of_mass_height", 0), f"{key}.center_of_mass_height")
    rd.nonnegative(height, f"{key}.center_of_mass_height", "centre-of-mass height")
    wheels_raw = t["wheel"]
    if not isinstance(wheels_raw, list) or not wheels_raw:
        rd.fail(f"{key}.wheel", "must be a non-empty array of tables ([[trailer.wheel]])")
    _bounded(rd, wheels_raw, f"{key}.wheel", MAX_TRAILER_WHEELS, "wheels")
    for j, w in enumerate(wheels_raw):       # before their keys: no castor's keys asked for
        if isinstance(w, dict) and (w.get("type", "fixed") != "fixed" or w.get("driven")
                                    or "torque" in w or "motor" in w):
            rd.fail(f"{key}.wheel[{j}]", "a trailer's wheels are fixed and passive "
                    "(type 'fixed', not driven, no torque or motor)")
    wheels = tuple(_wheel(rd, w, f"{key}.wheel[{j}]") for j, w in enumerate(wheels_raw))
    _check_trailer_axles(rd, wheels, key)
    return Trailer(rd.label(t["name"], f"{key}.name"),
                   rd.identifier(t["heading"], f"{key}.heading"),
                   rd.vector2(t["hitch"], f"{key}.hitch"), mass, inertia,
                   rd.vector2(t["center_of_mass"], f"{key}.center_of_mass"), height, wheels)


def _check_trailer_axles(rd: _Reader, wheels, key: str) -> None:
    """A trailer follows its hitch only if its wheels' axles lie on one line that misses
    the ball: in the trailer frame (origin at the ball) their no-lateral-slip rows on
    (v_x, v_y, w) must all be one row with a turn-rate part (else it locks, or a wheel at
    the ball forbids some hitch velocities)."""
    rows = fixed_wheel_rows(wheels, rd.values)
    scale = max(1.0, float(abs(rows).max(initial=0.0)))
    s = np.linalg.svd(rows, compute_uv=False)
    if len(s) > 1 and s[1] > 1e-9 * scale:
        rd.fail(f"{key}.wheel", "the trailer's wheels' axles do not lie on one line, so it "
                "could not roll behind its hitch (give them one orientation and put them "
                "on one axle)")
    if abs(rows[0, 2]) <= 1e-9 * scale:
        rd.fail(f"{key}.wheel", "the trailer's axle passes through its hitch, so it could "
                "not turn behind it (put the axle behind the ball)")


def _motor(rd: _Reader, raw: Any, key: str) -> Motor:
    """[wheel.motor]: the figures of a DC motor and its gearbox (docs/robot-file.md)."""
    t = rd.table(raw, key, _MOTOR_REQUIRED, _MOTOR_OPTIONAL)
    e = lambda k, default=None: rd.expr(t[k] if default is None else t.get(k, default),
                                        f"{key}.{k}")
    resistance, kt, ratio = e("resistance"), e("torque_constant"), e("gear_ratio")
    rd.positive(resistance, f"{key}.resistance", "armature resistance")
    rd.positive(kt, f"{key}.torque_constant", "torque constant")
    rd.positive(ratio, f"{key}.gear_ratio", "gear ratio")
    inductance, ke = e("inductance", 0), e("back_emf_constant") if "back_emf_constant" in t \
        else kt
    rd.nonnegative(inductance, f"{key}.inductance", "armature inductance")
    rd.positive(ke, f"{key}.back_emf_constant", "back-EMF constant")
    rotor = e("rotor_inertia")
    j_spin = rd.nonnegative(rotor, f"{key}.rotor_inertia", "rotor inertia")
    # A body of revolution has I_spin <= 2 I_diametral; a thin disc has the least.
    diametral = e("rotor_diametral_inertia") if "rotor_diametral_inertia" in t else rotor / 2
    j_diam = rd.nonnegative(diametral, f"{key}.rotor_diametral_inertia",
                            "rotor diametral inertia")
    if j_spin > 2 * j_diam * (1 + 1e-12):
        rd.fail(f"{key}.rotor_diametral_inertia", f"breaks the triangle inequality of the "
                f"inertia tensor: spin {j_spin:g} > 2 x diametral {j_diam:g} kg m^2")
    efficiency = e("gear_efficiency", 1)
    eta = rd.value(efficiency, f"{key}.gear_efficiency")
    if not 0 < eta <= 1:
        rd.fail(f"{key}.gear_efficiency", f"must lie in (0, 1], got {efficiency} = {eta:g}")
    limits = {}
    for k, what in (("max_voltage", "voltage limit"), ("max_current", "current limit")):
        if k in t:
            limits[k] = e(k)
            rd.positive(limits[k], f"{key}.{k}", what)
    return Motor(resistance, inductance, kt, ke, rotor, diametral, ratio, efficiency, **limits)


def _payload(rd: _Reader, raw: Any, key: str) -> Payload:
    """[[payload]]: name, mass, center_of_mass [x, y, z], inertia [Ixx, Iyy, Izz]."""
    t = rd.table(raw, key, {"name", "mass", "center_of_mass"}, {"inertia"})
    mass = rd.expr(t["mass"], f"{key}.mass")
    rd.nonnegative(mass, f"{key}.mass", "payload mass")
    com, inertia = (_vector3(rd, t.get(k, default), f"{key}.{k}")
                    for k, default in (("center_of_mass", None), ("inertia", [0, 0, 0])))
    rd.nonnegative(com[2], f"{key}.center_of_mass[2]", "height of the payload's centre of mass")
    moments = [rd.nonnegative(e, f"{key}.inertia[{i}]", "principal moment")
               for i, e in enumerate(inertia)]
    i = broken_triangle(moments)
    if i is not None:
        rd.fail(f"{key}.inertia[{i}]", "breaks the triangle inequality of the inertia "
                f"tensor: {moments[i]:g} > the sum of the other two kg m^2")
    return Payload(rd.label(t["name"], f"{key}.name"), mass, com, inertia)


def _vector3(rd: _Reader, raw: Any, key: str) -> tuple[sp.Expr, sp.Expr, sp.Expr]:
    if not isinstance(raw, list) or len(raw) != 3:
        rd.fail(key, "must be a list of three expressions [x, y, z]")
    return tuple(rd.expr(v, f"{key}[{i}]") for i, v in enumerate(raw))


def _support(rd: _Reader, raw: Any, key: str) -> SupportPoint:
    t = rd.table(raw, key, {"name", "position", "normal_load"}, set())
    return SupportPoint(rd.label(t["name"], f"{key}.name"),
                        rd.vector2(t["position"], f"{key}.position"),
                        rd.identifier(t["normal_load"], f"{key}.normal_load"))


def _check_names(rd, parameters, pose, wheels, castors, trailers=()):
    """Coordinates, torques, loads and friction forces are new symbols: no clash at all.

    Every coordinate also makes ``<name>_dot`` and ``<name>_ddot``; every wheel makes
    its friction forces ``T<name>`` and ``T0<name>``; gravity is ``g`` unless it is a
    parameter.
    """
    keyed = [(w, f"wheel[{i}]") for i, w in enumerate(wheels)]
    keyed += [(w, f"trailer[{i}].wheel[{j}]") for i, t in enumerate(trailers)
              for j, w in enumerate(t.wheels)]
    for w, key in keyed:
        first = next(k for v, k in keyed if v.name == w.name)
        if first != key:
            rd.fail(f"{key}.name", f"wheel name {w.name!r} is already used by {first}.name")
    seen: dict[str, str] = {}
    for w, key in keyed:
        for force, what in ((f"T{w.name}", "rolling"), (f"T0{w.name}", "lateral")):
            if force in seen:
                rd.fail(f"{key}.name", f"wheel name {w.name!r} makes the friction force "
                        f"{force!r}, already {seen[force]}")
            seen[force] = f"the {what} friction force of {key} ({force})"
    if "g" not in parameters:
        seen["g"] = "the gravitational acceleration (add parameters.g to set it)"
    entries = [(p, f"parameters.{p}") for p in parameters]
    entries += [(p, f"robot.pose[{i}]") for i, p in enumerate(pose)]
    for w, key in keyed:
        entries += [(w.angle, f"{key}.angle"), (w.normal_load, f"{key}.normal_load")]
        entries += [(w.swivel, f"{key}.swivel")] if w.swivel else []
        entries += [(w.torque, f"{key}.torque")] if w.torque else []
        entries += [(w.steering_torque, f"{key}.steering_torque")] if w.steering_torque else []
    entries += [(t.heading, f"trailer[{i}].heading") for i, t in enumerate(trailers)]
    entries += [(c.normal_load, f"passive_castor[{i}].normal_load") for i, c in enumerate(castors)]
    for name, key in entries:
        if name in seen:
            rd.fail(key, f"name {name!r} is already used by {seen[name]}")
        if name.endswith(_RESERVED_SUFFIXES):
            rd.fail(key, f"name {name!r} must not end in '_dot' or '_ddot' "
                    "(reserved for speeds and accelerations)")
        seen[name] = key
