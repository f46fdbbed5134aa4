"""What the robot sends, as bytes: SIPs, the handshake's replies, the config, laser and
simulator packets (and the SIP's reading, for clients and tests).

Everything inside appell is SI; the conversions to the wire's units (mm, mm/s,
2*pi/4096 rad, 0.1 deg/s, 0.1 V, ms) happen here.  The framing is :mod:`.protocol`'s.
"""
from __future__ import annotations

import math
import struct
from dataclasses import dataclass

from .protocol import Packet, SYNC0, SYNC1, SYNC2, packet

#: packet IDs sent by the robot
SIP_STOPPED = 0x32
SIP_MOVING = 0x33
CONFIG_ID = 0x20
LASER_ID = 0x60              # a simulated laser's readings, with the odometric pose
LASER_EXTENDED_ID = 0x61     # the same with a reflectance byte per reading, no pose
SIMSTAT_ID = 0x62
#: readings in one laser packet (MobileSim's)
LASER_PER_PACKET = 32

#: THPOS unit: a full turn is 4096 units
ANGLE_UNIT = 2 * math.pi / 4096


def _int(value: float, lo: int, hi: int) -> int:
    """``value`` rounded and clamped to [lo, hi]; NaN gives 0 (or lo if 0 is outside)."""
    if math.isnan(value):
        return min(max(0, lo), hi)
    if value >= hi:
        return hi
    if value <= lo:
        return lo
    return min(max(round(value), lo), hi)


def _u8(v):
    return _int(v, 0, 0xFF)


def _u16(v):
    return _int(v, 0, 0xFFFF)


def _i16(v):
    return _int(v, -0x8000, 0x7FFF)


def position_mm15(metres: float) -> int:
    """XPOS/YPOS: the position in mm modulo 0x8000 (15 bits), so that a client's
    wrap-around detection follows the robot across the wrap, negative positions too."""
    if not math.isfinite(metres):
        return 0
    return round(metres * 1000) % 0x8000


def angle_units(theta: float) -> int:
    """THPOS: the angle in units of 2*pi/4096, wrapped to (-pi, pi], i.e. -2047..2048."""
    if not math.isfinite(theta):
        return 0
    units = round(math.remainder(theta, 2 * math.pi) / ANGLE_UNIT)
    return (units + 2047) % 4096 - 2047


@dataclass(frozen=True)
class SipState:
    """What a SIP reports, in SI units: pose (m, m, rad), wheel speeds (m/s), battery (V),
    rotational velocity (rad/s), lateral velocity (m/s), temperature (deg C or None),
    state of charge (fraction 0..1, or None: not reported) and the robot's clock (s)."""

    x: float
    y: float
    theta: float
    left: float
    right: float
    battery: float
    stall_left: bool
    stall_right: bool
    motors_enabled: bool
    estop: bool
    moving: bool
    rotvel: float
    lateral_velocity: float = 0.0
    temperature: float | None = None
    state_of_charge: float | None = None
    uc_time: float = 0.0
    sonar_on: bool = False                  # FLAGS bits 1-4: the sonar arrays are on
    sonar: tuple[tuple[int, float], ...] = ()   # new readings: (transducer, range m)


# Mandatory part (amigo-sh: every conversion factor 1 except the angle):
# XPOS u16, YPOS u16, THPOS i16, LVEL i16, RVEL i16, BATTERY u8, STALL/BUMP i16,
# CONTROL i16, FLAGS u16, COMPASS u8, SONAR COUNT u8.
_SIP_MAIN = struct.Struct("<HHhhhBhhHBB")
# Optional tail, in the order ARIA reads it: GRIP_STATE, ANPORT, ANALOG, DIGIN, DIGOUT u8;
# BATTERYx10 u16; CHARGESTATE u8; ROTVEL i16; FAULTFLAGS u16; LATVEL i16;
# TEMPERATURE i8; STATE OF CHARGE u8; uC time u32; FLAGS3 u32.
_SIP_TAIL = struct.Struct("<BBBBBHBhHhbBII")
_TAIL_GROUPS = (  # (name, format) as the client reads them, each only if bytes remain
    (("grip_state", "anport", "analog", "digin", "digout"), "<BBBBB"),
    (("battery_x10",), "<H"), (("charge_state",), "<B"), (("rotvel",), "<h"),
    (("fault_flags",), "<H"), (("latvel",), "<h"), (("temperature",), "<b"),
    (("state_of_charge",), "<B"), (("uc_time",), "<I"), (("flags3",), "<I"),
)
#: TEMPERATURE value meaning "unknown"
TEMPERATURE_UNKNOWN = -127
FLAG_MOTORS = 1 << 0
FLAG_SONAR = 0b11110                    # bits 1-4: sonar arrays 1-4 on
FLAG_ESTOP = 1 << 5
#: the most sonar readings one SIP carries (the oldest are dropped beyond)
MAX_SIP_SONAR = 32
STALL_LEFT = 1 << 0
STALL_RIGHT = 1 << 8


