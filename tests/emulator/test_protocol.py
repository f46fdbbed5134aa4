"""The AmigoBot wire codec against the protocol facts (framing, arguments, SIP, config)."""
import math
import random
import struct
import time

import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from appell.emulator import packets as K
from appell.emulator import protocol as P

# The doc's test vectors, whole packets.
PULSE = bytes.fromhex("fafb03000000")
CLOSE = bytes.fromhex("fafb03020002")
ENABLE_1 = bytes.fromhex("fafb06043b0100053b")
VEL_M300 = bytes.fromhex("fafb060b1b2c01371c")


def reference_checksum(b: bytes) -> int:
    """The doc's algorithm, literally."""
    c, i, n = 0, 0, len(b)
    while n > 1:
        c = (c + (b[i] << 8 | b[i + 1])) & 0xFFFF
        i += 2
        n -= 2
    if n:
        c ^= b[i]
    return c


def parse_all(data: bytes, chunks=None, now=0.0) -> tuple[list, P.Parser]:
    """Feed ``data`` (split at ``chunks`` sizes if given) then expire what is left."""
    parser = P.Parser()
    out = []
    if chunks is None:
        out += parser.feed(data, now)
    else:
        at = 0
        for size in chunks:
            out += parser.feed(data[at:at + size], now)
            at += size
        out += parser.feed(data[at:], now)
    out += parser.poll(now + 10)
    return out, parser


def valid_packets_at(stream: bytes) -> list[int]:
    """Every offset where a whole packet with a good checksum starts (brute force)."""
    found = []
    for i in range(len(stream) - 2):
        if stream[i:i + 2] != P.HEADER:
            continue
        count = stream[i + 2]
        end = i + 3 + count
        if (3 <= count <= P.MAX_COUNT and end <= len(stream)
                and reference_checksum(stream[i + 3:end - 2])
                == int.from_bytes(stream[end - 2:end], "big")):
            found.append(i)
    return found


bodies = st.binary(min_size=1, max_size=P.MAX_BODY)
ints = st.integers(-65535, 65535)

# Independent of the machine's speed: no deadline, and no health check that times the
# drawing of examples (a loaded CI machine is slow, not wrong).  Every @given here uses it.
SPEED_INDEPENDENT = settings(deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                   HealthCheck.data_too_large])


def speed_independent(**kwargs):
    return settings(SPEED_INDEPENDENT, **kwargs)


# -- framing ----------------------------------------------------------------------------

def test_doc_vectors_byte_for_byte():
    assert P.packet(b"\x00") == PULSE
    assert P.packet(b"\x02") == CLOSE
    assert P.packet(b"\x04\x3b\x01\x00") == ENABLE_1
    assert P.packet(b"\x0b\x1b\x2c\x01") == VEL_M300
    assert P.command_packet(P.Command.PULSE) == PULSE
    assert P.command_packet(P.Command.CLOSE) == CLOSE
    assert P.command_packet(P.Command.ENABLE, 1) == ENABLE_1
    assert P.command_packet(P.Command.VEL, -300) == VEL_M300


def test_doc_vector_checksums():
    assert P.checksum(b"\x00") == 0x0000
    assert P.checksum(b"\x02") == 0x0002
    assert P.checksum(b"\x04\x3b\x01\x00") == 0x053B
    assert P.checksum(b"\x0b\x1b\x2c\x01") == 0x371C


def test_doc_vectors_parse_back():
    packets, parser = parse_all(PULSE + CLOSE + ENABLE_1 + VEL_M300)
    assert [p.id for p in packets] == [0, 2, 4, 11]
    assert [p.data for p in packets[:2]] == [b"", b""]
    assert P.int_argument(packets[0].data) is None
    assert P.int_argument(packets[2].data) == 1
    assert P.int_argument(packets[3].data) == -300
    assert parser.counters == {"packets": 4, "bad_checksum": 0, "bad_count": 0,
                               "truncated": 0, "garbage_bytes": 0}


@SPEED_INDEPENDENT
@given(st.binary(max_size=400))
def test_checksum_is_the_doc_algorithm(body):
    assert P.checksum(body) == reference_checksum(body)


@SPEED_INDEPENDENT
@given(bodies)
def test_packet_frames_any_body(body):
    raw = P.packet(body)
    assert raw[:2] == P.HEADER
    assert raw[2] == len(body) + 2 == len(raw) - 3
    assert raw[3:-2] == body
    assert int.from_bytes(raw[-2:], "big") == reference_checksum(body)


