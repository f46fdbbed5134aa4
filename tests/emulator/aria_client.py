"""An independent client of the AmigoBot / Pioneer wire protocol, for testing the emulator.

Written only from the protocol facts in ``docs/emulator-protocol.md`` (framing,
checksum, argument encodings, handshake, the standard SIP of the ``amigo-sh``
parameter file, the config packet, the commands), *not* from ``appell.emulator``: nothing here
imports the emulator, so the tests check the server against the spec rather than
against its own codec.  Blocking sockets; one reader thread per client
time-stamps every packet as it arrives (``time.monotonic()``) and queues it.

Or, given a ``clock`` (a simulated one: ``tests/emulator/simulated.py``), every time of
the client is that clock's: the clock's loop reads the socket and stamps the packets,
and the client's waits (``read_packet``, ``sips_for``, ``sleep``...) let the clock's
time run instead of the wall clock's.  A clock has ``now()``, ``sleep(s)``,
``wait(until, box)`` (let time run to ``until``, or until the queue ``box`` holds
something), ``attach(sock, on_readable)``, ``detach(sock)`` and ``delivered(box)``.

    c = AriaClient("127.0.0.1", 8101)
    info = c.handshake()            # SYNC0, SYNC1, SYNC2 -> name, type, subtype
    c.open()                        # SIPs start
    c.vel(300)                      # mm/s
    sip = c.next_sip()              # a Sip, SI units
    c.close()                       # CLOSE (SIPs stop), then the socket
"""
from __future__ import annotations

import itertools
import math
import queue
import re
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field

# -- commands (ID numbers from the protocol notes) ------------------------------------
SYNC0, SYNC1, SYNC2 = 0, 1, 2
PULSE, OPEN, CLOSE = 0, 1, 2
ENABLE, SETA, SETV, SETO, MOVE, ROTATE, SETRV, VEL, HEAD, DHEAD = 4, 5, 6, 7, 8, 9, 10, 11, 12, 13
SAY, CONFIG, ENCODER, RVEL, DCHEAD, SETRA, SONAR, STOP = 15, 18, 19, 21, 22, 23, 28, 29
DIGOUT, VEL2, IOREQUEST, BUMPSTALL, HOSTBAUD, ESTOP, GYRO = 30, 32, 40, 44, 50, 55, 58
SIM_SET_POSE, SIM_RESET, SIM_CTRL, SIM_STAT, SIM_MESSAGE, SIM_EXIT = 224, 225, 236, 237, 238, 239
LATVEL, LATACCEL = 110, 113          # lateral-capable robots (Seekur): mm/s; +accel/-decel

SIP_STOPPED, SIP_MOVING, CONFIG_PACKET = 0x32, 0x33, 0x20

INTARG, NINTARG, STRARG = 0x3B, 0x1B, 0x2B

# amigo-sh conversion factors
ANGLE_CONV = 2 * math.pi / 4096      # rad per THPOS unit (the file says 0.001534)
DIST_CONV = 1.0                      # mm per XPOS unit
VEL_CONV = 1.0                       # mm/s per LVEL unit
DIFF_CONV = 0.011                    # (R - L) / 2 x DiffConv -> rad/s (from mm/s)
VEL2_DIVISOR = 20                    # mm/s per VEL2 byte unit

HEADER = b"\xfa\xfb"


# -- framing ------------------------------------------------------------------------------
def checksum(body: bytes) -> int:
    """The robot's checksum over ID + data: big-endian 16-bit word sum, odd byte XORed."""
    c, i, n = 0, 0, len(body)
    while n > 1:
        c = (c + ((body[i] << 8) | body[i + 1])) & 0xFFFF
        i += 2
        n -= 2
    if n:
        c ^= body[i]
    return c


def frame(packet_id: int, data: bytes = b"") -> bytes:
    """A whole packet: FA FB COUNT ID data CHK_hi CHK_lo."""
    body = bytes([packet_id & 0xFF]) + bytes(data)
    count = len(body) + 2
    if count > 255:
        raise ValueError("packet too long for its COUNT byte")
    c = checksum(body)
    return HEADER + bytes([count]) + body + bytes([c >> 8, c & 0xFF])


