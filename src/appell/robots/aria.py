"""What an emulated robot tells its clients: the robot file's optional [emulator] table.

ARIA programs learn the robot from the emulator: ``type`` and ``subtype`` come in
the handshake (SYNC2) and the config packet, and ARIA loads its parameter file
``params/<subtype>.p`` from the subtype, so a Pioneer 3-DX must not say
``amigo-sh``.  ``serial`` is the config packet's serial number.  The motion
figures are the firmware's defaults at the start of every connection (what SETV,
SETA, SETRV and SETRA change for the rest of it) and its hard limits (the config
packet's ``*Top`` values, which SETV and SETRV cannot exceed); all SI.

Without the table a robot announces type Pioneer and its own name as subtype (ARIA
then warns and uses its generic parameters rather than another robot's), and takes
MobileSim's AmigoBot profile within the robot file's [limits].
"""
from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass
from typing import Any

from ..errors import AppellError

#: type, subtype and serial: what ARIA may put in a file name (params/<subtype>.p)
WORD_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,31}")
_WORD_RULE = "1 to 32 ASCII letters, digits, '_', '.' or '-', not starting with a symbol"

#: The motion figures (SI) and what each is, as the docs list them.
MOTION = {
    "max_speed": "TransVelMax: translational velocity limit at connection, m/s",
    "acceleration": "TransAccel: translational acceleration, m/s^2",
    "deceleration": "TransDecel: translational deceleration, m/s^2",
    "max_turn_rate": "RotVelMax: rotational velocity limit at connection, rad/s",
    "turn_acceleration": "RotAccel: rotational acceleration, rad/s^2",
    "turn_deceleration": "RotDecel: rotational deceleration, rad/s^2",
    "top_speed": "TransVelTop: the hard translational limit, m/s",
    "top_turn_rate": "RotVelTop: the hard rotational limit, rad/s",
    "max_lateral_speed": "LatVelMax: lateral velocity limit at connection, m/s (holonomic)",
    "lateral_acceleration": "LatAccel: lateral acceleration, m/s^2 (holonomic)",
    "lateral_deceleration": "LatDecel: lateral deceleration, m/s^2 (holonomic)",
    "top_lateral_speed": "LatVelTop: the hard lateral limit, m/s (holonomic)",
}
#: The physical range of every [emulator] figure (SI), beyond which no robot goes and the
#: emulator's loop would be asked for work without end (a sonar cycle of 1e-300 s fires
#: 1e297 transducers a step): (low, high, unit).
SPEED, ACCEL, TURN, TURN_ACCEL = (1e-3, 20.0, "m/s"), (1e-3, 100.0, "m/s^2"), \
    (1e-3, 50.0, "rad/s"), (1e-3, 500.0, "rad/s^2")
RANGES = {
    "max_speed": SPEED, "top_speed": SPEED, "max_lateral_speed": SPEED,
    "top_lateral_speed": SPEED, "acceleration": ACCEL, "deceleration": ACCEL,
    "lateral_acceleration": ACCEL, "lateral_deceleration": ACCEL, "max_turn_rate": TURN,
    "top_turn_rate": TURN, "turn_acceleration": TURN_ACCEL, "turn_deceleration": TURN_ACCEL,
    "sonar.max_range": (0.05, 100.0, "m"), "sonar.min_range": (1e-3, 10.0, "m"),
    "sonar.beam_width": (1e-3, math.pi, "rad"), "sonar.specular_angle": (1e-3, math.pi / 2, "rad"),
    "sonar.cycle": (1e-3, 1.0, "s"), "sonar.noise": (0.0, 1.0, "m"),
    "sonar.diffuse": (0.0, 1.0, ""),
    "laser.max_range": (0.1, 100.0, "m"), "laser.noise": (0.0, 1.0, "m"),
    "laser.increment": (math.radians(0.01), math.pi, "rad"),
    "laser.x": (-10.0, 10.0, "m"), "laser.y": (-10.0, 10.0, "m"),
    "laser.heading": (-2 * math.pi, 2 * math.pi, "rad"),
    "laser.start": (-math.pi, math.pi, "rad"), "laser.end": (-math.pi, math.pi, "rad"),
    "point": (-10.0, 10.0, "m"),            # an outline vertex or a transducer's x, y
    "heading": (-2 * math.pi, 2 * math.pi, "rad"),     # a transducer's
}


def _within(rd, value: float, key: str, figure: str) -> float:
    """``value`` if it lies in RANGES[figure], else a refusal naming ``key``."""
    low, high, unit = RANGES[figure]
    if not low <= value <= high:
        rd.fail(key, f"{value:g} {unit} is outside {low:g}..{high:g} {unit}, the range of "
                "a real robot's figure")
    return value


