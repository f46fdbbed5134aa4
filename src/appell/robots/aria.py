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

import math
import re
from dataclasses import dataclass
from typing import Any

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
}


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


def default_motion(limits: dict) -> dict[str, float]:
    """MobileSim's AmigoBot profile (0.75 m/s, 0.3 / 0.75 m/s^2, 300 deg/s,
    0.87 / 2.5 rad/s^2), within the robot file's [limits]."""
    top_speed = limits.get("max_speed", 1.0)
    top_turn = limits.get("max_turn_rate", math.radians(300))
    return {"max_speed": min(0.75, top_speed), "acceleration": 0.3, "deceleration": 0.75,
            "max_turn_rate": min(math.radians(300), top_turn), "turn_acceleration": 0.87,
            "turn_deceleration": 2.5, "top_speed": top_speed, "top_turn_rate": top_turn}


def emulator_of(spec) -> EmulatorSpec:
    """The robot's EmulatorSpec: from its file, or the defaults for a spec built in Python."""
    if spec.emulator is not None:
        return spec.emulator
    return EmulatorSpec("Pioneer", spec.name, "appell", **default_motion(spec.limits))


def parse_emulator(rd, raw: Any, name: str, limits: dict) -> EmulatorSpec:
    """The [emulator] table of a robot file (``rd``: the file's reader, for messages)."""
    if raw is None:
        raw = {}
    rd.table(raw, "emulator", set(), {"type", "subtype", "serial", *MOTION})
    words = {}
    for key, default in (("type", "Pioneer"), ("subtype", name), ("serial", "appell")):
        value = rd.string(raw.get(key, default), f"emulator.{key}")
        if not WORD_PATTERN.fullmatch(value):
            rd.fail(f"emulator.{key}", f"{value[:40]!r} is not allowed ({_WORD_RULE})")
        words[key] = value
    motion = default_motion(limits)
    for key in MOTION:
        if key in raw:
            motion[key] = rd.positive(rd.expr(raw[key], f"emulator.{key}"), f"emulator.{key}",
                                      key.replace("_", " "))
    for limit, top in (("max_speed", "top_speed"), ("max_turn_rate", "top_turn_rate")):
        if motion[limit] > motion[top]:
            rd.fail(f"emulator.{limit}", f"{motion[limit]:g} is above {top} "
                    f"{motion[top]:g}, which the firmware cannot exceed")
    return EmulatorSpec(**words, **motion)