def int_arg(value: int) -> bytes:
    """Integer argument: 0x3B + uint16 LE for >= 0, 0x1B + uint16 LE magnitude for < 0."""
    value = int(value)
    if not -0xFFFF <= value <= 0xFFFF:
        raise ValueError(f"integer argument {value} does not fit in 16 bits")
    if value >= 0:
        return bytes([INTARG]) + struct.pack("<H", value)
    return bytes([NINTARG]) + struct.pack("<H", -value)


def str_arg(text: str | bytes, nul: bool = True) -> bytes:
    """String argument: 0x2B + length + characters (+ NUL, as ARIA sends it)."""
    raw = text.encode("latin-1") if isinstance(text, str) else bytes(text)
    return bytes([STRARG, len(raw)]) + raw + (b"\0" if nul else b"")


def vel2_arg(left: int, right: int) -> bytes:
    """VEL2's two signed bytes as ARIA's com2Bytes sends them: the int16
    ((left & 0xff) << 8) + (right & 0xff), then the ordinary integer argument."""
    if not (-128 <= left <= 127 and -128 <= right <= 127):
        raise ValueError("VEL2 bytes must be in -128..127")
    word = ((left & 0xFF) << 8) | (right & 0xFF)
    if word >= 0x8000:
        word -= 0x10000
    return int_arg(word)


def int32_args(*values: int) -> bytes:
    return b"".join(struct.pack("<i", int(v)) for v in values)


def decode_int_arg(data: bytes) -> int | None:
    """The inverse of int_arg (for self-tests)."""
    if len(data) < 3 or data[0] not in (INTARG, NINTARG):
        return None
    mag = struct.unpack_from("<H", data, 1)[0]
    return mag if data[0] == INTARG else -mag


@dataclass
class Packet:
    id: int
    data: bytes
    t: float = 0.0           # time.monotonic() when its last byte was read


class FrameParser:
    """Receiver side of the framing: hunts FA FB, reads COUNT bytes, checks the sum.

    Bad checksums and impossible counts (< 3) are dropped and counted; the hunt
    restarts one byte after the dropped header."""

    def __init__(self):
        self.buf = bytearray()
        self.bad_checksum = 0
        self.bad_count = 0
        self.garbage = 0

    def feed(self, data: bytes) -> list[Packet]:
        self.buf += data
        out = []
        buf = self.buf
        while True:
            start = buf.find(HEADER)
            if start < 0:
                keep = 1 if buf.endswith(b"\xfa") else 0
                self.garbage += len(buf) - keep
                del buf[:len(buf) - keep]
                break
            if start:
                self.garbage += start
                del buf[:start]
            if len(buf) < 3:
                break
            count = buf[2]
            if count < 3:
                self.bad_count += 1
                del buf[:1]
                continue
            if len(buf) < 3 + count:
                break
            body = bytes(buf[3:3 + count - 2])
            chk = (buf[3 + count - 2] << 8) | buf[3 + count - 1]
            if checksum(body) != chk:
                self.bad_checksum += 1
                del buf[:1]
                continue
            out.append(Packet(body[0], body[1:]))
            del buf[:3 + count]
        return out


# -- decoding robot packets ---------------------------------------------------------------
class Reader:
    """Little-endian field reader over a packet's data."""

    def __init__(self, data: bytes):
        self.data, self.pos = data, 0

    @property
    def left(self) -> int:
        return len(self.data) - self.pos

    def _take(self, fmt: str):
        size = struct.calcsize(fmt)
        if self.left < size:
            raise ValueError("packet too short")
        (value,) = struct.unpack_from("<" + fmt, self.data, self.pos)
        self.pos += size
        return value

    def u8(self): return self._take("B")
    def i8(self): return self._take("b")
    def u16(self): return self._take("H")
    def i16(self): return self._take("h")
    def u32(self): return self._take("I")
    def i32(self): return self._take("i")

    def string(self) -> str:
        """A NUL-terminated string (the rest of the data if the NUL is missing)."""
        end = self.data.find(b"\0", self.pos)
        if end < 0:
            end = len(self.data)
        text = self.data[self.pos:end].decode("latin-1")
        self.pos = min(end + 1, len(self.data))
        return text