#: each translational figure's lateral twin, which takes its value unless the file sets it
LATERAL = {"max_speed": "max_lateral_speed", "acceleration": "lateral_acceleration",
           "deceleration": "lateral_deceleration", "top_speed": "top_lateral_speed"}


#: The sonar models (appell.emulator.sonar): appell's echo (the default: the cone's
#: mirror-like echoes and, weaker, the diffuse ones of oblique walls), the strict beam (the
#: mirror-like echoes only) and MobileSim's axis (the nearest obstacle on the axis).
SONAR_MODELS = ("echo", "beam", "axis")
MAX_SONAR_UNITS = 32
MAX_OUTLINE_VERTICES = 64


@dataclass(frozen=True)
class SonarSpec:
    """The sonar ring ([emulator.sonar]): transducers (x, y in m, heading in rad, in the
    robot's frame at A) in firing order, one fired every ``cycle`` s."""
    units: tuple[tuple[float, float, float], ...]
    max_range: float = 5.0                      # m: MobileSim's; no echo reads this
    min_range: float = 0.1                      # m: closer echoes read this
    beam_width: float = math.radians(30)        # rad: the whole cone
    specular_angle: float = math.radians(20)    # rad: a smooth wall seen more obliquely
    cycle: float = 0.04                         # s per transducer (the firmware's 40 ms)
    noise: float = 0.001                        # m: standard deviation of a reading
    #: the echo model's diffuse reflectivity: an oblique wall at incidence phi echoes with
    #: diffuse cos(phi) of a head-on wall's strength (0: a mirror, the beam model)
    diffuse: float = 0.05
    model: str = "echo"


def with_sonar_model(emulator, model: str, robot: str = "the robot"):
    """``emulator`` (an EmulatorSpec) with its sonar read by ``model`` instead (a
    ``--sonar`` option); an AppellError for a robot without sonar or an unknown model."""
    if model not in SONAR_MODELS:
        raise AppellError(f"--sonar {model[:40]!r}: not a sonar model (one of "
                          f"{', '.join(SONAR_MODELS)})")
    if emulator.sonar is None:
        raise AppellError(f"--sonar {model}: {robot} has no sonar ([emulator.sonar])")
    return dataclasses.replace(emulator, sonar=dataclasses.replace(emulator.sonar,
                                                                   model=model))


@dataclass(frozen=True)
class LaserSpec:
    """A scanning laser ([emulator.laser]): its pose on the robot (m, rad), range (m),
    noise (m, standard deviation) and the scan a client gets until it asks for another
    (start, end, increment, rad; ARIA sends its own at connection)."""
    x: float = 0.0
    y: float = 0.0
    heading: float = 0.0
    max_range: float = 32.0                     # m: the SICK LMS200's 32 m (MobileSim)
    noise: float = 0.005                        # m
    start: float = -math.pi / 2
    end: float = math.pi / 2
    increment: float = math.radians(1)


@dataclass(frozen=True)
class EmulatorSpec:
    """The [emulator] table, defaults filled in (SI units)."""
    type: str
    subtype: str
    serial: str
    max_speed: float
    acceleration: float
    deceleration: float
    max_turn_rate: float
    turn_acceleration: float
    turn_deceleration: float
    top_speed: float
    top_turn_rate: float
    max_lateral_speed: float
    lateral_acceleration: float
    lateral_deceleration: float
    top_lateral_speed: float
    outline: tuple[tuple[float, float], ...] = ()    # polygon in the robot's frame, m
    sonar: SonarSpec | None = None
    laser: LaserSpec | None = None


def default_motion(limits: dict) -> dict[str, float]:
    """MobileSim's AmigoBot profile (0.75 m/s, 0.3 / 0.75 m/s^2, 300 deg/s,
    0.87 / 2.5 rad/s^2), within the robot file's [limits]; a holonomic base strafes with
    the translational figures."""
    top_speed = limits.get("max_speed", 1.0)
    top_turn = limits.get("max_turn_rate", math.radians(300))
    motion = {"max_speed": min(0.75, top_speed), "acceleration": 0.3, "deceleration": 0.75,
              "max_turn_rate": min(math.radians(300), top_turn), "turn_acceleration": 0.87,
              "turn_deceleration": 2.5, "top_speed": top_speed, "top_turn_rate": top_turn}
    return motion | {lateral: motion[key] for key, lateral in LATERAL.items()}


def emulator_of(spec) -> EmulatorSpec:
    """The robot's EmulatorSpec: from its file, or the defaults for a spec built in Python."""
    if spec.emulator is not None:
        return spec.emulator
    return EmulatorSpec("Pioneer", spec.name, "appell", **default_motion(spec.limits))