def sip(state: SipState) -> bytes:
    """The standard SIP for ``state``, as a whole packet: ID 0x33 moving, 0x32 stopped.

    Every value is rounded and clamped to its field's range (non-finite values never
    raise). After SONAR COUNT come the sonar readings (number u8, range u16 mm; at most
    MAX_SIP_SONAR, the newest). The tail is sent in full: GRIP_STATE..DIGOUT 0,
    BATTERYx10 = battery in 0.1 V, CHARGESTATE 0 (not charging), ROTVEL in 0.1 deg/s,
    FAULTFLAGS 0, LATVEL in mm/s, TEMPERATURE in deg C (-127 if unknown; known values
    clamped to -126..127), STATE OF CHARGE in percent (0, which ARIA takes as "no state
    of charge", if None), uC time in microseconds modulo 2**32 (ARIA reads it as
    microseconds), FLAGS3 0.
    """
    stall = (STALL_LEFT if state.stall_left else 0) | (STALL_RIGHT if state.stall_right else 0)
    flags = ((FLAG_MOTORS if state.motors_enabled else 0) | (FLAG_ESTOP if state.estop else 0)
             | (FLAG_SONAR if state.sonar_on else 0))
    readings = state.sonar[-MAX_SIP_SONAR:]
    main = _SIP_MAIN.pack(
        position_mm15(state.x), position_mm15(state.y), angle_units(state.theta),
        _i16(state.left * 1000), _i16(state.right * 1000), _u8(state.battery * 10),
        stall, 0, flags, 0, len(readings))
    main += b"".join(struct.pack("<BH", _u8(n), _u16(r * 1000)) for n, r in readings)
    temperature = (TEMPERATURE_UNKNOWN if state.temperature is None
                   else _int(state.temperature, TEMPERATURE_UNKNOWN + 1, 0x7F))
    soc = 0 if state.state_of_charge is None else _int(state.state_of_charge * 100, 0, 100)
    clock = round(state.uc_time * 1e6) % (1 << 32) if math.isfinite(state.uc_time) else 0
    tail = _SIP_TAIL.pack(
        0, 0, 0, 0, 0, _u16(state.battery * 10), 0, _i16(math.degrees(state.rotvel) * 10),
        0, _i16(state.lateral_velocity * 1000), temperature, soc, clock, 0)
    sip_id = SIP_MOVING if state.moving else SIP_STOPPED
    return packet(bytes((sip_id,)) + main + tail)