def _signed15(raw: int) -> int:
    return raw - 0x8000 if raw >= 0x4000 else raw


@dataclass
class Sip:
    """One standard SIP in SI units (amigo-sh factors)."""
    id: int
    t: float                   # arrival, time.monotonic()
    x_raw: int                 # XPOS & 0x7FFF
    y_raw: int
    x: float                   # m (unwrapped by the client's tracker, if any)
    y: float
    theta: float               # rad, THPOS x 2 pi / 4096
    left: float                # m/s
    right: float
    battery: float             # V
    stall_bump: int
    control: int
    flags: int
    compass: int               # deg
    sonars: dict
    tail: dict = field(default_factory=dict)

    @property
    def moving(self) -> bool:
        return self.id == SIP_MOVING

    @property
    def stall_left(self) -> bool:
        return bool(self.stall_bump & 0x0001)

    @property
    def stall_right(self) -> bool:
        return bool(self.stall_bump & 0x0100)

    @property
    def motors_enabled(self) -> bool:
        return bool(self.flags & 0x0001)

    @property
    def estop(self) -> bool:
        return bool(self.flags & 0x0020)

    @property
    def lateral(self) -> float:
        """m/s to the left: LATVEL from the tail (0 if not sent)."""
        return self.tail.get("latvel", 0) * VEL_CONV / 1000

    @property
    def rotvel(self) -> float:
        """rad/s: ROTVEL from the tail if sent, else derived from the wheels."""
        if "rotvel" in self.tail:
            return math.radians(self.tail["rotvel"] / 10)
        return (self.right - self.left) * 1000 / 2 * DIFF_CONV


_SIP_TAIL = [("grip_state", "u8"), ("anport", "u8"), ("analog", "u8"), ("digin", "u8"),
             ("digout", "u8"), ("battery_x10", "u16"), ("charge_state", "u8"),
             ("rotvel", "i16"), ("fault_flags", "u16"), ("latvel", "i16"),
             ("temperature", "i8"), ("state_of_charge", "u8"), ("uc_time", "u32"),
             ("flags3", "u32")]


def decode_sip(pkt: Packet, track: PoseTracker | None = None) -> Sip:
    if pkt.id not in (SIP_STOPPED, SIP_MOVING):
        raise ValueError(f"packet 0x{pkt.id:02x} is not a standard SIP")
    r = Reader(pkt.data)
    xr, yr = r.u16() & 0x7FFF, r.u16() & 0x7FFF
    th = r.i16()
    lvel, rvel = r.i16(), r.i16()
    battery = r.u8()
    stall = r.u16()
    control = r.i16()
    flags = r.u16()
    compass = r.u8()
    n = r.u8()
    sonars = {}
    for _ in range(n):
        num = r.u8()
        sonars[num] = r.u16()
    tail = {}
    for name, kind in _SIP_TAIL:
        size = {"u8": 1, "i8": 1, "u16": 2, "i16": 2, "u32": 4}[kind]
        if r.left < size:
            break
        tail[name] = getattr(r, kind)()
    if track is not None:
        x_mm, y_mm = track.update(xr, yr)
    else:
        x_mm, y_mm = _signed15(xr), _signed15(yr)
    return Sip(pkt.id, pkt.t, xr, yr, x_mm * DIST_CONV / 1000, y_mm * DIST_CONV / 1000,
               th * ANGLE_CONV, lvel * VEL_CONV / 1000, rvel * VEL_CONV / 1000,
               battery / 10, stall, control, flags, compass * 2, sonars, tail)


