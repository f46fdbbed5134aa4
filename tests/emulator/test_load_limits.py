"""What the emulator's loop refuses to carry, and how it shares what it carries.

Start-up refuses a world whose physics step takes more CPU than the real-time loop can
give it (saying how many robots would fit); the laser scans of a SIP period are held to a
budget of readings, the clients past it served first in the next period, so that no
client's SIPs wait for the others' scans.  In process, with recording writers; the cost
of a step is passed in, never timed here.
"""
from __future__ import annotations

import asyncio
import math

import pytest

from appell.emulator import server as S
from appell.emulator.laser import ScanSettings


def test_capacity_is_refused_with_how_many_robots_fit():
    budget = S.PHYSICS_SHARE * S.PHYSICS_DT
    assert S.capacity_error(0.9 * budget, 100, "amigobot") is None
    why = S.capacity_error(4 * budget, 100, "amigobot")
    assert why.startswith("100 amigobot robots take") and "at most about 25 run" in why
    assert "--robots" in why
    alone = S.capacity_error(3 * budget, 1, "amigobot")
    assert "one alone cannot run in real time" in alone


class Writer:
    """An asyncio StreamWriter stand-in that keeps what is written to it."""

    def __init__(self):
        self.chunks = []
        self.transport = self

    def get_write_buffer_size(self):
        return 0

    def is_closing(self):
        return False

    def write(self, data):
        self.chunks.append(bytes(data))


@pytest.fixture(scope="module")
def pioneer():
    return S.Emulator("pioneer3dx", 1)


def _laser_clients(emu, count, readings):
    """``count`` open connections with their laser on, each asking a scan of its own."""
    conns = []
    for k in range(count):
        c = S.Connection(0, Writer(), f"client {k}", stage=4)
        span = math.radians(180 - k * 0.1)          # distinct settings: no sharing
        c.laser = ScanSettings(on=True, start=-span / 2, end=span / 2,
                               increment=span / (readings - 1))
        assert len(c.laser.angles()) == readings
        conns.append(c)
    emu.connections[:] = conns
    return conns


def test_the_scans_of_a_period_are_held_to_the_budget_and_served_in_turn(pioneer,
                                                                         monkeypatch):
    emu = pioneer
    conns = _laser_clients(emu, 22, 1000)
    # no map: a 1000-reading scan is 1000 tests (each ray against "nothing hit")
    monkeypatch.setattr(S, "TESTS_PER_PERIOD", 8 * 1000)
    per_period = 8
    served = []
    clock = iter(range(1, 100))
    emu.now = lambda: float(next(clock))             # each period one "second" later
    for _ in range(6):
        before = [len(c.writer.chunks) for c in conns]
        asyncio.run(emu._scans())
        served.append({k for k, c in enumerate(conns) if len(c.writer.chunks) > before[k]})
    assert all(len(s) == per_period for s in served)
    # in turn: every client served within ceil(22 / per_period) periods
    rounds = -(-len(conns) // per_period)
    assert set().union(*served[:rounds]) == set(range(len(conns)))
    emu.connections.clear()
    del emu.now


def test_clients_with_the_same_settings_share_one_scan(pioneer):
    emu = pioneer
    conns = _laser_clients(emu, 1, 1000)
    same = [S.Connection(0, Writer(), f"twin {k}", stage=4, laser=conns[0].laser)
            for k in range(20)]
    emu.connections[:] = conns + same
    asyncio.run(emu._scans())
    assert all(c.writer.chunks for c in conns + same)      # all served: one scan cast
    assert len({b"".join(c.writer.chunks) for c in conns + same}) == 1
    emu.connections.clear()


def test_a_refused_world_starts_nothing(tmp_path, monkeypatch):
    monkeypatch.setattr(S, "physics_cost", lambda world, steps=40: 1.0)
    emu = S.Emulator("amigobot", 2, port=0, log_path=tmp_path / "run.csv")
    with pytest.raises(S.AppellError, match="2 amigobot robots take 1000.00 ms"):
        asyncio.run(emu.start())
    assert emu.servers == [] and list(tmp_path.iterdir()) == []


def test_a_scan_cast_in_slices_reads_what_one_cast_reads(monkeypatch):
    """The sliced cast (the loop let in between slices) against the whole map at once."""
    import dataclasses

    import numpy as np

    from appell.emulator.laser import nearest_hits
    from appell.emulator.maps import parse_map
    rng = np.random.default_rng(3)
    rows = "\n".join(" ".join(str(int(v)) for v in rng.uniform(-8000, 8000, 4))
                     for _ in range(3000))
    dots = "\n".join(" ".join(str(int(v)) for v in rng.uniform(-8000, 8000, 2))
                     for _ in range(500))
    world_map = parse_map(f"2D-Map\nLINES\n{rows}\nDATA\n{dots}\n", "random.map")
    emu = S.Emulator("pioneer3dx", 1, world_map=world_map)
    laser = emu.world.robots[0].laser
    laser.spec = dataclasses.replace(laser.spec, noise=0.0)
    settings = laser.settings()
    monkeypatch.setattr(S, "SLICE_TESTS", 181 * 50)          # 50 walls a slice
    yields = []
    real_sleep = asyncio.sleep

    async def counting_sleep(delay):
        yields.append(delay)
        await real_sleep(delay)
    monkeypatch.setattr(S.asyncio, "sleep", counting_sleep)
    job = emu._scan_job(0, settings)
    asyncio.run(emu._scan(job))
    origin, rays = laser.rays(emu.world.true_pose(0), settings.angles())
    whole = laser.readings(nearest_hits(origin, rays, world_map.lines, world_map.points,
                                        emu.world.point_radius))
    assert emu.latest_scans[0]["ranges"] == np.round(whole, 3).tolist()
    assert len(job.walls) > 100 and len(yields) >= len(job.walls) // 50
    assert min(whole) < laser.spec.max_range             # it does see something