def parse_sip(pkt: Packet) -> dict:
    """Decode a SIP back to SI values (for the server's own tests).

    Keys: ``moving``, ``x``, ``y`` (m, from the 15-bit fields: 0 <= x < 32.768),
    ``theta`` (rad, as sent), ``left``, ``right`` (m/s), ``battery`` (V), ``stall_left``,
    ``stall_right``, ``motors_enabled``, ``estop``, ``sonar`` (list of (number, range m)),
    then those of the tail that are present: ``battery_precise`` (V), ``charge_state``,
    ``rotvel`` (rad/s), ``fault_flags``, ``lateral_velocity`` (m/s), ``temperature``
    (deg C or None), ``state_of_charge`` (fraction or None), ``uc_time`` (s), ``flags3``;
    and ``raw``, every field as the integer on the wire. ValueError if not a SIP.
    """
    if pkt.id not in (SIP_STOPPED, SIP_MOVING):
        raise ValueError(f"packet 0x{pkt.id:02x} is not a SIP")
    data = pkt.data
    if len(data) < _SIP_MAIN.size:
        raise ValueError(f"SIP too short ({len(data)} bytes)")
    names = ("xpos", "ypos", "thpos", "lvel", "rvel", "battery", "stall", "control",
             "flags", "compass", "sonar_count")
    raw = dict(zip(names, _SIP_MAIN.unpack_from(data), strict=True))
    at = _SIP_MAIN.size
    sonar = []
    for _ in range(raw["sonar_count"]):
        if at + 3 > len(data):
            raise ValueError("SIP sonar readings truncated")
        number, rng = struct.unpack_from("<BH", data, at)
        sonar.append((number, rng / 1000))
        at += 3
    for group, fmt in _TAIL_GROUPS:
        size = struct.calcsize(fmt)
        if at + size > len(data):
            break
        raw.update(zip(group, struct.unpack_from(fmt, data, at), strict=True))
        at += size
    out = {
        "moving": pkt.id == SIP_MOVING,
        "x": raw["xpos"] / 1000, "y": raw["ypos"] / 1000, "theta": raw["thpos"] * ANGLE_UNIT,
        "left": raw["lvel"] / 1000, "right": raw["rvel"] / 1000, "battery": raw["battery"] / 10,
        "stall_left": bool(raw["stall"] & STALL_LEFT),
        "stall_right": bool(raw["stall"] & STALL_RIGHT),
        "motors_enabled": bool(raw["flags"] & FLAG_MOTORS),
        "estop": bool(raw["flags"] & FLAG_ESTOP),
        "sonar": sonar,
        "raw": raw,
    }
    if "battery_x10" in raw:
        out["battery_precise"] = raw["battery_x10"] / 10
    if "charge_state" in raw:
        out["charge_state"] = raw["charge_state"]
    if "rotvel" in raw:
        out["rotvel"] = math.radians(raw["rotvel"] / 10)
    if "fault_flags" in raw:
        out["fault_flags"] = raw["fault_flags"]
    if "latvel" in raw:
        out["lateral_velocity"] = raw["latvel"] / 1000
    if "temperature" in raw:
        t = raw["temperature"]
        out["temperature"] = None if t == TEMPERATURE_UNKNOWN else t
    if "state_of_charge" in raw:
        s = raw["state_of_charge"]
        out["state_of_charge"] = None if s == 0 else s / 100
    if "uc_time" in raw:
        out["uc_time"] = raw["uc_time"] / 1e6
    if "flags3" in raw:
        out["flags3"] = raw["flags3"]
    return out


# -- handshake and configuration --------------------------------------------------------

def sync_reply(step: int, name: str = "appell", robot_type: str = "Pioneer",
               subtype: str = "amigo-sh") -> bytes:
    """The robot's answer to SYNC0, SYNC1 (an echo of the ID) or SYNC2 (ID 2 followed by
    the robot's name, type and subtype, each NUL-terminated). ValueError for another step."""
    if step in (SYNC0, SYNC1):
        return packet(bytes((step,)))
    if step == SYNC2:
        return packet(bytes((SYNC2,)) + b"".join(_cstring(s) for s in (name, robot_type, subtype)))
    raise ValueError(f"the handshake has steps 0, 1 and 2, not {step!r}")


def _cstring(text: str) -> bytes:
    raw = str(text).encode("utf-8")
    if b"\0" in raw:
        raise ValueError(f"a protocol string cannot contain NUL: {text!r}")
    return raw + b"\0"


