"""Integration tests of the emulator against an independent protocol client.

The client (``aria_client``, beside this file) is written from
``docs/emulator-protocol.md`` alone and imports nothing of ``appell.emulator``, so these
tests check the emulator against the spec rather than against its own codec.  The
timed tests run the emulator in this process on a simulated clock
(``simulated.SimulatedEmulator``): real TCP on loopback, but the emulator's time (its
physics, SIPs, watchdog, packet timeouts) and the client's (its waits and the arrival
time of every packet) are one virtual clock, which runs only while the test waits and
stops when a packet it waits for arrives.  So they decide the same on an idle and on a
loaded machine, and a SIP's arrival time is exact: SIPs come every 100 ms to the
microsecond.  One shared server with several robots serves most tests, each test on a
robot (a port) of its own, so that no test sees another's state; the run-log tests
have a server of their own.  What only the CLI does (its ready line, --port 0,
--duration, --aria-params, --view) runs as ``appell emulate`` in a subprocess, with
timeouts that only a hung process reaches.

Expected motion (MobileSim's AmigoBot profile, the emulator's defaults): translational
acceleration 0.3 m/s^2, deceleration 0.75 m/s^2, rotational acceleration 0.87 rad/s^2,
watchdog 2 s, SIPs every 100 ms.  Tolerances allow for one SIP period of sampling.
"""
from __future__ import annotations

import csv
import itertools
import math
import socket
import sys
import threading
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
import aria_client as A  # noqa: E402
from simulated import SimulatedEmulator  # noqa: E402

ROBOTS = 31                 # robots of the shared server: one (or two) per test
ACCEL, DECEL, ROT_ACCEL = 0.3, 0.75, 0.87
#: s: a SIP interval on the simulated clock is 100 ms, this close.  Exact to 1e-6 on an
#: idle machine; on a loaded one a SIP was once read one physics wake-up (2 ms) late
#: (delivery the clock's in-flight check missed; see appell.emulator.clock), so the bound
#: allows one such wake-up, still far inside a wrong period's or a stall's error
EXACT = 0.005


# -- fixtures -------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def server():
    emu = SimulatedEmulator(robots=ROBOTS)
    emu.free = itertools.count()
    yield emu
    emu.stop()


def _take(server, n=1):
    """n successive unused robots of the shared server: their indices."""
    first = next(server.free)
    for _ in range(n - 1):
        next(server.free)
    if first + n > len(server.ports):
        pytest.fail("the shared emulator has too few robots; raise ROBOTS")
    return list(range(first, first + n))


def open_client(server, robot) -> A.AriaClient:
    c = server.client(robot)
    c.connect_robot()
    c.next_sip(timeout=3.0)
    return c


@pytest.fixture
def robot(server):
    """A fresh, open connection to a robot no other test has used."""
    (i,) = _take(server)
    c = open_client(server, i)
    yield c
    c.close()


def keep_sending(client, send, seconds, every=0.5):
    """Call send() now and every ``every`` s (as ARIA repeats VEL/RVEL) for ``seconds``;
    the SIPs that arrived meanwhile."""
    sips = []
    end = client.now() + seconds
    while True:
        left = end - client.now()
        if left <= 0:
            return sips
        send()
        sips += client.sips_for(min(every, left))


def at(sips, t, attr):
    """``attr`` linearly interpolated at arrival time t."""
    for a, b in itertools.pairwise(sips):
        if a.t <= t <= b.t:
            f = (t - a.t) / (b.t - a.t) if b.t > a.t else 0.0
            return getattr(a, attr) + f * (getattr(b, attr) - getattr(a, attr))
    raise AssertionError(f"t = {t} outside the SIPs' span {sips[0].t}..{sips[-1].t}")


def speed(sip) -> float:
    return max(abs(sip.left), abs(sip.right))


def between(sips, t0, t1):
    return [s for s in sips if t0 <= s.t <= t1]


def angle_diff(a, b) -> float:
    return math.remainder(a - b, 2 * math.pi)


def wait_stopped(client, timeout=3.0) -> A.Sip:
    return client.wait_sip(lambda s: speed(s) < 0.005 and s.id == A.SIP_STOPPED, timeout)


# -- the client itself (no server) ------------------------------------------------------------
def test_client_codec_matches_the_protocol_notes():
    assert A.frame(A.PULSE).hex(" ") == "fa fb 03 00 00 00"
    assert A.frame(A.CLOSE).hex(" ") == "fa fb 03 02 00 02"
    assert A.frame(A.ENABLE, A.int_arg(1)).hex(" ") == "fa fb 06 04 3b 01 00 05 3b"
    assert A.frame(A.VEL, A.int_arg(-300)).hex(" ") == "fa fb 06 0b 1b 2c 01 37 1c"
    assert A.checksum(b"\x01\x02\x03") == (0x0102 ^ 0x03)
    assert A.decode_int_arg(A.vel2_arg(-5, 5)) == -(0x10000 - 0xFB05)
    assert A.vel2_arg(5, -5) == A.int_arg(0x05FB)
    parser = A.FrameParser()
    good = A.frame(A.VEL, A.int_arg(-300))
    bad = good[:-1] + b"\x00"
    got = parser.feed(b"\x00\xfa" + bad + b"\xfa\xfb\x01" + good[:4])
    got += parser.feed(good[4:])
    assert [(p.id, p.data) for p in got] == [(A.VEL, A.int_arg(-300))]
    assert parser.bad_checksum == 1 and parser.bad_count == 1
    tracker = A.PoseTracker()
    assert tracker.update(0x7FF0, 5) == (-16, 5)
    assert tracker.update(0x0010, 0x7FFF) == (16, -1)


# -- the CLI and the handshake ----------------------------------------------------------------
def test_ready_line_and_successive_ports(server):
    assert server.robot_name == "amigobot"
    assert server.count == ROBOTS
    assert server.ports == list(range(server.port, server.port + ROBOTS))
    cli = A.EmulatorProcess(robots=3)
    try:
        assert cli.ports == list(range(cli.port, cli.port + 3))
        assert cli.ready_line == (f"appell emulate: amigobot x 3 listening on "
                                  f"127.0.0.1:{cli.port}-{cli.port + 2}")
        with cli.client(2) as c:                # and the last port serves a robot
            assert c.handshake(step_timeout=30).subtype == "amigo-sh"
    finally:
        cli.stop()


