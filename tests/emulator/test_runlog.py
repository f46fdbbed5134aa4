"""The run log in-process: its rate (``every``), its number format and its size."""
from __future__ import annotations

import csv
import math

import pytest

from appell.emulator.runlog import EVERY, RunLog, number
from appell.emulator.world import World


def short(text: str) -> bool:
    """Written as %.6g writes it (or the 0 of a tiny magnitude): no subnormal, no repr."""
    return number(float(text)) == text and len(text) <= 12


@pytest.fixture(scope="module")
def world_factory():
    first = World("amigobot", 1)            # derive and compile once

    def make(count):
        return World("amigobot", count, model=first.model, compiled=first.compiled)
    return make


def _run(world, path, every, ticks, drive=True):
    log = RunLog(path, world, every=every)
    if drive:
        world.robots[0].firmware.set_velocity(0.3)      # robot 0 moves, the others idle
    for _ in range(ticks):
        for robot in world.robots:
            robot.firmware.touch(world.time)             # no watchdog stop in the test
        world.step()
        log.tick()
    log.close()
    with open(path, newline="") as f:
        return list(csv.reader(f))


def test_number_format():
    assert number(-9.4e-323) == "0"            # an idle wheel's subnormal speed
    assert number(0.0) == number(-0.0) == number(3e-10) == "0"
    assert number(0.123456789) == "0.123457"
    assert number(-12345678.9) == "-1.23457e+07"
    assert number(2.5e-7) == "2.5e-07"
    assert number(1) == "1"


@pytest.mark.parametrize("every", [EVERY, 50])
def test_rows_every_n_ms_short_numbers(world_factory, tmp_path, every):
    world = world_factory(3)
    ticks = 2000                                # 2 s of physics: two blocks
    rows = _run(world, tmp_path / "run.csv", every, ticks)
    header, body = rows[0], rows[1:]
    assert len(body) == 3 * ticks // every
    for robot in "012":
        t = [float(r[0]) for r in body if r[1] == robot]
        assert len(t) == ticks // every
        assert t[0] == pytest.approx(every / 1000)
        assert all(abs(b - a - every / 1000) < 1e-9 for a, b in zip(t, t[1:]))
    long = [v for r in body for v in r[2:] if not short(v)]
    assert not long, long[:10]
    idle = [dict(zip(header, r)) for r in body if r[1] == "2"]
    assert {r["right_m_s"] for r in idle} == {"0"} and {r["left_m_s"] for r in idle} == {"0"}
    moving = [dict(zip(header, r)) for r in body if r[1] == "0"]
    assert float(moving[-1]["right_m_s"]) == pytest.approx(0.3, abs=0.01)
    assert all(math.isfinite(float(v)) for r in body for v in r)


def test_size_per_robot_hour_as_documented(world_factory, tmp_path):
    """The module docstring: 25-65 MB per robot-hour at 10 ms (one robot idle, one moving)."""
    world = world_factory(2)
    path = tmp_path / "run.csv"
    rows = _run(world, path, EVERY, 1000)
    header_bytes = len(",".join(rows[0])) + 2
    per_row = (path.stat().st_size - header_bytes) / (len(rows) - 1)
    per_hour_mb = per_row * 3600 * 1000 / EVERY / 1e6
    assert 25 < per_hour_mb < 65, (per_row, per_hour_mb)


@pytest.mark.parametrize("every", [0, -10, 2.5, True, "10"])
def test_every_must_be_a_positive_whole_number_of_ms(world_factory, tmp_path, every):
    with pytest.raises((ValueError, TypeError)):
        RunLog(tmp_path / "run.csv", world_factory(1), every=every)
    assert not list(tmp_path.iterdir()), "a refused log left a file behind"


def test_emulator_and_serve_pass_log_every(tmp_path):
    import asyncio
    import inspect

    from appell.emulator.server import Emulator, serve
    assert inspect.signature(serve).parameters["log_every"].default == EVERY
    emu = Emulator("amigobot", 1, log_path=tmp_path / "run.csv", log_every=100)
    try:
        assert emu.logger.every == 100 and emu.logger.block == 10
    finally:
        asyncio.run(emu.stop())
    assert (tmp_path / "run.csv").exists()