#: The config packet's fields in wire order: (name, type), the type a struct code or "str"
#: (NUL-terminated). The doc's list runs to ShutdownVolts; the rest is what ARIA's
#: ArRobotConfigPacketReader goes on to read. Values are in the wire's units (mm, deg,
#: ms, 0.1 V), not SI.
CONFIG_FIELDS: tuple[tuple[str, str], ...] = (
    ("Type", "str"), ("Subtype", "str"), ("Serial", "str"), ("FourMots", "B"),
    ("RotVelTop", "H"), ("TransVelTop", "H"), ("RotAccTop", "H"), ("TransAccTop", "H"),
    ("PwmMax", "H"), ("Name", "str"), ("SipCycle", "B"), ("HostBaud", "B"),
    ("Aux1Baud", "B"), ("HasGripper", "H"), ("FrontSonar", "H"), ("RearSonar", "B"),
    ("LowBattery", "H"), ("RevCount", "H"), ("Watchdog", "H"), ("NormalMPacs", "B"),
    ("StallVal", "H"), ("StallCount", "H"), ("JoyVel", "H"), ("JoyRotVel", "H"),
    ("RotVelMax", "H"), ("TransVelMax", "H"), ("RotAccel", "H"), ("RotDecel", "H"),
    ("RotKP", "H"), ("RotKV", "H"), ("RotKI", "H"), ("TransAccel", "H"),
    ("TransDecel", "H"), ("TransKP", "H"), ("TransKV", "H"), ("TransKI", "H"),
    ("FrontBumps", "B"), ("RearBumps", "B"), ("Charger", "B"), ("SonarCycle", "B"),
    ("AutoBaud", "B"), ("GyroType", "B"), ("DriftFactor", "h"), ("Aux2Baud", "B"),
    ("Aux3Baud", "B"), ("TicksMM", "H"), ("ShutdownVolts", "H"),
    # ARIA's reader continues with these
    ("FirmwareVersion", "str"), ("GyroCW", "H"), ("GyroCCW", "H"),
    ("KinematicsDelay", "B"), ("LatVelTop", "H"), ("LatAccTop", "H"), ("LatVelMax", "H"),
    ("LatAccel", "H"), ("LatDecel", "H"), ("PowerbotChargeThreshold", "H"),
    ("PDBPort", "B"), ("GyroRateLimit", "H"), ("HighTemperatureShutdown", "b"),
    ("PowerBits", "H"), ("BatteryType", "B"), ("StateOfChargeLow", "H"),
    ("StateOfChargeShutdown", "H"), ("FirmwareBootloaderVersion", "str"),
    ("ConfigFlags", "I"), ("GyroFWVersion", "h"),
)

#: Defaults for an amigo-sh. Limits from ARIA's amigo-sh parameters (MaxVelocity
#: 1000 mm/s, MaxRVelocity 300 deg/s) and MobileSim's AmigoBot model (0.75 m/s,
#: 0.3 / 0.75 m/s^2, 0.87 / 2.5 rad/s^2 = 50 / 143 deg/s^2): the *Top values, which ARIA
#: takes as hard limits, are the largest of these. Firmware tuning values the emulator
#: has no figure for (PID gains, stall detection, joystick, gyro) are 0.
CONFIG_DEFAULTS: dict[str, int | str] = {
    "Type": "Pioneer", "Subtype": "amigo-sh", "Serial": "appell", "FourMots": 0,
    "RotVelTop": 300, "TransVelTop": 1000, "RotAccTop": 143, "TransAccTop": 750,
    "PwmMax": 1000, "Name": "appell", "SipCycle": 100, "HostBaud": 0, "Aux1Baud": 0,
    "HasGripper": 0, "FrontSonar": 1, "RearSonar": 1,
    "LowBattery": 110, "RevCount": 0, "Watchdog": 2000, "NormalMPacs": 0,
    "StallVal": 0, "StallCount": 0, "JoyVel": 0, "JoyRotVel": 0,
    "RotVelMax": 300, "TransVelMax": 750, "RotAccel": 50, "RotDecel": 143,
    "RotKP": 0, "RotKV": 0, "RotKI": 0, "TransAccel": 300, "TransDecel": 750,
    "TransKP": 0, "TransKV": 0, "TransKI": 0,
    "FrontBumps": 0, "RearBumps": 0, "Charger": 0, "SonarCycle": 0, "AutoBaud": 0,
    "GyroType": 0, "DriftFactor": 0, "Aux2Baud": 0, "Aux3Baud": 0,
    # ~0.51 mm per encoder tick (amigo's DistConvFactor 0.5083): 2 ticks per mm
    "TicksMM": 2, "ShutdownVolts": 100,
    "FirmwareVersion": "appell", "GyroCW": 0, "GyroCCW": 0, "KinematicsDelay": 0,
    "LatVelTop": 0, "LatAccTop": 0, "LatVelMax": 0, "LatAccel": 0, "LatDecel": 0,
    "PowerbotChargeThreshold": 0, "PDBPort": 0, "GyroRateLimit": 0,
    "HighTemperatureShutdown": -128, "PowerBits": 0, "BatteryType": 0,
    "StateOfChargeLow": 0, "StateOfChargeShutdown": 0, "FirmwareBootloaderVersion": "",
    "ConfigFlags": 0, "GyroFWVersion": 0,
}

