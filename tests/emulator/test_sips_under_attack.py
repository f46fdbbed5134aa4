"""A good client's SIPs while other inputs try to starve the emulator (issue 22, part B).

Each attack gave a good client no SIPs, or a small fraction of them, before the emulator
bounded the work it lets an input cause.  Each test mounts the attack and asserts that a
good client gets the SIPs its time is due, or, where the load is more than the loop can
carry, that the emulator refuses it at start-up with the reason.

The emulator runs on the simulated clock (``simulated.SimulatedEmulator``), the work an
attack causes charged at a price: a ray-obstacle test of a laser scan at TEST (twice the
30 ns it takes on the 2-core VM of BENCHMARKS.md), a physics step at what it cost in CPU
time (``"step": "cpu"``: the thread's own time, which a busy machine barely changes).
A loop that let the attack's work run unbounded before the SIP clock's turn makes the
SIPs late in the clock's time on any machine, so the bounds are tight (every SIP but
one or two, no gap over 150 ms) where they had to be loose on the wall clock (half
the SIPs).  Two tests stay on the wall clock with the half: the world.json flood, whose
cost is the transports' writes that the simulated clock does not price, and SIGTERM
during a million-wall scan, a property of the process.
"""
from __future__ import annotations

import asyncio
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
import aria_client as A  # noqa: E402
from simulated import SimulatedEmulator  # noqa: E402

WINDOW = 4.0                 # s of SIPs counted
HALF = int(WINDOW / 0.1) // 2
DUE = int(WINDOW / 0.1) - 2  # on the simulated clock: all but the window's edges
MAX_GAP = 0.15               # s between two SIPs on the simulated clock
TEST = 60e-9                 # s of the clock a ray-obstacle test costs
#: laser clients of one robot: their scans, about 1.8 million ray-obstacle tests a
#: period in the office, would take 110 ms of every 100 at TEST, well past the budget of
#: TESTS_PER_PERIOD (with the budget and the slicing lifted, the clock never got the
#: good client to its first SIP: the loop spent all its time on scans)
LASER_CLIENTS = 100


def _good_sips_on_time(emu) -> None:
    """A fresh good client of ``emu`` (on the simulated clock) gets its SIPs on time."""
    with emu.client(0) as c:
        c.connect_robot()
        c.next_sip(timeout=10)
        sips = c.sips_for(WINDOW)
    gaps = A.intervals([s.t for s in sips])
    assert len(sips) >= DUE and max(gaps) < MAX_GAP, (len(sips), max(gaps))


def _good_sips(client: A.AriaClient) -> int:
    """The SIPs a fresh, well-behaved client gets in WINDOW seconds."""
    with client as c:
        c.connect_robot()
        c.next_sip(timeout=10)
        return len(c.sips_for(WINDOW))


def _open(emu, robot=0) -> socket.socket:
    s = socket.create_connection((emu.host, emu.ports[robot]), timeout=10)
    s.sendall(b"".join(A.frame(k) for k in (A.SYNC0, A.SYNC1, A.SYNC2)))
    time.sleep(0.05)
    s.sendall(A.frame(A.OPEN))
    return s


def _drain(sockets, stop):
    """Read (and drop) what the attackers are sent, so that the server keeps sending."""
    for s in sockets:
        s.setblocking(False)
    while not stop.is_set():
        for s in sockets:
            try:
                s.recv(1 << 16)
            except (BlockingIOError, OSError):
                pass
        time.sleep(0.005)