def test_port_0_gives_successive_free_ports():
    """--port 0: the OS chooses the first port; the others follow it (not ports 1, 2...);
    --duration ends the emulator cleanly, its --log in place."""
    import subprocess
    import tempfile
    log = Path(tempfile.mkdtemp()) / "run.csv"
    proc = subprocess.run([sys.executable, "-m", "appell.cli", "emulate", "--port", "0",
                           "--robots", "2", "--duration", "0.5", "--quiet", "--log", log],
                          capture_output=True, text=True, timeout=300)
    line = proc.stdout.strip().splitlines()[0] if proc.stdout.strip() else ""
    m = A.READY.match(line)
    assert m, (proc.returncode, proc.stdout, proc.stderr[-1000:])
    assert proc.returncode == 0, "--duration should end the emulator cleanly"
    with open(log, newline="") as f:                 # and put its --log in place
        rows = list(csv.DictReader(f))
    assert rows and {r["robot"] for r in rows} == {"0", "1"}
    first, last = int(m.group(4)), int(m.group(5) or m.group(4))
    assert first >= 1024 and last == first + 1, line


def test_handshake_reports_pioneer_amigo_sh(server):
    (i,) = _take(server)
    c = server.client(i)
    try:
        # step by step, checking each echo
        for sync in (A.SYNC0, A.SYNC1):
            c.send(sync)
            pkt = c.read_packet(2.0)
            assert (pkt.id, pkt.data) == (sync, b"")
        c.send(A.SYNC2)
        pkt = c.read_packet(2.0)
        assert pkt.id == A.SYNC2
        assert pkt.data.count(b"\0") == 3 and pkt.data.endswith(b"\0")
        name, kind, subtype = pkt.data[:-1].split(b"\0")
        assert name and kind == b"Pioneer" and subtype == b"amigo-sh"
        # and through the client's retrying handshake on a second connection
        with server.client(i) as c2:
            info = c2.handshake()
            assert (info.type, info.subtype) == ("Pioneer", "amigo-sh")
            assert info.name == name.decode()
    finally:
        c.close()


def test_handshake_restarts_after_out_of_order_sync(server):
    """A client that starts again at SYNC0 half-way (as ARIA does on a wrong reply) is followed."""
    (i,) = _take(server)
    c = server.client(i)
    try:
        c.send(A.SYNC0)
        assert c.read_packet(2.0).id == A.SYNC0
        c.send(A.SYNC1)
        assert c.read_packet(2.0).id == A.SYNC1
        info = c.handshake()            # SYNC0 again, then 1, 2
        assert info.subtype == "amigo-sh"
        c.open()
        assert c.next_sip(3.0).id in (A.SIP_STOPPED, A.SIP_MOVING)
    finally:
        c.close()


# -- SIP stream -----------------------------------------------------------------------------
def test_sips_every_100_ms_only_while_open(server):
    (i,) = _take(server)
    c = server.client(i)
    try:
        c.handshake()
        assert c.sips_for(0.4) == [], "SIPs before OPEN"
        c.open()
        first = c.next_sip(3.0)
        sips = [first] + c.sips_for(2.0)
        # 21 in 2 s at 100 ms (the one due at the window's very end in or out of it by
        # a rounding of the clock), each 100 ms after the last
        assert 20 <= len(sips) <= 21, len(sips)
        dt = A.intervals([s.t for s in sips])
        assert all(abs(d - 0.100) < EXACT for d in dt), dt
        # the robot's clock (uC time) is the physics time: it runs at the SIPs' pace, as
        # far behind them as the physics loop's wake-ups every 2 ms (plus a step) make it
        clock = A.intervals([s.tail["uc_time"] / 1e6 for s in sips])
        assert all(abs(d - 0.100) <= 0.003 + 1e-6 for d in clock), clock
        s = sips[-1]
        assert s.id == A.SIP_STOPPED and s.motors_enabled and not s.estop
        assert (s.x, s.y, s.theta, s.left, s.right) == (0, 0, 0, 0, 0)
        assert 10.0 <= s.battery <= 15.0
        assert "rotvel" in s.tail
        assert c.parser.bad_checksum == 0 and c.parser.garbage == 0
        c.send(A.CLOSE)
        c.sleep(0.3)
        c.drain()
        assert c.sips_for(0.5) == [], "SIPs after CLOSE"
    finally:
        c.disconnect()


# -- motion -----------------------------------------------------------------------------------
def test_vel_300_for_2_s(robot):
    c = robot
    start = c.latest_sip()
    t0 = c.now()
    sips = keep_sending(c, lambda: c.vel(300), 2.3)
    # 2 s at 300 mm/s less the 1 s ramp at 0.3 m/s^2: 600 - 150 = 450 mm (less the PID lag)
    x2 = at(sips, t0 + 2.0, "x") - start.x
    assert 0.400 <= x2 <= 0.480, x2
    cruise = between(sips, t0 + 1.4, t0 + 2.3)
    assert len(cruise) >= 7
    for s in cruise:
        assert abs(s.left - 0.300) < 0.015 and abs(s.right - 0.300) < 0.015, s
        assert s.id == A.SIP_MOVING
        assert abs(s.rotvel) < math.radians(2)
    ramp = between(sips, t0 + 0.3, t0 + 0.7)
    for s in ramp:                       # on the ramp: about 0.3 m/s^2 x t
        assert abs(s.left - ACCEL * (s.t - t0)) < 0.045, (s.t - t0, s.left)
    last = sips[-1]
    assert abs(last.y) < 0.005 and abs(last.theta) < math.radians(1.0)
    c.stop()
    s = wait_stopped(c, 2.0)
    assert s.id == A.SIP_STOPPED


def test_rvel_45_turns(robot):
    c = robot
    start = c.latest_sip()
    t0 = c.now()
    sips = keep_sending(c, lambda: c.rvel(45), 2.2)
    w, a = math.radians(45), ROT_ACCEL
    ramp = w / a                                           # 0.90 s
    expected = w * ramp / 2 + w * (2.0 - ramp)             # 69.7 deg after 2 s
    turned = angle_diff(at(sips, t0 + 2.0, "theta"), start.theta)
    assert abs(math.degrees(turned - expected)) < 8, (math.degrees(turned),
                                                        math.degrees(expected))
    cruise = between(sips, t0 + 1.3, t0 + 2.2)
    assert cruise
    for s in cruise:
        assert abs(math.degrees(s.rotvel) - 45) < 3, math.degrees(s.rotvel)
        # wheels opposite: 45 deg/s x 90.9 mm
        assert abs(s.right - w / A.DIFF_CONV / 1000) < 0.010
        assert abs(s.left + w / A.DIFF_CONV / 1000) < 0.010
        assert s.id == A.SIP_MOVING
    assert math.hypot(sips[-1].x - start.x, sips[-1].y - start.y) < 0.02
    c.stop()
    wait_stopped(c, 3.0)


