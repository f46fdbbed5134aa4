"""The AmigoBot's wire protocol (what ARIA clients and MobileSim speak), as a pure codec:
the framing, the parser of a client's bytes, and the commands with their arguments.
What the robot sends (SIPs, the config and laser packets) is :mod:`.packets`.

No I/O and no clocks of its own: bytes in, packets out, and the other way round.
Everything inside appell is SI; the conversions to the wire's units (mm, mm/s,
2*pi/4096 rad, 0.1 deg/s, 0.1 V, ms) happen here and nowhere else.

A packet on the wire is ``FA FB | COUNT | ID | data... | CHK_hi CHK_lo`` where COUNT
counts the bytes after it (ID, data and the two checksum bytes) and may not exceed 200.
Integers inside ``data`` are little-endian; the checksum is sent high byte first.
"""
from __future__ import annotations

import enum
import struct
from dataclasses import dataclass

HEADER = b"\xfa\xfb"
MAX_COUNT = 200
#: the largest ID + data a packet can carry (COUNT minus the two checksum bytes)
MAX_BODY = MAX_COUNT - 2
#: the most bytes an unfinished packet can hold: header, COUNT and COUNT - 1 more
MAX_PARTIAL = 2 + 1 + MAX_COUNT - 1

# Handshake packet IDs, meaningful before OPEN (afterwards 1 and 2 are OPEN and CLOSE).
SYNC0, SYNC1, SYNC2 = 0, 1, 2

# Argument type bytes of client commands.
ARG_INT = 0x3B
ARG_NEG_INT = 0x1B
ARG_STR = 0x2B



class Command(enum.IntEnum):
    """Client-to-robot command IDs."""

    PULSE = 0
    OPEN = 1
    CLOSE = 2
    ENABLE = 4
    SETA = 5
    SETV = 6
    SETO = 7
    MOVE = 8
    ROTATE = 9
    SETRV = 10
    VEL = 11
    HEAD = 12
    DHEAD = 13
    SAY = 15
    CONFIG = 18
    ENCODER = 19
    RVEL = 21
    DCHEAD = 22
    SETRA = 23
    SONAR = 28
    STOP = 29
    DIGOUT = 30
    VEL2 = 32
    IOREQUEST = 40
    BUMPSTALL = 44
    HOSTBAUD = 50
    ESTOP = 55
    GYRO = 58
    LASER_ENABLE = 35        # SRISim's commands, which ARIA's ArSimulatedLaser sends
    LASER_START = 36
    LASER_END = 37
    LASER_INCREMENT = 38
    LATVEL = 110             # a lateral-capable robot's (Seekur's): mm/s, to the left
    LATACCEL = 113           # + lateral acceleration, - deceleration, mm/s^2
    SIM_SET_POSE = 224
    SIM_RESET = 225
    SIM_CTRL = 236
    SIM_STAT = 237
    SIM_MESSAGE = 238
    SIM_EXIT = 239


# -- framing ----------------------------------------------------------------------------