def outline_of(spec) -> tuple[tuple[float, float], ...]:
    """The robot's outline: its file's, or else the rectangle around its wheels (their
    contact points or swivel axes, one radius ahead and behind, half a radius aside) and
    its passive castors."""
    outline = emulator_of(spec).outline
    if outline:
        return outline
    values = spec.values()
    xs, ys = [], []
    for w in spec.wheels:
        x, y = (float(c.xreplace(values)) for c in w.position)
        r = float(w.radius.xreplace(values))
        xs += [x - r, x + r]
        ys += [y - r / 2, y + r / 2]
    for c in spec.passive_castors:
        x, y = (float(v.xreplace(values)) for v in c.position)
        xs.append(x)
        ys.append(y)
    x0, x1, y0, y1 = min(xs), max(xs), min(ys), max(ys)
    return ((x1, y1), (x0, y1), (x0, y0), (x1, y0))


def parameter_file(spec, half_track: float, lateral: bool) -> str:
    """The ARIA parameter file (``params/<subtype>.p``) of the robot as the emulator serves it.

    ARIA connects only to a robot whose subtype it has parameters for, and sends LATVEL
    only to one whose file says ``HasLatVel true``; a robot of a new kind needs this file in
    ARIA's ``params`` directory.  It gives the outline's size, the top speeds, the
    conversion factors the emulator's SIPs use (amigo-sh's: every one 1 but the angle's;
    DiffConvFactor from ``half_track``, m), the lateral velocity and the sonar ring.
    Only validated words (type, subtype) and numbers go into it.
    """
    e = emulator_of(spec)
    outline = outline_of(spec)
    xs, ys = [p[0] for p in outline], [p[1] for p in outline]

    def mm(v: float) -> str:
        return f"{v * 1000:.1f}"

    lines = ["; ARIA robot parameters for appell's emulated " + e.subtype,
             "ConfigVersion 2.0", "Section General settings", f"Class {e.type}",
             f"Subclass {e.subtype}",
             f"RobotRadius {mm(max(math.hypot(x, y) for x, y in outline))}",
             f"RobotWidth {mm(max(ys) - min(ys))}", f"RobotLength {mm(max(xs) - min(xs))}",
             f"RobotLengthFront {mm(max(xs))}", f"RobotLengthRear {mm(-min(xs))}",
             # ARIA reads the top speeds as whole numbers (and rejects the file otherwise)
             "Holonomic true", f"MaxRVelocity {round(math.degrees(e.top_turn_rate))}",
             f"MaxVelocity {round(e.top_speed * 1000)}",
             f"MaxLatVelocity {round(e.top_lateral_speed * 1000) if lateral else 0}",
             "HasMoveCommand true", "Section Conversion factors",
             f"AngleConvFactor {2 * math.pi / 4096:.8f}", "DistConvFactor 1.0",
             "VelConvFactor 1.0", "RangeConvFactor 1.0",
             f"DiffConvFactor {1 / (half_track * 1000):.8f}", "Vel2Divisor 20",
             "Section Movement control parameters",
             f"HasLatVel {'true' if lateral else 'false'}", "Section Sonar parameters"]
    units = e.sonar.units if e.sonar is not None else ()
    lines.append(f"SonarNum {len(units)}")
    lines += [f"SonarUnit {i} {round(x * 1000)} {round(y * 1000)} {round(math.degrees(h))}"
              for i, (x, y, h) in enumerate(units)]
    return "\n".join(lines) + "\n"


def parse_emulator(rd, raw: Any, name: str, limits: dict) -> EmulatorSpec:
    """The [emulator] table of a robot file (``rd``: the file's reader, for messages)."""
    if raw is None:
        raw = {}
    rd.table(raw, "emulator", set(),
             {"type", "subtype", "serial", "outline", "sonar", "laser", *MOTION})
    words = {}
    # ARIA takes a robot whose serial is SIM for a simulator, and then talks to its
    # simulated laser: the serial says so exactly when the robot has one
    serial = "SIM" if "laser" in raw else "appell"
    for key, default in (("type", "Pioneer"), ("subtype", name), ("serial", serial)):
        value = rd.string(raw.get(key, default), f"emulator.{key}")
        if not WORD_PATTERN.fullmatch(value):
            rd.fail(f"emulator.{key}", f"{value[:40]!r} is not allowed ({_WORD_RULE})")
        words[key] = value
    motion = default_motion(limits)
    for key in MOTION:
        if key in raw:
            motion[key] = _within(rd, rd.positive(
                rd.expr(raw[key], f"emulator.{key}"), f"emulator.{key}",
                key.replace("_", " ")), f"emulator.{key}", key)
    for key, lateral in LATERAL.items():
        if key in raw and lateral not in raw:       # strafing as it drives, unless told
            motion[lateral] = motion[key]
    for limit, top in (("max_speed", "top_speed"), ("max_turn_rate", "top_turn_rate"),
                       ("max_lateral_speed", "top_lateral_speed")):
        if motion[limit] > motion[top]:
            rd.fail(f"emulator.{limit}", f"{motion[limit]:g} is above {top} "
                    f"{motion[top]:g}, which the firmware cannot exceed")
    outline = _outline(rd, raw.get("outline"))
    sonar = _sonar(rd, raw["sonar"]) if "sonar" in raw else None
    laser = _laser(rd, raw["laser"]) if "laser" in raw else None
    return EmulatorSpec(**words, **motion, outline=outline, sonar=sonar, laser=laser)