@pytest.mark.parametrize("left,right", [(10, 5), (5, -5), (-5, 5)])
def test_vel2_drives_the_wheels_separately(server, left, right):
    (i,) = _take(server)
    c = open_client(server, i)
    try:
        start = c.latest_sip()
        sips = keep_sending(c, lambda: c.vel2(left, right), 1.4)
        tail = sips[-4:]
        for s in tail:
            assert abs(s.left - left * A.VEL2_DIVISOR / 1000) < 0.015, (s.left, s.right)
            assert abs(s.right - right * A.VEL2_DIVISOR / 1000) < 0.015, (s.left, s.right)
        turned = angle_diff(sips[-1].theta, start.theta)
        # right slower than left: clockwise (theta decreases), and the other way round
        assert math.copysign(1, turned) == math.copysign(1, right - left)
        assert abs(turned) > math.radians(10)
        if left + right == 0:
            assert math.hypot(sips[-1].x - start.x, sips[-1].y - start.y) < 0.02
        c.stop()
        wait_stopped(c, 3.0)
    finally:
        c.close()


def _cruise(c, mm_s=300, seconds=1.3):
    keep_sending(c, lambda: c.vel(mm_s), seconds)
    s = c.latest_sip()
    assert abs(s.left - mm_s / 1000) < 0.02, s
    return s


def test_estop_stops_at_once_stop_decelerates(robot):
    c = robot
    # STOP: the 0.75 m/s^2 profile, 0.4 s and about 60 mm from 300 mm/s
    before = _cruise(c)
    t0 = c.now()
    c.stop()
    sips = c.sips_for(1.2)
    v = at(sips, t0 + 0.15, "left")
    assert 0.10 < v < 0.26, v
    assert all(speed(s) < 0.01 for s in between(sips, t0 + 0.7, t0 + 1.2))
    stop_distance = sips[-1].x - before.x - 0.3 * (t0 - before.t)
    assert 0.035 < stop_distance < 0.10, stop_distance
    assert sips[-1].id == A.SIP_STOPPED
    # ESTOP: at once (the motors brake as hard as they can)
    before = _cruise(c)
    t0 = c.now()
    c.estop()
    sips = c.sips_for(1.0)
    assert all(speed(s) < 0.03 for s in between(sips, t0 + 0.3, t0 + 1.0)), [
        (round(s.t - t0, 3), s.left) for s in sips]
    estop_distance = sips[-1].x - before.x - 0.3 * (t0 - before.t)
    assert estop_distance < 0.035, estop_distance
    assert sips[-1].estop, "FLAGS bit 5 (e-stop) not set after ESTOP"
    assert sips[-1].id == A.SIP_STOPPED
    # a new motion command clears it
    c.vel(100)
    s = c.wait_sip(lambda s: s.left > 0.05, 2.0)
    assert not s.estop
    c.stop()


def test_watchdog_stops_the_robot_2_s_after_the_last_command(server):
    """Robot a gets VEL 300 once and then silence: it stops about 2 s later.  Robot b, at
    the same time, gets VEL 300 and then PULSE every 0.5 s (as ARIA sends when idle):
    PULSE is a command and keeps it going."""
    i, j = _take(server, 2)
    a, b = open_client(server, i), open_client(server, j)
    try:
        a.latest_sip()
        b.latest_sip()
        t0 = a.now()
        a.vel(300)
        b.vel(300)
        pulses = keep_sending(b, b.pulse, 3.3)
        # robot a's SIPs of those 3.3 s, queued meanwhile by its reader thread
        sips = [A.decode_sip(p) for p in a.drain() if p.id in (A.SIP_STOPPED, A.SIP_MOVING)]
        assert at(sips, t0 + 1.8, "left") > 0.28, "stopped before the watchdog's 2 s"
        slowing = next(s for s in sips if s.t > t0 + 1.2 and s.left < 0.27)
        assert 1.9 < slowing.t - t0 < 2.4, slowing.t - t0
        assert all(speed(s) < 0.01 and s.id == A.SIP_STOPPED
                   for s in between(sips, t0 + 2.8, t0 + 3.3))
        late = between(pulses, t0 + 2.3, t0 + 3.3)
        assert late and all(s.left > 0.28 for s in late), [s.left for s in late]
        b.stop()
        wait_stopped(b)
    finally:
        a.close()
        b.close()


def test_sim_set_pose_moves_the_reported_pose(robot):
    c = robot
    c.sim_set_pose(1000, -500, 90)                # ARIA's form: type byte 0, 3 x int32
    s = c.wait_sip(lambda s: abs(s.x - 1.0) < 0.002, 1.0)
    s = c.latest_sip()
    assert abs(s.x - 1.0) < 0.002 and abs(s.y + 0.5) < 0.002, (s.x, s.y)
    assert s.y_raw == (-500) % 0x8000
    assert abs(angle_diff(s.theta, math.pi / 2)) < math.radians(0.2)
    assert speed(s) < 0.001 and s.id == A.SIP_STOPPED
    c.sim_set_pose(-2000, 3000, -45, type_byte=False)     # the three int32 alone
    s = c.wait_sip(lambda s: abs(s.x + 2.0) < 0.002, 1.0)
    assert abs(s.y - 3.0) < 0.002 and abs(angle_diff(s.theta, -math.pi / 4)) < 0.004
    # and motion continues from there, along the new heading
    c.tracker.reset()
    start = c.latest_sip()
    keep_sending(c, lambda: c.vel(300), 1.2)
    c.stop()
    end = wait_stopped(c)
    dx, dy = end.x - start.x, end.y - start.y
    assert math.hypot(dx, dy) > 0.15
    assert abs(angle_diff(math.atan2(dy, dx), -math.pi / 4)) < math.radians(3)