class PoseTracker:
    """ARIA-style 15-bit wrap handling for XPOS / YPOS: the first reading is taken as a
    signed 15-bit value, later ones as the shortest step from the previous raw value."""

    def __init__(self):
        self.last = None
        self.x = self.y = 0

    def reset(self) -> None:
        self.last = None

    def update(self, xr: int, yr: int) -> tuple[int, int]:
        if self.last is None:
            self.x, self.y = _signed15(xr), _signed15(yr)
        else:
            self.x += _wrap15(xr - self.last[0])
            self.y += _wrap15(yr - self.last[1])
        self.last = (xr, yr)
        return self.x, self.y


def _wrap15(d: int) -> int:
    if d > 0x3FFF:
        d -= 0x8000
    elif d < -0x4000:
        d += 0x8000
    return d


_CONFIG_FIELDS = [
    ("type", "string"), ("subtype", "string"), ("serial", "string"), ("four_mot", "u8"),
    ("RotVelTop", "u16"), ("TransVelTop", "u16"), ("RotAccTop", "u16"),
    ("TransAccTop", "u16"), ("PwmMax", "u16"), ("name", "string"), ("SipCycle", "u8"),
    ("HostBaud", "u8"), ("Aux1Baud", "u8"), ("HasGripper", "u16"), ("FrontSonar", "u16"),
    ("RearSonar", "u8"), ("LowBattery", "u16"), ("RevCount", "u16"), ("Watchdog", "u16"),
    ("NormalMPacs", "u8"), ("StallVal", "u16"), ("StallCount", "u16"), ("JoyVel", "u16"),
    ("JoyRotVel", "u16"), ("RotVelMax", "u16"), ("TransVelMax", "u16"), ("RotAccel", "u16"),
    ("RotDecel", "u16"), ("RotKP", "u16"), ("RotKV", "u16"), ("RotKI", "u16"),
    ("TransAccel", "u16"), ("TransDecel", "u16"), ("TransKP", "u16"), ("TransKV", "u16"),
    ("TransKI", "u16"), ("FrontBumps", "u8"), ("RearBumps", "u8"), ("Charger", "u8"),
    ("SonarCycle", "u8"), ("AutoBaud", "u8"), ("GyroType", "u8"), ("DriftFactor", "i16"),
    ("Aux2Baud", "u8"), ("Aux3Baud", "u8"), ("TicksMM", "u16"), ("ShutdownVolts", "u16"),
    ("FirmwareVersion", "string"), ("GyroCW", "u16"), ("GyroCCW", "u16"),
    ("KinematicsDelay", "u8"), ("LatVelTop", "u16"), ("LatAccTop", "u16"),
    ("LatVelMax", "u16"), ("LatAccel", "u16"), ("LatDecel", "u16")]


def decode_config(pkt: Packet) -> dict:
    """The config packet's fields, as far as the data goes (``_complete``: all were read)."""
    if pkt.id != CONFIG_PACKET:
        raise ValueError(f"packet 0x{pkt.id:02x} is not a config packet")
    r = Reader(pkt.data)
    out = {}
    for name, kind in _CONFIG_FIELDS:
        try:
            out[name] = getattr(r, kind)()
        except ValueError:
            out["_complete"] = False
            return out
    out["_complete"] = True
    out["_extra_bytes"] = r.left
    return out


@dataclass
class SyncInfo:
    name: str
    type: str
    subtype: str


class ProtocolError(RuntimeError):
    pass