def test_packet_length_limits():
    assert P.packet(bytes(P.MAX_BODY))[2] == P.MAX_COUNT == 200
    with pytest.raises(ValueError):
        P.packet(bytes(P.MAX_BODY + 1))
    with pytest.raises(ValueError):
        P.packet(b"")
    with pytest.raises(ValueError):
        P.command_packet(P.Command.SAY, "x" * 250)       # fits the length byte, not a packet


# -- arguments --------------------------------------------------------------------------

@SPEED_INDEPENDENT
@given(ints)
def test_int_argument_round_trip(value):
    raw = P.command_packet(P.Command.VEL, value)
    assert raw[4] == (0x3B if value >= 0 else 0x1B)
    assert int.from_bytes(raw[5:7], "little") == abs(value)
    (pkt,), _ = parse_all(raw)
    assert pkt.id == P.Command.VEL
    assert P.int_argument(pkt.data) == value


def test_int_argument_out_of_range_refused():
    for value in (65536, -65536):
        with pytest.raises(ValueError):
            P.command_packet(P.Command.VEL, value)


def test_int_argument_malformed_is_none():
    assert P.int_argument(b"") is None
    assert P.int_argument(b"\x3b\x01") is None                # truncated
    assert P.int_argument(b"\x2b\x01\x00") is None            # a string argument
    assert P.int_argument(b"\x00\x01\x00") is None            # unknown type byte
    assert P.int_argument(b"\x1b\x00\x00") == 0               # "minus zero"
    assert P.int_argument(b"\x3b\xff\xff\x99") == 65535       # trailing bytes ignored


@SPEED_INDEPENDENT
@given(st.text(st.characters(blacklist_characters="\0", blacklist_categories=("Cs",)),
               max_size=60))
def test_string_argument_round_trip(text):
    assume(len(text.encode("utf-8")) <= P.MAX_BODY - 4)
    raw = P.command_packet(P.Command.SAY, text)
    (pkt,), _ = parse_all(raw)
    assert pkt.data[0] == 0x2B
    assert pkt.data[1] == len(text.encode("utf-8"))
    assert pkt.data.endswith(b"\0")                           # as ARIA sends it
    assert P.string_argument(pkt.data) == text


def test_string_argument_forms():
    assert P.string_argument(b"\x2b\x05hello") == "hello"     # no NUL
    assert P.string_argument(b"\x2b\x06hello\0") == "hello"   # NUL counted in the length
    assert P.string_argument(b"\x2b\x05hello\0junk") == "hello"
    assert P.string_argument(b"\x2b\x00") == ""
    assert P.string_argument(b"\x2b\x09hello") is None        # length beyond the data
    assert P.string_argument(b"\x2b") is None
    assert P.string_argument(b"\x3b\x05hello") is None
    assert P.string_argument(b"") is None
    assert P.string_argument(b"\x2b\x02\xff\xfe") == "\ufffd\ufffd"   # never raises


def aria_vel2(left: int, right: int) -> int:
    """ARIA's com2Bytes: ((high & 0xff) << 8) + (low & 0xff), passed to comInt(short)."""
    value = ((left & 0xFF) << 8) + (right & 0xFF)
    return struct.unpack("<h", struct.pack("<H", value))[0]


@SPEED_INDEPENDENT
@given(st.integers(-128, 127), st.integers(-128, 127))
def test_vel2_round_trip(left, right):
    arg = aria_vel2(left, right)
    assert P.vel2_int(left, right) == arg
    (pkt,), _ = parse_all(P.command_packet(P.Command.VEL2, arg))
    assert P.vel2_argument(pkt.data) == (left, right)
    unsigned = ((left & 0xFF) << 8) | (right & 0xFF)          # a client that sends it unsigned
    assert P.vel2_argument(P.command_packet(P.Command.VEL2, unsigned)[4:-2]) == (left, right)


def test_vel2_signs():
    assert P.vel2_argument(b"\x3b\xff\x01") == (1, -1)        # 0x01FF
    assert P.vel2_argument(b"\x1b\xff\x00") == (-1, 1)        # -255 = 0xFF01
    assert P.vel2_argument(b"\x1b\x00\x80") == (-128, 0)      # -32768
    assert P.vel2_argument(b"\x3b\x05\x0a") == (10, 5)
    assert P.vel2_argument(b"") is None


@SPEED_INDEPENDENT
@given(st.tuples(*[st.integers(-2**31, 2**31 - 1)] * 3))
def test_int32_arguments_round_trip(values):
    raw = P.command_packet(P.Command.SIM_SET_POSE, values)
    (pkt,), _ = parse_all(raw)
    assert pkt.data == b"\0" + struct.pack("<3i", *values)    # ARIA's form
    assert P.int32_arguments(pkt.data, 3) == values
    assert P.int32_arguments(struct.pack("<3i", *values), 3) == values   # no type byte