def test_position_wraps_at_15_bits(robot):
    """XPOS is 15 bits: driving from -0.2 m past 0 the raw value wraps from 32767 to 0,
    which a client's tracker follows; the unwrapped path has no jump."""
    c = robot
    c.sim_set_pose(-200, 30000, 0)        # y = 30 m: clear of the other robots (y <= 0)
    c.wait_sip(lambda s: s.x_raw == (-200) % 0x8000, 1.0)
    c.tracker.reset()
    sips = [c.latest_sip()] + keep_sending(c, lambda: c.vel(300), 1.8)
    c.stop()
    sips += c.sips_for(0.6)
    xs = [s.x for s in sips]
    assert xs[0] == pytest.approx(-0.2, abs=0.002)
    assert xs[-1] > 0.05, xs[-1]
    assert any(s.x_raw > 0x7000 for s in sips) and any(s.x_raw < 0x1000 for s in sips)
    jumps = [(k, a, b) for k, (a, b) in enumerate(itertools.pairwise(xs))
             if not -0.003 <= b - a < 0.05]
    assert not jumps, jumps


def test_seto_zeros_the_odometry(robot):
    c = robot
    keep_sending(c, lambda: c.vel(300), 1.0)
    c.rvel(30)
    c.sleep(0.5)
    c.stop()
    moved = wait_stopped(c, 3.0)
    assert moved.x > 0.1 and abs(moved.theta) > math.radians(3)
    c.seto()
    s = c.wait_sip(lambda s: s.x_raw == 0, 1.0)
    assert (s.x_raw, s.y_raw) == (0, 0) and abs(s.theta) < 1e-9, s
    # a loaded machine may let the stopping wheels creep a millimetre after SETO
    later = c.latest_sip()
    assert abs(later.x) <= 0.003 and abs(later.y) <= 0.003, later


def test_enable_0_clears_the_motors_flag(robot):
    c = robot
    assert c.latest_sip().motors_enabled
    c.enable(False)
    s = c.wait_sip(lambda s: not s.motors_enabled, 1.0)
    x0 = s.x
    sips = keep_sending(c, lambda: c.vel(300), 1.0)
    assert all(not s.motors_enabled for s in sips)
    assert abs(sips[-1].x - x0) < 0.005, "moved with the motors disabled"
    c.stop()
    c.enable(True)
    c.wait_sip(lambda s: s.motors_enabled, 1.0)
    c.vel(200)
    c.wait_sip(lambda s: s.left > 0.1, 2.0)
    c.stop()


def test_config_returns_a_config_packet(robot):
    c = robot
    c.config()
    cfg = A.decode_config(c.expect(A.CONFIG_PACKET, 1.0))
    assert cfg["_complete"], cfg
    assert cfg["type"] == "Pioneer" and cfg["subtype"] == "amigo-sh"
    assert cfg["SipCycle"] == 100
    assert cfg["Watchdog"] == 2000
    assert cfg["TransVelMax"] == 750 and cfg["TransAccel"] == 300 and cfg["TransDecel"] == 750
    assert cfg["RotVelMax"] == 300 and cfg["RotAccel"] == round(math.degrees(ROT_ACCEL))
    # the *Top values are hard limits for ARIA: realistic and not below the current maxima
    assert 750 <= cfg["TransVelTop"] <= 2000 and 300 <= cfg["RotVelTop"] <= 720
    assert cfg["TransAccTop"] >= cfg["TransAccel"] and cfg["RotAccTop"] >= cfg["RotAccel"]
    # SETV / SETA show up in it
    c.setv(500)
    c.seta(200)
    c.seta(-400)
    c.config()
    cfg = A.decode_config(c.expect(A.CONFIG_PACKET, 1.0))
    assert (cfg["TransVelMax"], cfg["TransAccel"], cfg["TransDecel"]) == (500, 200, 400)


def test_setv_seta_limit_the_profile(robot):
    c = robot
    c.setv(200)
    c.seta(600)
    c.latest_sip()
    t0 = c.now()
    sips = keep_sending(c, lambda: c.vel(500), 1.2)
    assert abs(at(sips, t0 + 0.2, "left") - 0.12) < 0.04    # 0.6 m/s^2 ramp
    assert all(abs(s.left - 0.2) < 0.012 for s in between(sips, t0 + 0.7, t0 + 1.2))
    c.stop()
    moved = wait_stopped(c)
    assert moved.x > 0.1
    # SIM_RESET: back to the start, with the default limits
    c.sim_reset()
    s = c.wait_sip(lambda s: (s.x_raw, s.y_raw) == (0, 0), 1.0)
    assert abs(s.theta) < 1e-9 and speed(s) < 0.001
    c.config()
    cfg = A.decode_config(c.expect(A.CONFIG_PACKET, 1.0))
    assert (cfg["TransVelMax"], cfg["TransAccel"], cfg["TransDecel"]) == (750, 300, 750)


def test_motion_commands_while_disabled(robot):
    """VEL sent while the motors are off: the robot stands still and says so (SIP 0x32),
    and ENABLE 1 does not make it lurch to the speed the profile ran up meanwhile: it
    starts from rest within the 0.3 m/s^2 profile (or waits for a new command)."""
    c = robot
    c.enable(False)
    c.wait_sip(lambda s: not s.motors_enabled, 1.0)
    sips = keep_sending(c, lambda: c.vel(300), 1.2)
    problems = []
    still = sips[-5:]
    if not all(speed(s) < 0.001 for s in still):
        problems.append(f"moved with the motors off: {[s.left for s in still]}")
    if any(s.id != A.SIP_STOPPED for s in still):
        problems.append(f"SIP IDs {[hex(s.id) for s in still]} for a robot standing still "
                        "with its motors off (0x32 expected)")
    c.enable(True)
    t0 = c.now()
    after = keep_sending(c, lambda: c.vel(300), 0.6)
    fast = [(round(s.t - t0, 2), s.left) for s in after if s.left > ACCEL * (s.t - t0) + 0.05]
    if fast:
        problems.append(f"after ENABLE 1 the wheels jump ahead of the 0.3 m/s^2 profile "
                        f"(t after ENABLE, m/s): {fast}")
    c.stop()
    wait_stopped(c)
    assert not problems, "; ".join(problems)


def test_move_and_dhead(robot):
    c = robot
    start = c.latest_sip()
    c.move(200)
    s = c.wait_sip(lambda s: s.t - start.t > 0.5 and s.id == A.SIP_STOPPED, 5.0)
    assert abs(s.x - start.x - 0.2) < 0.015, s.x - start.x
    c.dhead(45)
    s = c.wait_sip(lambda s: abs(s.rotvel) > 0.1, 2.0)
    s = c.wait_sip(lambda s: s.id == A.SIP_STOPPED, 5.0)
    assert abs(math.degrees(angle_diff(s.theta, start.theta)) - 45) < 3
    c.head(0)
    c.wait_sip(lambda s: abs(s.rotvel) > 0.1, 2.0)
    s = c.wait_sip(lambda s: s.id == A.SIP_STOPPED, 5.0)
    assert abs(math.degrees(s.theta)) < 3