def _laser(rd, raw: Any) -> LaserSpec:
    key = "emulator.laser"
    fields = ("x", "y", "heading", "max_range", "noise", "start", "end", "increment")
    rd.table(raw, key, set(), set(fields))
    values = {}
    for name in fields:
        if name in raw:
            e = rd.expr(raw[name], f"{key}.{name}")
            check = {"max_range": rd.positive, "increment": rd.positive,
                     "noise": rd.nonnegative}.get(name)
            values[name] = _within(rd, check(e, f"{key}.{name}", name.replace("_", " "))
                                   if check else rd.value(e, f"{key}.{name}"),
                                   f"{key}.{name}", f"laser.{name}")
    spec = LaserSpec(**values)
    if not -math.pi <= spec.start < spec.end <= math.pi:
        rd.fail(f"{key}.start", f"the scan from {spec.start:g} to {spec.end:g} rad must lie "
                "within -pi..pi, start before end")
    if (spec.end - spec.start) / spec.increment > 1000:
        rd.fail(f"{key}.increment", "more than 1000 readings per scan")
    return spec


def _point_list(rd, raw: Any, key: str, width: int, limit: int) -> list[list[float]]:
    """Rows of x, y (m) and, with width 3, a heading (rad), each within RANGES."""
    if not isinstance(raw, list) or not raw:
        rd.fail(key, "must be a non-empty list")
    if len(raw) > limit:
        rd.fail(key, f"has {len(raw)} entries (at most {limit})")
    out = []
    for i, row in enumerate(raw):
        if not isinstance(row, list) or len(row) != width:
            rd.fail(f"{key}[{i}]", f"must be a list of {width} numbers or expressions")
        out.append([_within(rd, rd.value(rd.expr(v, f"{key}[{i}]"), f"{key}[{i}]"),
                            f"{key}[{i}]", "heading" if k == 2 else "point")
                    for k, v in enumerate(row)])
    return out


def _outline(rd, raw: Any) -> tuple[tuple[float, float], ...]:
    """The robot's outline: a simple polygon around A, its vertices in order."""
    if raw is None:
        return ()
    key = "emulator.outline"
    points = _point_list(rd, raw, key, 2, MAX_OUTLINE_VERTICES)
    if len(points) < 3:
        rd.fail(key, "an outline needs at least 3 vertices")
    xs, ys = [p[0] for p in points], [p[1] for p in points]
    area = sum(xs[i] * ys[i - 1] - xs[i - 1] * ys[i] for i in range(len(xs))) / 2
    if abs(area) < 1e-6:
        rd.fail(key, "the outline encloses no area")
    return tuple((float(x), float(y)) for x, y in points)


def _sonar(rd, raw: Any) -> SonarSpec:
    key = "emulator.sonar"
    fields = ("max_range", "min_range", "beam_width", "specular_angle", "cycle", "noise",
              "diffuse")
    rd.table(raw, key, {"units"}, {"model", *fields})
    units = tuple((float(x), float(y), float(h)) for x, y, h in
                  _point_list(rd, raw["units"], f"{key}.units", 3, MAX_SONAR_UNITS))
    values = {}
    for name in fields:
        if name in raw:
            e = rd.expr(raw[name], f"{key}.{name}")
            values[name] = _within(rd, (rd.nonnegative if name in ("noise", "diffuse")
                                        else rd.positive)(
                e, f"{key}.{name}", name.replace("_", " ")), f"{key}.{name}", f"sonar.{name}")
    model = rd.string(raw.get("model", SonarSpec.model), f"{key}.model")
    if model not in SONAR_MODELS:
        rd.fail(f"{key}.model", f"{model[:40]!r} is not a sonar model ({', '.join(SONAR_MODELS)})")
    spec = SonarSpec(units, model=model, **values)
    if spec.min_range >= spec.max_range:
        rd.fail(f"{key}.min_range", f"{spec.min_range:g} is not below max_range "
                f"{spec.max_range:g}")
    if spec.beam_width >= math.pi:
        rd.fail(f"{key}.beam_width", f"{spec.beam_width:g} rad: a cone narrower than pi")
    return spec