def test_int32_arguments_malformed():
    assert P.int32_arguments(b"", 3) is None
    assert P.int32_arguments(b"\0" + bytes(10), 3) is None
    assert P.int32_arguments(b"\0" + struct.pack("<3i", 1000, -2000, 90), 3) == (1000, -2000, 90)


# -- the parser -------------------------------------------------------------------------

@speed_independent(max_examples=300)
@given(st.binary(max_size=3000), st.lists(st.integers(0, 300), max_size=30))
def test_parser_never_raises_and_stays_bounded(stream, sizes):
    parser = P.Parser()
    delivered = 0
    at, now = 0, 0.0
    for size in [*sizes, len(stream)]:
        for pkt in parser.feed(stream[at:at + size], now):
            delivered += len(pkt.encode())
        at += size
        now += 0.03
        assert parser.buffered <= P.MAX_PARTIAL
    assert delivered + parser.garbage_bytes + parser.buffered == len(stream)
    for pkt in parser.poll(now + 1):
        delivered += len(pkt.encode())
    assert parser.buffered == 0
    assert delivered + parser.garbage_bytes == len(stream)


@st.composite
def command_packets(draw):
    kind = draw(st.sampled_from(["none", "int", "str", "raw"]))
    cmd = draw(st.integers(0, 255))
    if kind == "none":
        return P.command_packet(cmd)
    if kind == "int":
        return P.command_packet(cmd, draw(ints))
    if kind == "str":
        return P.command_packet(cmd, draw(st.text(max_size=20)).replace("\0", ""))
    size = draw(st.sampled_from([0, 1, 2, 7, 60, P.MAX_BODY - 1]))
    return P.packet(bytes((cmd,)) + draw(st.binary(min_size=size, max_size=size)))


def no_fa(b: bytes) -> bytes:
    return b.replace(b"\xfa", b"\x00")


@speed_independent(max_examples=200)
@given(st.lists(st.tuples(st.binary(max_size=40), command_packets()), max_size=12),
       st.binary(max_size=40), st.lists(st.integers(1, 64), max_size=40))
def test_packets_between_garbage_without_fa_all_recovered(pairs, tail, sizes):
    stream = b"".join(no_fa(g) + p for g, p in pairs) + no_fa(tail)
    expected = [p for _, p in pairs]
    out, parser = parse_all(stream, chunks=sizes)
    assert [p.encode() for p in out] == expected
    assert parser.packets == len(expected)
    assert parser.garbage_bytes == len(stream) - sum(map(len, expected))


garbage_with_headers = st.lists(
    st.one_of(st.binary(max_size=8), st.sampled_from([b"\xfa", b"\xfb", b"\xfa\xfb",
                                                      b"\xfa\xfb\x05", b"\xfa\xfb\xc8",
                                                      b"\xfa\xfb\x02", b"\xfa\xfb\xff",
                                                      b"\xfa\xfa\xfb"])),
    max_size=6).map(b"".join)


@settings(SPEED_INDEPENDENT, max_examples=300,
          suppress_health_check=[*SPEED_INDEPENDENT.suppress_health_check,
                                 HealthCheck.filter_too_much])
@given(st.lists(st.tuples(garbage_with_headers, command_packets()), max_size=8),
       garbage_with_headers, st.lists(st.integers(1, 64), max_size=40))
def test_packets_between_garbage_with_false_headers_all_recovered(pairs, tail, sizes):
    stream = b""
    starts = []
    for garbage, pkt in pairs:
        stream += garbage
        starts.append(len(stream))
        stream += pkt
    stream += tail
    # garbage that, with its neighbours, happens to form a valid packet is out of scope
    assume(valid_packets_at(stream) == starts)
    out, _ = parse_all(stream, chunks=sizes)
    assert [p.encode() for p in out] == [p for _, p in pairs]


@speed_independent(max_examples=200)
@given(st.binary(max_size=1500), st.lists(st.integers(1, 50), max_size=60))
def test_split_points_do_not_matter(stream, sizes):
    stream = stream + PULSE + stream[::-1] + ENABLE_1
    whole, p1 = parse_all(stream)
    chunked, p2 = parse_all(stream, chunks=sizes)
    parser = P.Parser()
    bytewise = [pkt for b in stream for pkt in parser.feed(bytes((b,)), 0.0)]
    bytewise += parser.poll(10.0)
    assert whole == chunked == bytewise
    assert p1.counters == p2.counters == parser.counters
    assert whole[-1] == P.Packet(4, b"\x3b\x01\x00")