@pytest.mark.slow
def test_many_laser_clients_with_their_own_1000_reading_scans():
    emu = SimulatedEmulator("pioneer3dx", world_map="office",
                            costs={"test": TEST, "step": "cpu"})
    stop = threading.Event()
    attackers = []
    try:
        for k in range(LASER_CLIENTS):
            s = _open(emu)
            # about -180..180 degrees every 0.36 to 0.45 degrees: 800 to 1000 readings,
            # each client its own scan (no two share start, end and increment)
            for cid, value in ((36, -180), (37, 180 - k % 10), (38, 36 + k // 10), (35, 2)):
                s.sendall(A.frame(cid, A.int_arg(value)))
            attackers.append(s)
        reader = threading.Thread(target=_drain, args=(attackers, stop), daemon=True)
        reader.start()
        emu.sleep(0.5)
        scans = emu.emulator.latest_scans
        _good_sips_on_time(emu)
        # and the attackers' scans were cast (the budget delays them, it does not drop
        # them): each has 631 to 1000 readings
        assert 0 in scans and len(scans[0]["ranges"]) >= 631, scans.keys()
    finally:
        stop.set()
        for s in attackers:
            s.close()
        emu.stop()


def test_world_json_requested_again_and_again_on_a_big_map(tmp_path):
    # the map: 10^5 objects (9 MB of world.json) and walls 2 m apart over 1 km^2
    big = tmp_path / "big.map"
    with big.open("w") as f:
        f.write("2D-Map\n")
        f.write('Cairn: RobotHome 1000 1000 0 "" ICON "Home"\n')
        for k in range(99_999):
            f.write(f'Cairn: Goal {k % 300 * 3000} {k // 300 * 3000} 0 "" ICON "g{k}"\n')
        f.write("LINES\n")
        for k in range(20_000):
            f.write(f"{k % 500 * 2000} {k // 500 * 2000} {k % 500 * 2000 + 1500} "
                    f"{k // 500 * 2000}\n")
    emu = A.EmulatorProcess(extra=["--map", str(big), "--view", "--view-port", "0"],
                            quiet=False, startup_timeout=180)
    line = emu.lines.get(timeout=60)
    url = re.search(r"live view on (http://127\.0\.0\.1:\d+/)", line).group(1)
    stop = threading.Event()
    fetched = []

    def flood():
        import aiohttp

        async def run():
            async with aiohttp.ClientSession() as s:
                while not stop.is_set():
                    async def one():
                        async with s.get(url + "world.json") as r:
                            fetched.append(len(await r.read()))
                    await asyncio.gather(*(one() for _ in range(8)), return_exceptions=True)
        asyncio.run(run())
    thread = threading.Thread(target=flood, daemon=True)
    try:
        thread.start()
        time.sleep(0.5)
        got = _good_sips(emu.client(0))
        assert got >= HALF, f"{got} SIPs in {WINDOW} s while world.json was fetched"
        assert len(fetched) >= 8 and len(set(fetched)) == 1      # the same world each time
    finally:
        stop.set()
        thread.join(20)
        emu.stop()


@pytest.mark.slow
def test_the_most_robots_the_start_up_check_lets_in_are_carried():
    """100 robots whose physics step costs the most the start-up check accepts
    (PHYSICS_SHARE of the 1 ms step), every sensor firing as for a viewer: the good
    client's SIPs come on time."""
    from appell.emulator.server import PHYSICS_SHARE
    from appell.emulator.world import PHYSICS_DT
    emu = SimulatedEmulator(robots=100, costs={"step": PHYSICS_SHARE * PHYSICS_DT})
    try:
        emu.emulator.watched = True
        _good_sips_on_time(emu)
        assert emu.emulator.overruns == 0
    finally:
        emu.stop()


def test_more_robots_than_the_loop_can_carry_are_refused_at_start():
    """The start-up check's refusal: one line, exit status 2 (the cost measured is forced
    above the budget: the check is tested, not the machine)."""
    args = [sys.executable, "-c",
            "import sys; import appell.emulator.server as S; "
            "S.physics_cost = lambda world, steps=40: 1e-3; "
            "from appell.cli import main; sys.exit(main(sys.argv[1:]))",
            "emulate", "--robots", "100", "--port", "0", "--quiet"]
    done = subprocess.run(args, capture_output=True, text=True, timeout=600)
    assert done.returncode == 2, done.stderr[-2000:]
    assert re.fullmatch(r"appell: error: 100 amigobot robots take 1\.00 ms of CPU "
                        r"per 1 ms physics step .* at most about \d+ run in real "
                        r"time here \(--robots\)\n", done.stderr), done.stderr
    assert done.stdout == ""


@pytest.mark.parametrize("cycle", ["1e-300"])
def test_a_sonar_cycle_beyond_the_physical_is_refused_before_it_starves_anyone(tmp_path,
                                                                               cycle):
    from importlib import resources
    text = (resources.files("appell.robots") / "data" / "amigobot.toml").read_text()
    robot = tmp_path / "fast_sonar.toml"
    robot.write_text(text.replace("cycle = 0.04 ", f"cycle = {cycle} "))
    done = subprocess.run([sys.executable, "-m", "appell.cli", "emulate", str(robot),
                           "--port", "0", "--duration", "2"], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 2
    assert "emulator.sonar.cycle" in done.stderr and "outside" in done.stderr
    assert "Traceback" not in done.stderr


def test_a_map_of_one_point_twenty_thousand_times(tmp_path):
    """The issue's 120 KB map: 20 000 copies of the point (200, 0) mm, next to the robot."""
    path = tmp_path / "d.map"
    path.write_text("2D-Map\nDATA\n" + "200 0\n" * 20_000)
    emu = SimulatedEmulator(world_map=path, costs={"step": "cpu"})
    try:
        _good_sips_on_time(emu)
        assert emu.emulator.overruns == 0
    finally:
        emu.stop()


@pytest.mark.slow
def test_a_laser_in_a_map_of_a_million_walls(tmp_path):
    """The issue's Pioneer with a 10^6-wall map (walls 2 m apart over 2 km x 2 km) and a
    client asking a 1000-reading scan: the good client's SIPs, and the scans still come."""
    big = tmp_path / "million.map"
    with big.open("w") as f:
        f.write("2D-Map\n")
        f.write('Cairn: RobotHome 1000 1000 0 "" ICON "Home"\n')
        f.write("LINES\n")
        for row in range(1000):
            y = row * 2000
            f.write("".join(f"{k * 2000} {y} {k * 2000 + 1500} {y}\n" for k in range(1000)))
    emu = A.EmulatorProcess(robot="pioneer3dx", extra=["--map", str(big)], startup_timeout=180)
    stop = threading.Event()
    try:
        laser = _open(emu)
        for cid, value in ((36, -180), (37, 180), (38, 36), (35, 2)):
            laser.sendall(A.frame(cid, A.int_arg(value)))
        parser, scans = A.FrameParser(), []

        def read():
            laser.settimeout(0.5)
            while not stop.is_set():
                try:
                    data = laser.recv(1 << 16)
                except OSError:
                    continue
                scans.extend(p for p in parser.feed(data) if p.id == 0x61)
        threading.Thread(target=read, daemon=True).start()
        got = _good_sips(emu.client(0))
        assert got >= HALF, f"{got} SIPs in {WINDOW} s beside a laser in a 10^6-wall map"
        assert scans, "no laser packets came"
        emu.proc.send_signal(signal.SIGTERM)           # and it stops when told, at once
        assert emu.wait(60) == 0
    finally:
        stop.set()
        emu.stop()