# -- the client ---------------------------------------------------------------------------
class AriaClient:
    """One TCP connection to a robot.  A daemon thread reads and time-stamps packets."""

    def __init__(self, host: str = "127.0.0.1", port: int = 8101, timeout: float = 5.0,
                 connect: bool = True, clock=None):
        self.host, self.port, self.timeout = host, port, timeout
        self.clock = clock
        self.sock: socket.socket | None = None
        self.parser = FrameParser()
        self.packets: queue.Queue[Packet | None] = queue.Queue()
        self.tracker = PoseTracker()
        self.closed = threading.Event()
        self.received = 0
        self._thread = None
        self._send_lock = threading.Lock()
        if connect:
            self.connect()

    # connection ------------------------------------------------------------------------
    def connect(self) -> None:
        self.sock = socket.create_connection((self.host, self.port), timeout=self.timeout)
        self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.sock.settimeout(None)
        self.closed.clear()
        if self.clock is not None:
            self.clock.attach(self.sock, self._on_readable)
            return
        self._thread = threading.Thread(target=self._read_loop, daemon=True,
                                        name=f"aria-client-{self.port}")
        self._thread.start()

    def now(self) -> float:
        """The client's time: its clock's, or the wall clock's."""
        return time.monotonic() if self.clock is None else self.clock.now()

    def sleep(self, seconds: float) -> None:
        if self.clock is None:
            time.sleep(seconds)
        else:
            self.clock.sleep(seconds)

    def _on_readable(self) -> None:
        """(Simulated clock) the bytes the socket has, read in the clock's loop."""
        try:
            data = self.sock.recv(65536, socket.MSG_DONTWAIT)
        except BlockingIOError:
            return
        except OSError:
            data = b""
        t = self.clock.now()
        if not data:
            self.clock.detach(self.sock)
            self.closed.set()
            self.packets.put(None)
        for pkt in self.parser.feed(data):
            pkt.t = t
            self.received += 1
            self.packets.put(pkt)
        self.clock.delivered(self.packets)

    def _read_loop(self) -> None:
        sock = self.sock
        try:
            while True:
                data = sock.recv(65536)
                t = time.monotonic()
                if not data:
                    break
                for pkt in self.parser.feed(data):
                    pkt.t = t
                    self.received += 1
                    self.packets.put(pkt)
        except OSError:
            pass
        finally:
            self.closed.set()
            self.packets.put(None)

    def _detach(self) -> None:
        if self.clock is not None and self.sock is not None and self.sock.fileno() >= 0:
            self.clock.detach(self.sock)

    def disconnect(self) -> None:
        """Close the socket politely (FIN) without sending CLOSE."""
        self._detach()
        if self.sock is not None:
            try:
                self.sock.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
            self.sock.close()
        if self._thread is not None:
            self._thread.join(2.0)

    def abort(self) -> None:
        """Abrupt disconnect: SO_LINGER 0, so the close sends a RST."""
        self._detach()
        if self.sock is not None:
            try:
                self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER,
                                     struct.pack("ii", 1, 0))
            except OSError:
                pass
            self.sock.close()
        if self._thread is not None:
            self._thread.join(2.0)

    def close(self) -> None:
        """CLOSE, then the socket."""
        try:
            self.send(CLOSE)
        except OSError:
            pass
        self.disconnect()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # sending ---------------------------------------------------------------------------
    def send_raw(self, data: bytes) -> None:
        with self._send_lock:
            self.sock.sendall(data)

    def send(self, command: int, data: bytes = b"") -> None:
        self.send_raw(frame(command, data))

    def com(self, command: int) -> None:
        self.send(command)

    def com_int(self, command: int, value: int) -> None:
        self.send(command, int_arg(value))

    def com_str(self, command: int, text) -> None:
        self.send(command, str_arg(text))

    def pulse(self): self.com(PULSE)
    def enable(self, on: bool = True): self.com_int(ENABLE, 1 if on else 0)
    def seta(self, mm_s2: int): self.com_int(SETA, mm_s2)
    def setv(self, mm_s: int): self.com_int(SETV, mm_s)
    def seto(self): self.com(SETO)
    def move(self, mm: int): self.com_int(MOVE, mm)
    def vel(self, mm_s: int): self.com_int(VEL, mm_s)
    def rvel(self, deg_s: int): self.com_int(RVEL, deg_s)
    def latvel(self, mm_s: int): self.com_int(LATVEL, mm_s)
    def lataccel(self, mm_s2: int): self.com_int(LATACCEL, mm_s2)
    def head(self, deg: int): self.com_int(HEAD, deg)
    def dhead(self, deg: int): self.com_int(DHEAD, deg)
    def stop(self): self.com(STOP)
    def estop(self): self.com(ESTOP)
    def config(self): self.com(CONFIG)
    def sim_reset(self): self.com(SIM_RESET)

    def vel2(self, left: int, right: int) -> None:
        """Wheel speeds in units of VEL2_DIVISOR mm/s (signed bytes)."""
        self.send(VEL2, vel2_arg(left, right))

    def sim_set_pose(self, x_mm: int, y_mm: int, th_deg: int, type_byte: bool = True) -> None:
        """SIM_SET_POSE as ARIA / MobileSim clients send it: one (ignored) argument-type
        byte 0, then x, y (mm) and th (deg) as int32 LE.  ``type_byte=False``: the three
        int32 alone."""
        self.send(SIM_SET_POSE, (b"\0" if type_byte else b"") + int32_args(x_mm, y_mm, th_deg))

    # receiving -------------------------------------------------------------------------
    def read_packet(self, timeout: float | None = None) -> Packet:
        """The next packet of any kind; ProtocolError on timeout or a closed connection."""
        timeout = self.timeout if timeout is None else timeout
        try:
            if self.clock is not None and self.packets.empty():
                self.clock.wait(self.clock.now() + timeout, self.packets)
                pkt = self.packets.get_nowait()
            else:
                pkt = self.packets.get(timeout=timeout)
        except queue.Empty:
            raise ProtocolError(f"no packet within {timeout or self.timeout} s") from None
        if pkt is None:
            self.packets.put(None)          # keep reporting the end
            raise ProtocolError("connection closed by the robot")
        return pkt

    def expect(self, ids, timeout: float | None = None) -> Packet:
        """The next packet whose ID is in ``ids``; other packets are skipped."""
        ids = {ids} if isinstance(ids, int) else set(ids)
        deadline = self.now() + (self.timeout if timeout is None else timeout)
        while True:
            left = deadline - self.now()
            if left <= 0:
                raise ProtocolError(f"no packet with ID in {sorted(ids)} in time")
            pkt = self.read_packet(left)
            if pkt.id in ids:
                return pkt

    def drain(self) -> list[Packet]:
        out = []
        while True:
            try:
                pkt = self.packets.get_nowait()
            except queue.Empty:
                return out
            if pkt is None:
                self.packets.put(None)
                return out
            out.append(pkt)

    def next_sip(self, timeout: float | None = None) -> Sip:
        return decode_sip(self.expect((SIP_STOPPED, SIP_MOVING), timeout), self.tracker)

    def latest_sip(self, timeout: float | None = None) -> Sip:
        """Skip queued packets, then the next SIP that arrives (a fresh state)."""
        for pkt in self.drain():
            if pkt.id in (SIP_STOPPED, SIP_MOVING):
                decode_sip(pkt, self.tracker)        # keep the wrap tracker in step
        return self.next_sip(timeout)

    def sips_for(self, seconds: float) -> list[Sip]:
        """All SIPs that arrive in the next ``seconds``."""
        out = []
        deadline = self.now() + seconds
        while True:
            left = deadline - self.now()
            if left <= 0:
                return out
            try:
                pkt = self.read_packet(left)
            except ProtocolError:
                if self.closed.is_set():
                    raise
                return out
            if pkt.id in (SIP_STOPPED, SIP_MOVING):
                out.append(decode_sip(pkt, self.tracker))

    def wait_sip(self, predicate, timeout: float, pulse: bool = False) -> Sip:
        """The first SIP for which ``predicate(sip)`` holds; ProtocolError on timeout.
        ``pulse``: send PULSE every 0.5 s meanwhile, as ARIA does while it waits (the
        robot's watchdog stops it 2 s after the last command)."""
        deadline = self.now() + timeout
        last_pulse = self.now()
        while True:
            now = self.now()
            left = deadline - now
            if left <= 0:
                raise ProtocolError("condition not met in time")
            if pulse and now - last_pulse >= 0.5:
                self.pulse()
                last_pulse = now
            sip = self.next_sip(left)
            if predicate(sip):
                return sip

    # handshake -------------------------------------------------------------------------
    def handshake(self, step_timeout: float = 2.0, tries: int = 5) -> SyncInfo:
        """SYNC0, SYNC1, SYNC2 with retries as ARIA does; the SYNC2 reply's strings."""
        for _ in range(tries):
            try:
                for sync in (SYNC0, SYNC1, SYNC2):
                    self.send(sync)
                    pkt = self._sync_reply(step_timeout)
                    if pkt.id in (SIP_STOPPED, SIP_MOVING):      # already open
                        self.send(CLOSE)
                        self.sleep(0.2)
                        self.drain()
                        raise _Restart
                    if pkt.id != sync:
                        raise _Restart
                r = Reader(pkt.data)
                return SyncInfo(r.string(), r.string(), r.string())
            except _Restart:
                continue
        raise ProtocolError("handshake failed")

    def _sync_reply(self, timeout: float) -> Packet:
        try:
            return self.read_packet(timeout)
        except ProtocolError:
            if self.closed.is_set():
                raise
            raise _Restart from None

    def open(self, argument: int = 1) -> None:
        self.com_int(OPEN, argument)

    def connect_robot(self) -> SyncInfo:
        """Handshake and OPEN."""
        info = self.handshake()
        self.open()
        return info