def test_bad_checksum_dropped_and_counted():
    bad = bytearray(ENABLE_1)
    bad[-1] ^= 0x01
    worse = bytearray(VEL_M300)
    worse[5] ^= 0x40                                     # a data byte
    out, parser = parse_all(bytes(bad) + PULSE + bytes(worse) + CLOSE)
    assert [p.id for p in out] == [0, 2]
    assert parser.bad_checksum == 2
    assert parser.packets == 2


@pytest.mark.parametrize("count", [0, 1, 2, 201, 250, 255])
def test_count_out_of_range_dropped_counted_and_resynced(count):
    junk = P.HEADER + bytes((count,)) + b"\x04\x3b\x01\x00\x05"
    out, parser = parse_all(junk + VEL_M300 + junk + PULSE)
    assert [p.id for p in out] == [11, 0]
    assert P.int_argument(out[0].data) == -300
    assert parser.bad_count == 2
    assert parser.bad_checksum == 0


def test_truncated_then_pause_dropped_next_packet_recovered():
    parser = P.Parser(timeout=0.1)
    assert parser.feed(ENABLE_1[:5], 0.0) == []
    assert parser.buffered == 5
    out = parser.feed(VEL_M300, 0.25)
    assert out == [P.Packet(11, b"\x1b\x2c\x01")]
    assert parser.truncated == 1
    assert parser.bad_checksum == 0
    assert parser.garbage_bytes == 5


def test_truncated_without_pause_still_finds_the_next_packet():
    # the truncated header's COUNT swallows the next packet's start; it fails its
    # checksum and the hunt resumes just after its FA
    out, parser = parse_all(ENABLE_1[:5] + VEL_M300)
    assert out == [P.Packet(11, b"\x1b\x2c\x01")]
    assert parser.bad_checksum == 1


def test_poll_expires_only_after_timeout():
    parser = P.Parser(timeout=0.125)                 # binary fractions: exact arithmetic
    parser.feed(VEL_M300[:4], 1.0)
    assert parser.poll(1.0625) == [] and parser.buffered == 4
    assert parser.poll(1.125) == [] and parser.buffered == 4       # not more than timeout yet
    assert parser.poll(1.25) == [] and parser.buffered == 0
    assert parser.truncated == 1
    assert parser.feed(VEL_M300[4:], 1.26) == []                    # the rest is garbage now
    assert parser.feed(PULSE, 1.27) == [P.Packet(0, b"")]


def test_slow_bytes_within_timeout_are_kept():
    parser = P.Parser(timeout=0.1)
    out = []
    for k, b in enumerate(ENABLE_1):
        out += parser.feed(bytes((b,)), 0.09 * k)            # 0.72 s in all, gaps < timeout
    assert out == [P.Packet(4, b"\x3b\x01\x00")]


def test_expiry_salvages_a_packet_swallowed_by_a_false_header():
    parser = P.Parser(timeout=0.1)
    assert parser.feed(b"\xfa\xfb\xc8" + ENABLE_1, 0.0) == []     # waits for 200 bytes
    assert parser.poll(0.5) == [P.Packet(4, b"\x3b\x01\x00")]
    assert parser.truncated == 1 and parser.buffered == 0


def test_garbage_counted():
    out, parser = parse_all(b"\x01\x02\x03" + PULSE + b"\xfa" + CLOSE + b"\xfb")
    assert [p.id for p in out] == [0, 2]
    assert parser.garbage_bytes == 5


# The flood tests bound the parser's work, not the machine: they time this thread's CPU
# (time.thread_time, which a loaded machine's other processes do not inflate) against a
# bound 20 and 2000 times what the linear parser takes (about 0.5 s and 0.005 s); a
# parser that rescans its input per candidate would take hours.
CPU_BOUND_S = 10.0


def test_flood_of_random_bytes_is_quick_and_bounded():
    flood = random.Random(4).randbytes(1 << 20)
    parser = P.Parser()
    delivered = 0
    start = time.thread_time()
    for k in range(0, len(flood), 65536):
        delivered += sum(len(p.encode()) for p in parser.feed(flood[k:k + 65536], 0.0))
        assert parser.buffered <= P.MAX_PARTIAL
    assert time.thread_time() - start < CPU_BOUND_S
    assert parser.garbage_bytes + parser.buffered + delivered == len(flood)
    assert parser.bad_checksum + parser.bad_count > 0          # it did look at candidates
    assert parser.feed(PULSE, 1.0) == [P.Packet(0, b"")]       # and still works afterwards