# One precompiled big-endian word reader per body length, so that checksumming a
# flood of candidate packets stays cheap.
_WORDS = tuple(struct.Struct(f">{k}H") for k in range(MAX_BODY // 2 + 1))


def checksum(body: bytes) -> int:
    """The protocol's checksum of ``body`` (ID + data, i.e. the COUNT - 2 bytes after COUNT).

    The sum, modulo 2**16, of the big-endian 16-bit words, with the last byte of an
    odd-length body XORed in: the same number as the reference loop
    ``c = (c + (b[i] << 8 | b[i+1])) & 0xFFFF`` ... ``if n: c ^= b[i]``.
    """
    n = len(body)
    k = n // 2
    words = _WORDS[k] if k < len(_WORDS) else struct.Struct(f">{k}H")
    c = sum(words.unpack_from(body)) & 0xFFFF
    if n & 1:
        c ^= body[n - 1]
    return c


def packet(body: bytes) -> bytes:
    """Frame ``body`` (ID + data): header, COUNT, body, checksum (high byte first).

    Raises ValueError for an empty body (no ID) or one longer than MAX_BODY bytes.
    """
    body = bytes(body)
    if not 1 <= len(body) <= MAX_BODY:
        raise ValueError(f"a packet body is 1 to {MAX_BODY} bytes, not {len(body)}")
    return HEADER + bytes((len(body) + 2,)) + body + checksum(body).to_bytes(2, "big")


@dataclass(frozen=True)
class Packet:
    """A received packet: its ID and the data bytes after the ID (checksum removed)."""

    id: int
    data: bytes = b""

    def encode(self) -> bytes:
        """The packet framed again for the wire."""
        return packet(bytes((self.id,)) + self.data)


class Parser:
    """Incremental packet receiver: feed it bytes as they come, get whole packets back.

    It never raises on any byte content. It hunts for FA FB, reads COUNT, waits for the
    rest, and checks the checksum. A candidate that fails (COUNT out of 3..MAX_COUNT or a
    bad checksum) is dropped and the hunt resumes at the byte after its FA, so a good
    packet hidden behind a false header is still found. An unfinished packet whose bytes
    stop arriving for more than ``timeout`` seconds (measured with the ``now`` the caller
    passes) is dropped: its FA is discarded and the bytes after it are searched again for
    whole packets; whatever is still unfinished among those stale bytes goes too.

    The result depends only on the bytes and the timing, not on how the bytes are split
    between calls. At most MAX_PARTIAL bytes are kept between calls, whatever the input.

    A ``strict`` parser (what a connection uses until its handshake completes) does not
    hunt: the first byte that is not part of a valid packet sets ``rejected`` and every
    byte from there on is discarded. A real client's first bytes are a SYNC0 packet; a
    browser's HTTP request, or a page's body of packets behind one, is not (set
    ``strict`` to False once the handshake is done, to resynchronize from then on).

    Counters (attributes, also as the ``counters`` dict): ``packets`` delivered,
    ``bad_checksum``, ``bad_count`` (COUNT < 3 or > MAX_COUNT), ``truncated`` (unfinished
    packets that timed out) and ``garbage_bytes`` (every byte discarded, that is not part
    of a delivered packet). Bytes fed = bytes of delivered packets + garbage_bytes +
    ``buffered``.
    """

    #: input is scanned in slices of this many bytes, to bound the work buffer
    CHUNK = 4096

    def __init__(self, timeout: float = 0.1, strict: bool = False):
        self.timeout = timeout
        self.strict = strict
        self.rejected = False
        self._buf = bytearray()
        self._last: float | None = None     # when the latest bytes arrived
        self.packets = 0
        self.bad_checksum = 0
        self.bad_count = 0
        self.truncated = 0
        self.garbage_bytes = 0

    @property
    def counters(self) -> dict[str, int]:
        """The counters as a dict."""
        return {"packets": self.packets, "bad_checksum": self.bad_checksum,
                "bad_count": self.bad_count, "truncated": self.truncated,
                "garbage_bytes": self.garbage_bytes}

    @property
    def buffered(self) -> int:
        """How many bytes of an unfinished packet are held (never more than MAX_PARTIAL)."""
        return len(self._buf)

    def feed(self, data: bytes, now: float) -> list[Packet]:
        """Take the bytes that arrived at time ``now`` (s); return the packets completed.

        A held unfinished packet is first expired if nothing arrived for more than
        ``timeout`` before ``now`` (see poll).
        """
        out = self.poll(now)
        if not data:
            return out
        if not isinstance(data, (bytes, bytearray)):
            data = bytes(data)
        for k in range(0, len(data), self.CHUNK):
            if self.rejected:
                self.garbage_bytes += len(data) - k
                break
            self._buf += data[k:k + self.CHUNK]
            out.extend(self._scan())
        self._last = now
        return out

    def poll(self, now: float) -> list[Packet]:
        """Expire a held unfinished packet if its bytes stopped more than ``timeout`` ago.

        Returns the whole packets (almost always none) found among the expired bytes, for
        instance a good packet that a false header's COUNT had swallowed; a caller that
        only wants the expiry may ignore them.
        """
        if self._buf and self._last is not None and now - self._last > self.timeout:
            return self._expire()
        return []

    def _scan(self) -> list[Packet]:
        """Deliver every whole packet in the buffer; keep only an unfinished tail."""
        buf = self._buf
        out = []
        n = len(buf)
        i = 0
        while i < n:
            j = buf.find(HEADER, i)
            if j < 0:                          # no header: keep a final FA, it may start one
                end = n - 1 if buf[n - 1] == HEADER[0] else n
                if end > i and self.strict:
                    return out + self._reject(i)
                self.garbage_bytes += end - i
                i = end
                break
            if j > i and self.strict:
                return out + self._reject(i)
            self.garbage_bytes += j - i
            i = j
            if n - i < 3:
                break
            count = buf[i + 2]
            if count < 3 or count > MAX_COUNT:
                self.bad_count += 1
                if self.strict:
                    return out + self._reject(i)
                self.garbage_bytes += 1
                i += 1
                continue
            end = i + 3 + count
            if end > n:
                break
            if checksum(buf[i + 3:end - 2]) == (buf[end - 2] << 8 | buf[end - 1]):
                out.append(Packet(buf[i + 3], bytes(buf[i + 4:end - 2])))
                self.packets += 1
                i = end
            else:
                self.bad_checksum += 1
                if self.strict:
                    return out + self._reject(i)
                self.garbage_bytes += 1
                i += 1
        del buf[:i]
        return out

    def _reject(self, start: int = 0) -> list[Packet]:
        """Strict: the buffer from ``start`` on is not a packet; discard it and all that
        follows (the bytes before ``start`` were delivered)."""
        del self._buf[:start]
        self.rejected = True
        self.garbage_bytes += len(self._buf)
        self._buf.clear()
        return []

    def _expire(self) -> list[Packet]:
        """Drop the stale unfinished packet, salvaging whole packets among its bytes."""
        out = []
        if self.strict:
            if self._buf[:2] == HEADER:
                self.truncated += 1
            return self._reject()
        while self._buf:
            if self._buf[:2] == HEADER:
                self.truncated += 1
            self.garbage_bytes += 1
            del self._buf[0]
            out.extend(self._scan())
        return out


# -- command arguments (client -> robot) -------------------------------------------------

def int_argument(data: bytes) -> int | None:
    """The integer argument of a command: 0x3B + uint16 LE (>= 0) or 0x1B + uint16 LE
    magnitude (< 0). None if absent or malformed; bytes after the argument are ignored."""
    if len(data) < 3:
        return None
    magnitude = data[1] | data[2] << 8
    if data[0] == ARG_INT:
        return magnitude
    if data[0] == ARG_NEG_INT:
        return -magnitude
    return None


def string_argument(data: bytes) -> str | None:
    """The string argument of a command: 0x2B + length byte + that many bytes.

    The text stops at the first NUL (ARIA appends one after the counted bytes; a client
    that counts the NUL in the length is understood too). Decoded as UTF-8, undecodable
    bytes replaced. None if absent, or if fewer bytes follow than the length says.
    """
    if len(data) < 2 or data[0] != ARG_STR:
        return None
    length = data[1]
    raw = bytes(data[2:2 + length])
    if len(raw) < length:
        return None
    return raw.split(b"\0", 1)[0].decode("utf-8", "replace")


def _signed_byte(b: int) -> int:
    return b - 0x100 if b & 0x80 else b


def vel2_argument(data: bytes) -> tuple[int, int] | None:
    """VEL2's two signed bytes (left, right), in units of Vel2Divisor (20 mm/s).

    ARIA sends ``((left & 0xff) << 8) + (right & 0xff)`` through its int16 integer
    argument, so a negative left wheel arrives as a negative integer. The integer is
    taken modulo 2**16 (which also accepts a client that sends it unsigned, up to
    65535), its high byte is the left wheel and its low byte the right, each signed.
    """
    value = int_argument(data)
    if value is None:
        return None
    value &= 0xFFFF
    return _signed_byte(value >> 8), _signed_byte(value & 0xFF)


def vel2_int(left: int, right: int) -> int:
    """The integer argument ARIA sends for VEL2 with signed bytes ``left``, ``right``
    (com2Bytes: high byte left, low byte right, then taken as an int16)."""
    value = ((left & 0xFF) << 8) | (right & 0xFF)
    return value - 0x10000 if value & 0x8000 else value


def int32_arguments(data: bytes, count: int) -> tuple[int, ...] | None:
    """``count`` signed 32-bit little-endian integers (SIM_SET_POSE: x mm, y mm, th deg).

    ARIA and MobileSim's documented client code send one argument-type byte first
    (``uByteToBuf(0)``, ignored) and then the integers: that form is expected, and any
    bytes after the integers are ignored. A body of exactly ``4 * count`` bytes, without
    the type byte, is accepted too. None if too short.
    """
    if count < 0:
        raise ValueError("count must be >= 0")
    size = 4 * count
    if len(data) >= size + 1:
        start = 1
    elif len(data) == size:
        start = 0
    else:
        return None
    return struct.unpack_from(f"<{count}i", data, start)


def command_packet(cmd: int, arg: int | str | bytes | tuple[int, ...] | None = None) -> bytes:
    """A client command packet, as ARIA would send it (for the server's own tests).

    ``arg``: None, no argument; an int in [-65535, 65535], 0x3B or 0x1B + uint16 LE
    magnitude; a str, 0x2B + length + UTF-8 bytes + NUL; a tuple of ints, the
    argument-type byte 0 then each as int32 LE (SIM_SET_POSE's form); bytes, sent as
    they are. Raises ValueError for values out of range or a packet too long.
    """
    if not 0 <= int(cmd) <= 0xFF:
        raise ValueError(f"command IDs are 0..255, not {cmd!r}")
    body = bytes((int(cmd),))
    if arg is None:
        pass
    elif isinstance(arg, str):
        raw = arg.encode("utf-8")
        if len(raw) > 0xFF:
            raise ValueError("a string argument is at most 255 bytes")
        body += bytes((ARG_STR, len(raw))) + raw + b"\0"
    elif isinstance(arg, (bytes, bytearray)):
        body += bytes(arg)
    elif isinstance(arg, tuple):
        body += b"\0" + b"".join(int(v).to_bytes(4, "little", signed=True) for v in arg)
    else:
        value = int(arg)
        if not -0xFFFF <= value <= 0xFFFF:
            raise ValueError(f"an integer argument is within +-65535, not {value}")
        body += bytes((ARG_INT if value >= 0 else ARG_NEG_INT,)) + abs(value).to_bytes(2, "little")
    return packet(body)


# -- the server information packet (robot -> client) -------------------------------------