_CONFIG_NAMES = {name.lower(): name for name, _ in CONFIG_FIELDS}
_RANGES = {"B": (0, 0xFF), "b": (-0x80, 0x7F), "H": (0, 0xFFFF), "h": (-0x8000, 0x7FFF),
           "I": (0, 0xFFFFFFFF)}


def config_packet(**values) -> bytes:
    """The config packet (ID 0x20) with CONFIG_DEFAULTS overridden by ``values``.

    Keywords are field names of CONFIG_FIELDS, matched without regard to case (``type``,
    ``RotVelTop``...), with values in the wire's units. Numbers are rounded and clamped
    to their field's range; strings are sent NUL-terminated. TypeError for an unknown
    field, ValueError if the strings make the packet too long.
    """
    fields = dict(CONFIG_DEFAULTS)
    for key, value in values.items():
        name = _CONFIG_NAMES.get(key.lower())
        if name is None:
            raise TypeError(f"config_packet() has no field {key!r}")
        fields[name] = value
    body = bytearray((CONFIG_ID,))
    for name, kind in CONFIG_FIELDS:
        value = fields[name]
        if kind == "str":
            body += _cstring(value)
        else:
            lo, hi = _RANGES[kind]
            body += struct.pack("<" + kind, _int(float(value), lo, hi))
    return packet(bytes(body))


# -- the simulated laser and SIMSTAT ------------------------------------------------------

def laser_packets(ranges, extended: bool, pose=(0.0, 0.0, 0.0)) -> list[bytes]:
    """A whole scan (``ranges`` in m, from the scan's start angle on) as the packets of
    ARIA's ArSimulatedLaser: LASER_PER_PACKET readings each.

    0x61 (``extended``): total u16, first u16, n u8, n x (range u16 mm, reflectance u8,
    two u8 0), laser index u8 0, flags u8 0.  0x60: x i16 mm, y i16 mm, th i16 deg (the
    odometric pose), total u16, first u16, n u8, n x range u16 mm.
    """
    mm = [_u16(r * 1000) for r in ranges]
    total, out = len(mm), []
    for first in range(0, max(total, 1), LASER_PER_PACKET):
        chunk = mm[first:first + LASER_PER_PACKET]
        head = struct.pack("<HHB", total, first, len(chunk))
        if extended:
            body = bytes((LASER_EXTENDED_ID,)) + head + b"".join(
                struct.pack("<HBBB", r, 0, 0, 0) for r in chunk) + b"\0\0"
        else:
            x, y, th = pose
            body = (bytes((LASER_ID,)) + struct.pack("<hhh", _i16(x * 1000), _i16(y * 1000),
                                                     _i16(math.degrees(th)))
                    + head + b"".join(struct.pack("<H", r) for r in chunk))
        out.append(packet(body))
    return out


def simstat_packet(true_pose, sim_ms: int, real_ms: int) -> bytes:
    """SIMSTAT (0x62), MobileSim's answer to SIM_STAT: two empty strings, flags u32 0
    (no georeference, no odometry error), the simulation and real intervals and the last
    one (u16 ms), the true pose x, y, z (i32 mm), th (i32 deg), then latitude,
    longitude, altitude and DOP (i32, 0 and -1: no georeference) and the odometry
    errors x, y, th (i32, 0)."""
    x, y, th = true_pose
    body = (bytes((SIMSTAT_ID,)) + b"\0\0" + struct.pack("<I", 0)
            + struct.pack("<HHH", _u16(sim_ms), _u16(real_ms), _u16(real_ms))
            + struct.pack("<iiii", _int(x * 1000, -2**31, 2**31 - 1),
                          _int(y * 1000, -2**31, 2**31 - 1), 0,
                          _int(math.degrees(th), -2**31, 2**31 - 1))
            + struct.pack("<iiii", 0, 0, 0, -1) + struct.pack("<iii", 0, 0, 0))
    return packet(body)