def test_flood_of_false_headers_is_bounded():
    # every third byte starts a COUNT = 200 candidate that fails its checksum
    flood = b"\xfa\xfb\xc8" * 100_000
    parser = P.Parser()
    start = time.thread_time()
    parser.feed(flood, 0.0)
    assert time.thread_time() - start < CPU_BOUND_S
    assert parser.buffered <= P.MAX_PARTIAL
    assert parser.bad_checksum > 99_000
    assert parser.feed(PULSE, 1.0) == [P.Packet(0, b"")]   # expired, then a clean start


# -- SIP --------------------------------------------------------------------------------

def state(**kw):
    base = {"x": 0.0, "y": 0.0, "theta": 0.0, "left": 0.0, "right": 0.0, "battery": 12.5,
            "stall_left": False, "stall_right": False, "motors_enabled": True,
            "estop": False, "moving": False, "rotvel": 0.0}
    return K.SipState(**{**base, **kw})


def decode(raw: bytes) -> dict:
    (pkt,), parser = parse_all(raw)
    assert parser.packets == 1 and parser.garbage_bytes == 0
    return K.parse_sip(pkt)


def angle_diff(a, b):
    return abs(math.remainder(a - b, 2 * math.pi))


def wrap_diff(a, b, period):
    return abs(math.remainder(a - b, period))


finite = {"allow_nan": False, "allow_infinity": False}


@speed_independent(max_examples=300)
@given(x=st.floats(-100, 100, **finite), y=st.floats(-100, 100, **finite),
       theta=st.floats(-20, 20, **finite), left=st.floats(-30, 30, **finite),
       right=st.floats(-30, 30, **finite), battery=st.floats(0, 25, **finite),
       rotvel=st.floats(-50, 50, **finite), lat=st.floats(-30, 30, **finite),
       flags=st.tuples(*[st.booleans()] * 5),
       temperature=st.one_of(st.none(), st.integers(-126, 127)),
       soc=st.one_of(st.none(), st.floats(0.01, 1.0)), clock=st.floats(0, 4000, **finite))
def test_sip_round_trip_within_quantization(x, y, theta, left, right, battery, rotvel, lat,
                                            flags, temperature, soc, clock):
    s = state(x=x, y=y, theta=theta, left=left, right=right, battery=battery, rotvel=rotvel,
              lateral_velocity=lat, stall_left=flags[0], stall_right=flags[1],
              motors_enabled=flags[2], estop=flags[3], moving=flags[4],
              temperature=temperature, state_of_charge=soc, uc_time=clock)
    d = decode(K.sip(s))
    eps = 1e-9
    assert wrap_diff(d["x"], x, 32.768) <= 0.0005 + eps
    assert wrap_diff(d["y"], y, 32.768) <= 0.0005 + eps
    assert 0 <= d["x"] < 32.768
    assert angle_diff(d["theta"], theta) <= K.ANGLE_UNIT / 2 + eps
    assert -math.pi < d["theta"] <= math.pi
    assert abs(d["left"] - left) <= 0.0005 + eps
    assert abs(d["right"] - right) <= 0.0005 + eps
    assert abs(d["battery"] - battery) <= 0.05 + eps
    assert abs(d["battery_precise"] - battery) <= 0.05 + eps
    assert abs(d["rotvel"] - rotvel) <= math.radians(0.05) + eps
    assert abs(d["lateral_velocity"] - lat) <= 0.0005 + eps
    assert (d["stall_left"], d["stall_right"], d["motors_enabled"], d["estop"],
            d["moving"]) == flags
    assert d["temperature"] == temperature
    assert (d["state_of_charge"] is None) == (soc is None or round(soc * 100) == 0)
    if d["state_of_charge"] is not None:
        assert abs(d["state_of_charge"] - soc) <= 0.005 + eps
    assert abs(d["uc_time"] - clock) <= 5e-7 + eps
    assert d["sonar"] == []


def test_sip_layout_matches_doc():
    """Decoded with the doc's field table, independently of parse_sip."""
    s = state(x=1.234, y=-0.5, theta=-math.pi / 2, left=0.1, right=-0.2, battery=12.7,
              stall_left=False, stall_right=True, motors_enabled=True, estop=True,
              moving=True, rotvel=math.radians(-17.3), lateral_velocity=0.0,
              temperature=31, state_of_charge=0.8, uc_time=12.345678)
    raw = K.sip(s)
    assert raw[:2] == P.HEADER and raw[3] == 0x33
    data = raw[4:-2]
    main = struct.unpack_from("<HHhhhBhhHBB", data)
    assert main == (1234, 32768 - 500, -1024, 100, -200, 127, 0x100, 0, 0x21, 0, 0)
    tail = struct.unpack_from("<BBBBBHBhHhbBII", data, 19)
    assert tail == (0, 0, 0, 0, 0, 127, 0, -173, 0, 0, 31, 80, 12345678, 0)
    assert len(data) == 19 + 24