class _Restart(Exception):
    pass


def free_ports(n: int = 1, host: str = "127.0.0.1", tries: int = 200) -> int:
    """A port p such that p .. p + n - 1 are all free right now (bind-probe)."""
    import random
    for _ in range(tries):
        base = random.randint(20000, 60000 - n)
        socks = []
        try:
            for k in range(n):
                s = socket.socket()
                s.bind((host, base + k))
                socks.append(s)
            return base
        except OSError:
            continue
        finally:
            for s in socks:
                s.close()
    raise RuntimeError("no free port range")


def intervals(times) -> list[float]:
    return [b - a for a, b in itertools.pairwise(times)]


def percentile(values, q: float) -> float:
    """Nearest-rank percentile (q in 0..100)."""
    v = sorted(values)
    if not v:
        return math.nan
    k = max(0, min(len(v) - 1, math.ceil(q / 100 * len(v)) - 1))
    return v[k]


# -- running the emulator (the CLI, as a separate process) --------------------------------
READY = re.compile(r"^appell emulate: (\S+) x (\d+) listening on ([0-9.]+):(\d+)(?:-(\d+))?$")


class EmulatorProcess:
    """``appell emulate`` in a subprocess on free successive ports; waits for its ready line.

    ``python -m appell.cli`` with this interpreter, so the tests exercise the CLI too.
    Stop with ``stop()`` (SIGINT: the server shuts down cleanly and flushes its log)."""

    def __init__(self, robot: str = "amigobot", robots: int = 1, log=None,
                 duration: float | None = None, quiet: bool = True,
                 startup_timeout: float = 90.0, attempts: int = 3, extra=()):
        self.robots = robots
        last_error = ""
        for _ in range(attempts):
            port = free_ports(robots)
            args = [sys.executable, "-m", "appell.cli", "emulate", robot, "--host", "127.0.0.1",
                    "--port", str(port), "--robots", str(robots)]
            if log is not None:
                args += ["--log", str(log)]
            if duration is not None:
                args += ["--duration", str(duration)]
            if quiet:
                args.append("--quiet")
            args += [str(a) for a in extra]
            self.args = args
            self.stderr = tempfile.TemporaryFile()
            self.proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=self.stderr,
                                         text=True, bufsize=1)
            self.lines: queue.Queue[str | None] = queue.Queue()
            threading.Thread(target=self._pump, daemon=True).start()
            try:
                line = self.lines.get(timeout=startup_timeout)
            except queue.Empty:
                self.kill()
                raise RuntimeError(f"no ready line within {startup_timeout} s: {self.args}")
            if line is None:                      # exited before listening
                self.proc.wait()
                last_error = self.stderr_text()
                if "cannot listen" in last_error:  # lost a race for the port: try again
                    continue
                raise RuntimeError(f"emulator exited ({self.proc.returncode}): {last_error}")
            self.ready_line = line.rstrip("\n")
            m = READY.match(self.ready_line)
            if not m:
                self.kill()
                raise RuntimeError(f"unexpected ready line {self.ready_line!r}")
            self.robot_name, n = m.group(1), int(m.group(2))
            first = int(m.group(4))
            last = int(m.group(5)) if m.group(5) else first
            self.host, self.port = m.group(3), first
            self.ports = list(range(first, last + 1))
            self.count = n
            return
        raise RuntimeError(f"emulator could not listen: {last_error}")

    def _pump(self) -> None:
        for line in self.proc.stdout:
            self.lines.put(line)
        self.lines.put(None)

    def stderr_text(self) -> str:
        self.stderr.seek(0)
        return self.stderr.read().decode("utf-8", "replace")

    def alive(self) -> bool:
        return self.proc.poll() is None

    def client(self, robot: int = 0, **kw) -> AriaClient:
        return AriaClient(self.host, self.ports[robot], **kw)

    def stop(self, timeout: float = 20.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.kill()
        return self.proc.returncode

    def wait(self, timeout: float) -> int:
        return self.proc.wait(timeout)

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()


# -- a sensing client: ARIA's "wander" pattern ------------------------------------------------
#: AmigoBot's transducer headings (deg), from ARIA's amigo-sh.p SonarUnit lines.
AMIGO_SONAR_HEADINGS = {0: 90, 1: 41, 2: 15, 3: -15, 4: -41, 5: -90, 6: -145, 7: 145}


class AvoidFront:
    """The wander pattern most ARIA programs start from (ArActionAvoidFront with
    ArActionConstantVelocity), on the sonar ranges a SIP carries.

    Keeps each transducer's latest range (m).  Cruise straight ahead; when something is
    close in front or on a front diagonal, stop and turn in place away from the nearer
    side until the front is clear again; when a side wall comes close, steer away from it
    while cruising.  ``command()`` gives (VEL mm/s, RVEL deg/s).
    """

    def __init__(self, headings=None, cruise: float = 0.3, front: float = 0.6,
                 diagonal: float = 0.4, side: float = 0.35, turn: float = 45.0):
        self.headings = dict(headings or AMIGO_SONAR_HEADINGS)
        self.ranges = {n: math.inf for n in self.headings}
        self.cruise, self.front, self.diagonal, self.side, self.turn = \
            cruise, front, diagonal, side, turn
        self.turning = 0                     # +1 left, -1 right, 0 not turning

    def update(self, sonars: dict) -> None:
        """New readings: transducer number -> range in mm (a SIP's ``sonars``)."""
        for n, mm in sonars.items():
            if n in self.ranges:
                self.ranges[n] = mm / 1000

    def _nearest(self, lo: float, hi: float, sign: int = 0) -> float:
        return min((r for n, r in self.ranges.items()
                    if lo <= abs(self.headings[n]) <= hi
                    and (sign == 0 or math.copysign(1, self.headings[n]) == sign)),
                   default=math.inf)

    def command(self) -> tuple[int, int]:
        ahead = self._nearest(0, 20)
        left, right = self._nearest(30, 50, 1), self._nearest(30, 50, -1)
        blocked = ahead < self.front or min(left, right) < self.diagonal
        if self.turning and not blocked and ahead > 1.5 * self.front \
                and min(left, right) > 1.25 * self.diagonal:
            self.turning = 0
        if blocked or self.turning:
            if not self.turning:             # away from the nearer side
                self.turning = 1 if left > right else -1
            return 0, round(self.turn * self.turning)
        side_left, side_right = self._nearest(80, 100, 1), self._nearest(80, 100, -1)
        steer = 0
        if min(side_left, side_right) < self.side:
            steer = -15 if side_left < side_right else 15
        return round(self.cruise * 1000), steer