def test_each_connection_starts_a_fresh_session(server):
    """A new client gets the robot file's limits and odometry (0, 0, 0), not what the last
    client left (MobileSim resets the odometry too); the robot stays where it is."""
    (i,) = _take(server)
    c = open_client(server, i)
    c.setv(200)
    c.seta(600)
    c.rvel(30)
    keep_sending(c, lambda: c.vel(150), 1.5)
    c.stop()
    before = wait_stopped(c)
    assert before.x > 0.1 and before.theta > 0.3
    c.close()
    c = open_client(server, i)
    try:
        s = c.latest_sip()
        assert (s.x_raw, s.y_raw) == (0, 0) and s.theta == 0.0
        c.config()
        cfg = A.decode_config(c.expect(A.CONFIG_PACKET, 1.0))
        assert (cfg["TransVelMax"], cfg["TransAccel"], cfg["TransDecel"]) == (750, 300, 750)
        # the robot did not jump back: driving 0.2 m straight on moves the odometry 0.2 m
        # along its own new x axis
        c.move(200)
        s = c.wait_sip(lambda s: s.x > 0.15 and s.id == A.SIP_STOPPED, 5.0, pulse=True)
        assert abs(s.x - 0.2) < 0.015 and abs(s.y) < 0.005
    finally:
        c.close()


def test_vel_and_head_together_drive_and_turn(robot):
    """ARIA's actions send VEL and HEAD together every cycle: the robot drives at the speed
    while it turns to the heading (they used to cancel each other)."""
    c = robot
    sips = keep_sending(c, lambda: (c.vel(200), c.head(45)), 4.0)
    last = sips[-1]
    assert abs((last.left + last.right) / 2 - 0.2) < 0.01
    assert abs(math.degrees(angle_diff(last.theta, math.radians(45)))) < 2
    c.stop()
    wait_stopped(c)


@pytest.mark.parametrize("rotation", ["RVEL 0", "HEAD 45"])
def test_move_goes_the_whole_distance_beside_a_rotation_command(robot, rotation):
    """MOVE 500 with RVEL 0 before it (it used to stop after 8 mm) or HEAD 45 after it
    (it used to move 0 mm): 0.5 m, straight or along an arc that ends at 45 degrees."""
    c = robot
    start = c.latest_sip()
    if rotation == "RVEL 0":
        c.rvel(0)
        c.move(500)
    else:
        c.move(500)
        c.head(45)
    s = c.wait_sip(lambda s: s.t - start.t > 1.0 and s.id == A.SIP_STOPPED, 8.0, pulse=True)
    moved = math.hypot(s.x - start.x, s.y - start.y)
    if rotation == "RVEL 0":
        assert abs(moved - 0.5) < 0.015
    else:
        assert moved > 0.4                                        # the chord of the arc
        assert abs(math.degrees(angle_diff(s.theta, math.radians(45)))) < 2


@pytest.mark.slow
def test_a_pioneer_announces_itself_as_one():
    """The robot file's [emulator] table: ARIA loads params/p3dx-sh.p for a Pioneer 3-DX, and
    the config packet promises no sonar the emulator does not have."""
    emu = SimulatedEmulator(robot="pioneer3dx")
    try:
        with emu.client(0) as c:
            info = c.connect_robot()
            assert (info.type, info.subtype) == ("Pioneer", "p3dx-sh")
            c.config()
            cfg = A.decode_config(c.expect(A.CONFIG_PACKET, 1.0))
            assert cfg["subtype"] == "p3dx-sh" and cfg["TransVelMax"] == 1000
            assert cfg["TransVelTop"] == 1200 and cfg["RotVelMax"] == 100
            assert cfg["TransDecel"] == 600
    finally:
        emu.stop()