def test_sip_ids_and_length():
    stopped = K.sip(state(moving=False))
    moving = K.sip(state(moving=True))
    assert stopped[3] == 0x32 and moving[3] == 0x33
    assert len(stopped) == len(moving) == 49
    assert stopped[2] == moving[2] == 46
    assert stopped[4:-2] == moving[4:-2]


def test_sip_xpos_wraps():
    assert decode(K.sip(state(x=-0.001)))["raw"]["xpos"] == 0x7FFF
    assert decode(K.sip(state(x=40.0)))["raw"]["xpos"] == 40000 - 0x8000
    assert decode(K.sip(state(y=-0.001)))["raw"]["ypos"] == 0x7FFF
    assert decode(K.sip(state(x=-40.0)))["raw"]["xpos"] == (-40000) % 0x8000
    # ARIA's wrap detection: deltas folded into +-0x1000 recover a step across the wrap
    a = decode(K.sip(state(x=0.002)))["raw"]["xpos"]
    b = decode(K.sip(state(x=-0.003)))["raw"]["xpos"]
    q = b - a
    q = q - 0x8000 if q > 0x1000 else q + 0x8000 if q < -0x1000 else q
    assert q == -5


@pytest.mark.parametrize("theta, units", [
    (math.pi, 2048), (-math.pi, 2048), (math.pi - 1e-9, 2048), (-math.pi + 1e-9, 2048),
    (-math.pi + 0.0008, -2047), (math.pi - 0.0008, 2047), (3 * math.pi, 2048),
    (2 * math.pi - K.ANGLE_UNIT, -1), (0.0, 0), (math.pi / 2, 1024), (-7 * math.pi / 2, 1024),
])
def test_sip_thpos_near_pi(theta, units):
    raw = decode(K.sip(state(theta=theta)))["raw"]["thpos"]
    assert raw == units
    assert angle_diff(raw * 0.001534, theta) < 0.002         # ARIA's AngleConvFactor


def test_sip_clamps_instead_of_failing():
    wild = state(x=float("nan"), y=float("inf"), theta=float("-inf"), left=100.0,
                 right=-100.0, battery=1000.0, rotvel=1e9, lateral_velocity=float("nan"),
                 temperature=500, state_of_charge=7.0, uc_time=-1.0)
    d = decode(K.sip(wild))
    raw = d["raw"]
    assert (raw["xpos"], raw["ypos"], raw["thpos"]) == (0, 0, 0)
    assert (raw["lvel"], raw["rvel"]) == (32767, -32768)
    assert raw["battery"] == 255 and raw["battery_x10"] == 10000
    assert raw["rotvel"] == 32767 and raw["latvel"] == 0
    assert raw["temperature"] == 127 and raw["state_of_charge"] == 100
    assert raw["uc_time"] == 2**32 - 1_000_000
    assert decode(K.sip(state(temperature=-1000)))["raw"]["temperature"] == -126


def test_sip_unknowns():
    d = decode(K.sip(state()))
    assert d["raw"]["temperature"] == -127 and d["temperature"] is None
    assert d["raw"]["state_of_charge"] == 0 and d["state_of_charge"] is None
    assert d["raw"]["control"] == 0 and d["raw"]["compass"] == 0


def test_parse_sip_refuses_other_packets():
    with pytest.raises(ValueError):
        K.parse_sip(P.Packet(0x20, b""))
    with pytest.raises(ValueError):
        K.parse_sip(P.Packet(0x32, b"\0" * 5))


# -- handshake and config ---------------------------------------------------------------

def test_sync_replies():
    assert K.sync_reply(0) == PULSE                          # SYNC0 echo = ID 0, no data
    assert K.sync_reply(1) == bytes.fromhex("fafb03010001")
    (pkt,), _ = parse_all(K.sync_reply(2))
    assert pkt.id == 2
    assert pkt.data == b"appell\0Pioneer\0amigo-sh\0"
    (pkt,), _ = parse_all(K.sync_reply(2, name="r2", robot_type="Pioneer", subtype="amigo"))
    assert pkt.data.split(b"\0") == [b"r2", b"Pioneer", b"amigo", b""]
    with pytest.raises(ValueError):
        K.sync_reply(3)


