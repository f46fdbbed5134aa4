"""A good client's SIPs while other inputs try to starve the emulator (issue 22, part B).

Each attack gave a good client no SIPs, or a small fraction of them, before the emulator
bounded the work it lets an input cause.  Each test runs the emulator as the CLI, mounts
the attack, and asserts that a good client gets at least half the SIPs its time is due
(a bound no loaded machine breaks where the attack gives none), or, where the load is
more than the loop can carry, that the emulator refuses it at start-up with the reason.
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

WINDOW = 4.0                 # s of SIPs counted
HALF = int(WINDOW / 0.1) // 2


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


def test_many_laser_clients_with_their_own_1000_reading_scans():
    emu = A.EmulatorProcess(robot="pioneer3dx", extra=["--map", "office"])
    stop = threading.Event()
    attackers = []
    try:
        for k in range(22):
            s = _open(emu)
            # -180..180 degrees every 0.36 + k/100 degrees: up to 1000 readings, each its own
            for cid, value in ((36, -180), (37, 180), (38, 36 + k), (35, 2)):
                s.sendall(A.frame(cid, A.int_arg(value)))
            attackers.append(s)
        reader = threading.Thread(target=_drain, args=(attackers, stop), daemon=True)
        reader.start()
        time.sleep(0.5)
        got = _good_sips(emu.client(0))
        assert got >= HALF, f"{got} SIPs in {WINDOW} s beside 22 laser clients"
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


def test_the_most_robots_with_a_viewer_are_carried_or_refused_at_start():
    args = [sys.executable, "-m", "appell.cli", "emulate", "--robots", "100", "--port", "0",
            "--view", "--view-port", "0", "--quiet"]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        if not line:                                   # refused: say why, in one line
            err = proc.stderr.read()
            assert proc.wait(30) == 2
            assert re.fullmatch(r"appell: error: 100 amigobot robots take [\d.]+ ms of CPU "
                                r"per 1 ms physics step .* at most about \d+ run in real "
                                r"time here \(--robots\)\n", err), err
            return
        m = re.search(r"listening on 127\.0\.0\.1:(\d+)", line)
        view = re.search(r"live view on (http://127\.0\.0\.1:\d+/)", proc.stdout.readline())
        stop = threading.Event()

        def watch():
            import aiohttp

            async def run():
                async with aiohttp.ClientSession() as s:
                    async with s.ws_connect(view.group(1) + "ws") as ws:
                        while not stop.is_set():
                            try:
                                await ws.receive(timeout=0.5)
                            except asyncio.TimeoutError:
                                pass
            asyncio.run(run())
        threading.Thread(target=watch, daemon=True).start()
        time.sleep(1.0)
        got = _good_sips(A.AriaClient("127.0.0.1", int(m.group(1))))
        stop.set()
        assert got >= HALF, f"{got} SIPs in {WINDOW} s with 100 robots and a viewer"
    finally:
        if proc.poll() is None:
            proc.terminate()
            proc.wait(30)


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


def test_a_map_of_one_point_twenty_thousand_times():
    """The issue's 120 KB map: 20 000 copies of the point (200, 0) mm, next to the robot."""
    import tempfile
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "d.map"
        path.write_text("2D-Map\nDATA\n" + "200 0\n" * 20_000)
        emu = A.EmulatorProcess(extra=["--map", str(path)])
        try:
            got = _good_sips(emu.client(0))
            assert got >= HALF, f"{got} SIPs in {WINDOW} s in a map of one repeated point"
        finally:
            emu.stop()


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