def test_a_mecanum_base_strafes_on_latvel_and_tells_aria_it_can(tmp_path):
    """LATVEL moves a holonomic base sideways: the SIP's LATVEL and pose say so, its wheel
    speeds (LVEL, RVEL) stay those of no forward motion; the config packet has the lateral
    limits, and --aria-params writes the parameter file that makes ARIA send LATVEL."""
    import subprocess
    params = tmp_path / "mecanum4.p"
    done = subprocess.run([sys.executable, "-m", "appell.cli", "emulate", "mecanum4",
                           "--port", "0", "--duration", "0.2", "--quiet",
                           "--aria-params", params], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    text = params.read_text()
    assert "Subclass mecanum4" in text and "HasLatVel true" in text
    assert "DiffConvFactor 0.00632911" in text          # 1 / 158 mm, the half-track
    emu = SimulatedEmulator(robot="mecanum4")
    try:
        with emu.client(0) as c:
            info = c.connect_robot()
            assert info.subtype == "mecanum4"
            c.config()
            cfg = A.decode_config(c.expect(A.CONFIG_PACKET, 1.0))
            assert cfg["LatVelTop"] == 800 and cfg["LatVelMax"] == 750
            assert cfg["LatAccel"] == 300 and cfg["LatDecel"] == 750
            start = c.latest_sip()
            t0 = c.now()
            sips = keep_sending(c, lambda: c.latvel(-200), 2.5)
            cruise = between(sips, t0 + 1.2, t0 + 2.5)
            assert cruise
            for s in cruise:
                assert abs(s.lateral + 0.200) < 0.01, s.lateral
                assert abs(s.left) < 0.01 and abs(s.right) < 0.01 and abs(s.rotvel) < 0.02
                assert s.id == A.SIP_MOVING
            # 2 s to the right at 0.2 m/s less the 0.67 s ramp at 0.3 m/s^2: 333 mm
            y2 = at(sips, t0 + 2.0, "y") - start.y
            assert -0.36 < y2 < -0.29, y2
            assert abs(sips[-1].x - start.x) < 0.01
            c.stop()
            s = c.wait_sip(lambda s: abs(s.lateral) < 0.002 and s.id == A.SIP_STOPPED, 3.0)
            assert abs(s.lateral) < 0.002
    finally:
        emu.stop()


def _sonar_robot(tmp_path, model: str, noise: float) -> Path:
    """AmigoBot's robot file with the sonar model and noise changed."""
    from importlib import resources
    text = (resources.files("appell.robots") / "data" / "amigobot.toml").read_text()
    text = text.replace("cycle = 0.04 ", f'model = "{model}"\nnoise = {noise}\ncycle = 0.04 ')
    path = tmp_path / "amigo_sonar.toml"
    path.write_text(text)
    return path


def test_sonar_ranges_in_the_sip_are_the_exact_distances(tmp_path):
    """AmigoBot at the origin facing a wall 1 m ahead (MobileSim's model, no noise): the
    SIPs carry each transducer's range along its axis, in mm, at one reading per 40 ms;
    SONAR 0 stops them and clears the flag bits, SONAR 1 starts them again."""
    wall = tmp_path / "wall.map"
    wall.write_text('2D-Map\nCairn: RobotHome 0 0 0 "" ICON "Start"\nLINES\n1000 -2000 1000 2000\n')
    emu = SimulatedEmulator(robot=_sonar_robot(tmp_path, "axis", 0), world_map=wall)
    units = {0: (70, 100, 90), 1: (125, 75, 41), 2: (144, 30, 15), 3: (144, -30, -15),
             4: (120, -75, -41), 5: (70, -100, -90), 6: (-146, -58, -145),
             7: (-146, 58, 145)}          # ARIA amigo-sh.p: SonarUnit n x y heading
    try:
        with emu.client(0) as c:
            c.connect_robot()
            sips = c.sips_for(1.0)
            seen = {}
            for s in sips:
                assert s.flags & 0b11110 == 0b11110      # sonar on
                seen.update(s.sonars)
            per_sip = [len(s.sonars) for s in sips[2:]]
            assert 1 <= min(per_sip) and max(per_sip) <= 4 and sum(per_sip) >= 15
            for n, (x, y, h) in units.items():
                c_h = math.cos(math.radians(h))
                exact = (1000 - x) / c_h if c_h > 0 else 4335
                assert seen[n] == round(min(exact, 4335)), (n, seen[n], exact)
            c.com_int(A.SONAR, 0)
            c.sips_for(0.3)
            quiet = c.sips_for(0.5)
            assert all(not s.sonars and s.flags & 0b11110 == 0 for s in quiet)
            c.com_int(A.SONAR, 1)
            c.sips_for(0.3)
            assert any(s.sonars for s in c.sips_for(0.5))
    finally:
        emu.stop()


def test_an_avoiding_client_finds_its_way_between_obstacles():
    """The test client's AvoidFront over the network, 20 s in the obstacle course: it
    drives, turns away from what its sonar sees, and never stalls against anything."""
    emu = SimulatedEmulator(world_map="obstacles")
    try:
        with emu.client(0) as c:
            c.connect_robot()
            brain = A.AvoidFront()
            sips, end = [], c.now() + 20.0
            while c.now() < end:
                for s in c.sips_for(0.1):
                    brain.update(s.sonars)
                    sips.append(s)
                vel, rvel = brain.command()
                c.vel(vel)
                c.rvel(rvel)
            assert not any(s.stall_left or s.stall_right for s in sips)
            travelled = sum(math.hypot(b.x - a.x, b.y - a.y) for a, b in itertools.pairwise(sips))
            assert travelled > 2.0                                # it went somewhere
            assert any(abs(s.rotvel) > 0.3 for s in sips)         # and turned away
    finally:
        emu.stop()


def _scan(client, packet_id, timeout=3.0) -> list[int]:
    """One whole scan of the simulated laser (ranges in mm) from its 0x60 or 0x61 packets."""
    ranges, end = {}, client.now() + timeout
    while client.now() < end:
        pkt = client.read_packet(timeout)
        if pkt.id != packet_id:
            continue
        r = A.Reader(pkt.data)
        if packet_id == 0x60:
            r.i16(), r.i16(), r.i16()                     # the odometric pose
        total, first, n = r.u16(), r.u16(), r.u8()
        for k in range(n):
            ranges[first + k] = r.u16()
            if packet_id == 0x61:
                r.u8(), r.u8(), r.u8()                    # reflectance and two spare bytes
        if len(ranges) == total and first + n == total:
            return [ranges[k] for k in range(total)]
    raise AssertionError(f"no whole scan within {timeout} s")


def test_a_pioneer_has_the_simulated_laser_aria_asks_a_simulator_for():
    """Serial SIM (ARIA then uses ArSimulatedLaser); commands 36, 37, 38 set the scan and
    35 starts it; after every SIP the whole scan comes in packets of 32 readings, ray-cast
    in the obstacle course: a box 1.5 m ahead, the arena's walls 4 m to either side.
    SIM_STAT answers with SIMSTAT (the true pose)."""
    emu = SimulatedEmulator(robot="pioneer3dx", world_map="obstacles")
    try:
        with emu.client(0) as c:
            c.connect_robot()
            c.config()
            assert A.decode_config(c.expect(A.CONFIG_PACKET, 1.0))["serial"] == "SIM"
            for cid, value in ((36, -90), (37, 90), (38, 100), (35, 2)):
                c.com_int(cid, value)
            scan = _scan(c, 0x61)
            assert len(scan) == 181                      # -90 ... 90 degrees, 1 degree apart
            assert abs(scan[90] - (1500 - 21)) < 25      # LaserX 21 mm ahead of A
            assert abs(scan[0] - 4000) < 25 and abs(scan[180] - 4000) < 25
            c.com_int(38, 50)                            # half a degree, plain packets
            c.com_int(35, 1)
            assert len(_scan(c, 0x60)) == 361
            c.com_int(35, 0)
            c.drain()
            c.sips_for(0.3)
            assert not any(p.id in (0x60, 0x61) for p in c.drain())
            c.sim_set_pose(1000, -2000, 30)
            c.com_int(A.SIM_STAT, 1)
            stat = c.expect(0x62, 1.0)
            r = A.Reader(stat.data)
            r.u8(), r.u8(), r.u32(), r.u16(), r.u16(), r.u16()   # names, flags, intervals
            assert (r.i32(), r.i32(), r.i32(), r.i32()) == (1000, -2000, 0, 30)
    finally:
        emu.stop()


# -- robustness -------------------------------------------------------------------------------
def test_unknown_commands_are_ignored(robot):
    c = robot
    c.latest_sip()
    for cid in (3, 14, 16, 17, 24, 99, 123, 200, 226, 250, 255):
        c.send(cid)
        c.send(cid, A.int_arg(1234))
        c.send(cid, A.int_arg(-7) + b"trailing")
    c.com_str(A.SAY, "hello")
    c.com_int(A.SONAR, 0)
    c.com_int(A.SIM_CTRL, 3)
    c.send(A.VEL, b"")                      # a known command without its argument
    c.send(A.VEL, b"\x2b\x02hi")            # ... or with a string instead of an integer
    c.latvel(300)                           # a differential drive cannot strafe
    c.lataccel(500)
    sips = c.sips_for(1.5)
    dt = A.intervals([s.t for s in sips])
    assert 14 <= len(sips) <= 15, (len(sips), dt)         # 15 at 100 ms
    assert all(abs(d - 0.100) < EXACT for d in dt), dt
    assert not c.closed.is_set()
    assert all(speed(s) < 0.001 for s in sips), [(s.left, s.right) for s in sips]
    assert all(s.lateral == 0 for s in sips)
    c.vel(200)                              # and it still obeys
    c.wait_sip(lambda s: s.left > 0.1, 2.0)
    c.stop()


def test_stalled_packet_is_dropped_after_100_ms(robot):
    """A packet whose bytes stop arriving for ~100 ms is dropped (its tail, arriving
    later, is garbage); one split by a short pause still counts."""
    c = robot
    c.latest_sip()
    vel = A.frame(A.VEL, A.int_arg(300))
    c.send_raw(vel[:5])
    c.sleep(0.4)
    c.send_raw(vel[5:])
    sips = c.sips_for(0.8)
    assert all(speed(s) < 0.001 for s in sips), "a packet stalled for 400 ms was taken"
    c.send_raw(vel[:5])
    c.sleep(0.02)
    c.send_raw(vel[5:])
    c.wait_sip(lambda s: s.left > 0.05, 2.0)
    c.stop()
    wait_stopped(c)


def test_two_robots_on_successive_ports_are_independent(server):
    i, j = _take(server, 2)
    assert server.ports[j] == server.ports[i] + 1
    a, b = open_client(server, i), open_client(server, j)
    try:
        b.sim_set_pose(500, 500, 0)
        b.wait_sip(lambda s: abs(s.x - 0.5) < 0.002, 1.0)
        a0, b0 = a.latest_sip(), b.latest_sip()
        assert abs(a0.x) < 0.002, "SIM_SET_POSE of one robot moved the other"

        def both():
            a.vel(300)
            b.rvel(-30)
        keep_sending(a, both, 1.5)
        a1, b1 = a.latest_sip(), b.latest_sip()
        assert a1.x - a0.x > 0.15 and abs(angle_diff(a1.theta, a0.theta)) < math.radians(1)
        assert abs(b1.x - b0.x) < 0.01 and angle_diff(b1.theta, b0.theta) < -math.radians(15)
        a.estop()
        a.sleep(0.3)
        assert b.latest_sip().rotvel < -math.radians(20), "ESTOP of one robot stopped the other"
        assert not b.latest_sip().estop
    finally:
        a.close()
        b.close()


def test_reconnect_after_abrupt_disconnect(server):
    (i,) = _take(server)
    c = open_client(server, i)
    c.vel(300)
    c.wait_sip(lambda s: s.left > 0.1, 2.0)
    c.abort()                                         # RST while the robot moves
    # half a packet, then RST; a handshake cut short; a silent FIN
    half = server.client(i)
    half.send_raw(A.frame(A.VEL, A.int_arg(500))[:4])
    half.abort()
    cut = server.client(i)
    cut.send(A.SYNC0)
    cut.read_packet(2.0)
    cut.abort()
    quiet = server.client(i)
    quiet.disconnect()
    for _ in range(3):
        c = open_client(server, i)
        s = c.latest_sip()
        c.abort()
    t_open = server.now()
    c = open_client(server, i)
    try:
        # no command after this OPEN: the watchdog stops the robot (2 s + 0.4 s braking)
        s = c.wait_sip(lambda s: s.id == A.SIP_STOPPED, 4.0)
        assert s.t - t_open < 3.2
        assert c.sips_for(0.5)
        c.vel(150)
        c.wait_sip(lambda s: s.left > 0.1, 2.0)
        c.stop()
    finally:
        c.close()


def test_closed_by_client_while_server_writes(server):
    """A client that stops reading (full socket buffers) and then vanishes does not hurt."""
    (i,) = _take(server)
    raw = socket.create_connection((server.host, server.ports[i]), timeout=5)
    raw.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    for sync in (A.SYNC0, A.SYNC1, A.SYNC2):
        raw.sendall(A.frame(sync))
    raw.sendall(A.frame(A.OPEN, A.int_arg(1)))
    for _ in range(20):                          # CONFIG packets it never reads
        raw.sendall(A.frame(A.CONFIG))
    server.sleep(1.0)
    raw.close()
    c = open_client(server, i)
    try:
        assert len(c.sips_for(1.0)) >= 8
    finally:
        c.close()


# -- the run log ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def logged_run(tmp_path_factory):
    """One run with a log: 2.3 s of VEL 300, then STOP; the CSV rows, the SIPs received
    and the threads the log's blocks were written in."""
    path = tmp_path_factory.mktemp("emulator-log") / "run.csv"
    emu = SimulatedEmulator(robots=1, log_path=path)
    logger, writers = emu.emulator.logger, []
    write = logger._write

    def recorded(blocks):
        writers.append(threading.current_thread())
        return write(blocks)
    logger._write = recorded
    try:
        c = emu.client(0)
        c.connect_robot()
        sips = [c.next_sip(3.0)]
        sips += keep_sending(c, lambda: c.vel(300), 2.3)
        c.stop()
        sips += c.sips_for(1.0)
        c.close()
        emu.sleep(1.0)
    finally:
        emu.stop()
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return {"rows": rows, "sips": sips, "writers": writers, "loop": emu.clock.thread}


def _mass() -> float:
    import appell
    spec = appell.load_robot("amigobot")
    p = {k: float(v.value) for k, v in spec.parameters.items()}
    return p["m3"] + 2 * p["m1"]


def _float_rows(rows):
    return [{k: float(v) for k, v in r.items()} for r in rows]


def _columns(rows, prefix):
    return [k for k in rows[0] if k.startswith(prefix) and k.endswith("_N")]


def test_log_columns(logged_run):
    rows = logged_run["rows"]
    assert len(rows) > 300
    cols = list(rows[0])
    for name in ("t", "robot", "cmd_right_m_s", "cmd_left_m_s", "right_m_s", "left_m_s",
                 "M1", "M2", "x_m", "y_m", "beta_rad", "odometry_x_m", "odometry_y_m",
                 "odometry_theta_rad", "emulator_overruns", "emulator_dropped_s"):
        assert name in cols, (name, cols)
    assert len(_columns(rows, "T_")) == 2 and len(_columns(rows, "T0_")) == 2, cols
    assert _columns(rows, "N_"), cols
    assert {r["robot"] for r in rows} == {"0"}
    values = _float_rows(rows)
    assert all(math.isfinite(v) for r in values for v in r.values())
    # the log's wheel speeds follow the commanded ones; the pose is where the SIPs said
    assert max(r["right_m_s"] for r in values) == pytest.approx(0.3, abs=0.01)
    assert values[-1]["odometry_x_m"] == pytest.approx(logged_run["sips"][-1].x, abs=0.005)


def test_log_friction_forces(logged_run):
    rows = logged_run["rows"]
    values = _float_rows(rows)
    mass = _mass()
    longitudinal, lateral = _columns(rows, "T_"), _columns(rows, "T0_")
    normal = _columns(rows, "N_")
    for r in values:
        assert sum(r[k] for k in normal) == pytest.approx(mass * 9.81, rel=0.05)
    # on the ramp (commanded 0.08..0.25 m/s, 0.3 m/s^2): each driven wheel pushes ~ m a / 2
    ramp = [r for r in values if 0.08 < r["cmd_right_m_s"] < 0.25
            and abs(r["cmd_right_m_s"] - r["cmd_left_m_s"]) < 1e-9
            and r["t"] < 2.0]
    ramp = [r for r in ramp if r["t"] < ramp[0]["t"] + 1.0]
    assert len(ramp) > 25
    for k in longitudinal:
        mean = sum(r[k] for r in ramp) / len(ramp)
        assert mean == pytest.approx(mass * ACCEL / 2, rel=0.3), (k, mean)
    for k in lateral:
        assert max(abs(r[k]) for r in ramp) < 0.05
    # cruising: about nothing; braking (STOP, 0.75 m/s^2): about -m d / 2
    cruise = [r for r in values if abs(r["cmd_right_m_s"] - 0.3) < 1e-9
              and abs(r["right_m_s"] - 0.3) < 0.003]
    assert len(cruise) > 10
    for k in longitudinal:
        assert abs(sum(r[k] for r in cruise) / len(cruise)) < 0.1
    braking = [r for r in values if 0.05 < r["cmd_right_m_s"] < 0.25
               and r["t"] > ramp[-1]["t"] + 0.5]
    assert len(braking) > 10
    for k in longitudinal:
        mean = sum(r[k] for r in braking) / len(braking)
        assert mean == pytest.approx(-mass * DECEL / 2, rel=0.3), (k, mean)


def test_log_normal_forces_stay_positive(logged_run):
    """Every support keeps a positive load, also while braking at the default 0.75 m/s^2:
    a negative one means the rigid model has the robot tipping (the castor would lift)."""
    rows = logged_run["rows"]
    bad = [(r["t"], k, r[k]) for r in rows for k in _columns(rows, "N_") if float(r[k]) <= 0]
    assert not bad, f"{len(bad)} rows with a non-positive normal force, e.g. {bad[:3]}"


def test_logging_does_not_stall_the_server(logged_run):
    """--log must not hold up the event loop: the log's blocks (the friction recovery,
    the CSV writing) are written in a thread of their own, never in the loop's, and the
    run has no hole in its 10 ms rows, no late SIP and no overrun.

    On the simulated clock work costs no time, so a block written in the loop would not
    make a SIP late here: what the test checks is where the work runs (the wall-clock
    cost of logging is ``benchmarks/emulator_timing.py --log``'s)."""
    writers = logged_run["writers"]
    assert len(writers) >= 4, writers              # a block a second, and the last one
    assert logged_run["loop"] not in writers, "the run log was written in the event loop"
    t = [float(r["t"]) for r in logged_run["rows"]]
    holes = [(round(a, 3), round(b - a, 3)) for a, b in itertools.pairwise(t)
             if abs(b - a - 0.01) > 1e-6]
    gaps = [d for d in A.intervals([s.t for s in logged_run["sips"]]) if abs(d - 0.1) > EXACT]
    assert not holes and not gaps, f"log holes (t, length): {holes}; SIP gaps: {gaps}"
    assert {(r["emulator_overruns"], r["emulator_dropped_s"])
            for r in logged_run["rows"]} == {("0", "0")}


# -- the live view ------------------------------------------------------------------------------
def test_the_live_view_serves_the_page_the_world_and_the_state():
    """--view: the page (no internet needed: nothing from another host), the map in
    world.json, and WebSocket frames whose true pose follows SIM_SET_POSE, with the sonar's
    ranges and the wheels' friction-cone use."""
    import asyncio
    import json
    import re

    import aiohttp
    emu = A.EmulatorProcess(extra=["--map", "office", "--view", "--view-port", "0"])
    try:
        line = emu.lines.get(timeout=120)
        url = re.search(r"live view on (http://127\.0\.0\.1:\d+/)", line).group(1)

        async def look():
            async with aiohttp.ClientSession() as s:
                async with s.get(url) as r:
                    page = await r.text()
                async with s.get(url + "world.json") as r:
                    world = await r.json()
                frames = []
                async with s.ws_connect(url + "ws") as ws:
                    hello = json.loads((await ws.receive(timeout=60)).data)
                    assert set(hello) >= {"trails", "trail_points"}    # then the frames
                    with emu.client(0) as c:
                        c.connect_robot()
                        c.sim_set_pose(2000, 500, 90)
                        for _ in range(600):          # the friction use takes seconds
                            frames.append(json.loads((await ws.receive(timeout=60)).data))
                            if len(frames) > 10 and frames[-1]["robots"][0].get(
                                    "friction_use"):
                                break
            return page, world, frames

        page, world, frames = asyncio.run(look())
        assert "<canvas" in page and "appellView" in page
        assert not re.search(r"(src|href)=\"(https?:)?//", page)      # no CDN
        assert world["lines"][0] == [-1.0, -1.0, 11.0, -1.0] and len(world["outline"]) == 8
        last = frames[-1]["robots"][0]
        assert last["pose"][:2] == [2.0, 0.5] and abs(last["pose"][2] - math.pi / 2) < 1e-3
        assert any(r is not None for r in last["sonar"])
        assert [u for u in last["friction_use"] if u is not None]
        assert frames[-1]["t"] > frames[0]["t"]
        # how the physics keeps up: in step on a machine this idle, and said
        timing = frames[-1]["timing"]
        assert set(timing) == {"realtime_factor", "overruns", "dropped_s"}
        assert timing["realtime_factor"] > 0 and timing["overruns"] >= 0
    finally:
        emu.stop()