# The doc's field order, as far as it lists it.
DOC_CONFIG = [
    ("type", "s"), ("subtype", "s"), ("serial", "s"), ("u8", "B"), ("RotVelTop", "H"),
    ("TransVelTop", "H"), ("RotAccTop", "H"), ("TransAccTop", "H"), ("PwmMax", "H"),
    ("name", "s"), ("SipCycle", "B"), ("HostBaud", "B"), ("Aux1Baud", "B"),
    ("HasGripper", "H"), ("FrontSonar", "H"), ("RearSonar", "B"), ("LowBattery", "H"),
    ("RevCount", "H"), ("Watchdog", "H"), ("NormalMPacs", "B"), ("StallVal", "H"),
    ("StallCount", "H"), ("JoyVel", "H"), ("JoyRotVel", "H"), ("RotVelMax", "H"),
    ("TransVelMax", "H"), ("RotAccel", "H"), ("RotDecel", "H"), ("RotKP", "H"),
    ("RotKV", "H"), ("RotKI", "H"), ("TransAccel", "H"), ("TransDecel", "H"),
    ("TransKP", "H"), ("TransKV", "H"), ("TransKI", "H"), ("FrontBumps", "B"),
    ("RearBumps", "B"), ("Charger", "B"), ("SonarCycle", "B"), ("AutoBaud", "B"),
    ("GyroType", "B"), ("DriftFactor", "h"), ("Aux2Baud", "B"), ("Aux3Baud", "B"),
    ("TicksMM", "H"), ("ShutdownVolts", "H"),
]


def walk(data: bytes, fields) -> tuple[dict, int]:
    """A tiny field walker: NUL-terminated strings and little-endian integers."""
    out, at = {}, 0
    for name, kind in fields:
        if kind in ("s", "str"):
            end = data.index(b"\0", at)
            out[name] = data[at:end].decode()
            at = end + 1
        else:
            (out[name],) = struct.unpack_from("<" + kind, data, at)
            at += struct.calcsize(kind)
    return out, at


def config(**kw) -> bytes:
    (pkt,), parser = parse_all(K.config_packet(**kw))
    assert pkt.id == 0x20 and parser.packets == 1
    return pkt.data


def test_config_packet_in_doc_order_with_realistic_defaults():
    fields, _ = walk(config(), DOC_CONFIG)
    assert (fields["type"], fields["subtype"], fields["name"]) == ("Pioneer", "amigo-sh", "appell")
    assert fields["RotVelTop"] == 300 and fields["TransVelTop"] == 1000
    assert fields["SipCycle"] == 100 and fields["Watchdog"] == 2000
    assert (fields["TransAccel"], fields["TransDecel"]) == (300, 750)
    assert (fields["RotAccel"], fields["RotDecel"]) == (50, 143)
    # the hard limits admit the current values
    assert fields["RotVelMax"] <= fields["RotVelTop"]
    assert fields["TransVelMax"] <= fields["TransVelTop"]
    assert max(fields["RotAccel"], fields["RotDecel"]) <= fields["RotAccTop"]
    assert max(fields["TransAccel"], fields["TransDecel"]) <= fields["TransAccTop"]
    assert fields["TicksMM"] > 0


def test_config_packet_is_walked_to_its_end():
    data = config()
    _, at = walk(data, K.CONFIG_FIELDS)
    assert at == len(data)
    doc_names = [n.lower() for n, _ in DOC_CONFIG]
    ours = [n.lower() for n, _ in K.CONFIG_FIELDS[:len(DOC_CONFIG)]]
    # only the byte the doc leaves unnamed differs
    assert [a for a, b in zip(doc_names, ours, strict=True) if a != b] == ["u8"]
    assert [k for _, k in DOC_CONFIG] == [("s" if k == "str" else k)
                                         for _, k in K.CONFIG_FIELDS[:len(DOC_CONFIG)]]


def test_config_overrides_by_field_name():
    fields, _ = walk(config(TransVelMax=600, rotaccel=80.4, Name="robot-7", subtype="amigo",
                            DriftFactor=-5, Watchdog=10**9, SipCycle=-3), DOC_CONFIG)
    assert fields["TransVelMax"] == 600 and fields["RotAccel"] == 80
    assert fields["name"] == "robot-7" and fields["subtype"] == "amigo"
    assert fields["DriftFactor"] == -5
    assert fields["Watchdog"] == 0xFFFF and fields["SipCycle"] == 0      # clamped
    with pytest.raises(TypeError):
        K.config_packet(NoSuchField=1)
    with pytest.raises(ValueError):
        K.config_packet(Name="x\0y")
    with pytest.raises(ValueError):
        K.config_packet(Serial="s" * 100)                    # too long for one packet


def test_command_ids():
    assert P.Command.VEL2 == 32 and P.Command.SIM_SET_POSE == 224 and P.Command.GYRO == 58
    assert (P.SYNC0, P.SYNC1, P.SYNC2) == (0, 1, 2)
    assert len({int(c) for c in P.Command}) == len(P.Command)


def test_the_docs_test_vectors():
    """docs/emulator-protocol.md's whole packets, as the codec builds them."""
    import re
    from pathlib import Path
    doc = (Path(__file__).parents[2] / "docs" / "emulator-protocol.md").read_text("utf-8")
    rows = dict(re.findall(r"^\| (PULSE|CLOSE|ENABLE 1|VEL −300) \| `([0-9a-f ]+)` \|$", doc,
                           re.M))
    assert rows == {"PULSE": PULSE.hex(" "), "CLOSE": CLOSE.hex(" "),
                    "ENABLE 1": ENABLE_1.hex(" "), "VEL −300": VEL_M300.hex(" ")}


# -- strict parsing: a connection before its handshake -----------------------------------
SYNCS = b"".join(P.packet(bytes((k,))) for k in (P.SYNC0, P.SYNC1, P.SYNC2))
OPEN_ENABLE_POSE = (P.packet(bytes((1,))) + ENABLE_1
                    + P.packet(bytes((P.Command.SIM_SET_POSE,)) + b"\x00"
                               + struct.pack("<3i", 7777, 3333, 90)))


def browser_post(body: bytes) -> bytes:
    """What a page's ``fetch(url, {method: "POST", mode: "no-cors", body})`` sends."""
    return (b"POST / HTTP/1.1\r\nHost: 127.0.0.1:8101\r\nConnection: keep-alive\r\n"
            b"Content-Type: text/plain;charset=UTF-8\r\nOrigin: http://elsewhere.example\r\n"
            b"Content-Length: %d\r\n\r\n" % len(body)) + body


@pytest.mark.parametrize("split", [None, 1, 7, 64])
def test_strict_parser_refuses_a_browser_request_with_packets_behind_it(split):
    """The lenient parser finds the handshake behind the HTTP lines (the attack); the
    strict one delivers nothing and says it refused, however the bytes arrive."""
    data = browser_post(SYNCS + OPEN_ENABLE_POSE)
    lenient, _ = parse_all(data)
    assert [p.id for p in lenient] == [0, 1, 2, 1, 4, P.Command.SIM_SET_POSE]
    strict = P.Parser(strict=True)
    pieces = [data] if split is None else [data[k:k + split]
                                           for k in range(0, len(data), split)]
    out = [pkt for piece in pieces for pkt in strict.feed(piece, 0.0)]
    assert out == [] and strict.rejected
    assert strict.buffered == 0 and strict.garbage_bytes == len(data)


@pytest.mark.parametrize("junk", [b"\x00", b"G", b"\xfa\x00", P.HEADER + b"\x02",
                                  P.HEADER + b"\xff"])
def test_strict_parser_rejects_at_the_first_byte_outside_a_packet(junk):
    parser = P.Parser(strict=True)
    out = parser.feed(SYNCS + junk + PULSE, 0.0)
    assert [p.id for p in out] == [0, 1, 2]       # the packets before it are whole ones
    assert parser.rejected
    assert parser.feed(PULSE, 0.1) == []          # and nothing is taken after it


def test_strict_parser_rejects_a_bad_checksum_and_a_stalled_packet():
    bad = bytearray(ENABLE_1)
    bad[-1] ^= 1
    parser = P.Parser(strict=True)
    assert parser.feed(bytes(bad) + PULSE, 0.0) == [] and parser.rejected
    stalled = P.Parser(strict=True, timeout=0.1)
    assert stalled.feed(ENABLE_1[:5], 0.0) == []
    assert stalled.poll(0.5) == [] and stalled.rejected and stalled.truncated == 1


def test_strict_parser_takes_a_handshake_split_anywhere_then_resyncs_when_lenient():
    data = SYNCS + OPEN_ENABLE_POSE
    parser = P.Parser(strict=True)
    out = [pkt for b in data for pkt in parser.feed(bytes((b,)), 0.0)]
    assert [p.id for p in out] == [0, 1, 2, 1, 4, P.Command.SIM_SET_POSE]
    assert not parser.rejected and parser.garbage_bytes == 0
    parser.strict = False                          # the handshake is done
    assert parser.feed(b"junk" + PULSE, 0.0) == [P.Packet(0, b"")]
    assert not parser.rejected and parser.garbage_bytes == 4
