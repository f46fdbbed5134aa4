"""The emulator says when its physics falls behind the clock, and its SIPs stay honest.

On the simulated clock (``simulated.SimulatedEmulator``) a physics step is made to cost
2 ms of the clock, twice its 1 ms of physics: the world cannot keep up, deterministically.
The emulator must drop the lag (not run ever later), count each drop and the seconds
dropped, warn on stderr (at most a line every WARN_EVERY s, the rest when it stops), put
the figures in the run log and the live view's frames, and keep what the SIPs carry
(odometry, uC time) the physics actually simulated.
"""
from __future__ import annotations

import csv
import itertools
import logging
import re
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from simulated import SimulatedEmulator  # noqa: E402

from appell.emulator import server as S  # noqa: E402
from appell.emulator.view import frame  # noqa: E402

STEP_COST = 0.002               # s of the clock per 1 ms physics step: half real time
RUN = 25.0                      # s of the clock the robot drives
WARNING = re.compile(r"warning: fell behind real time by (\d+\.\d\d) s \((\d+) overruns?\); "
                     r"physics time dropped")


@pytest.fixture(scope="module")
def behind(tmp_path_factory):
    """A robot told VEL 300 for RUN s of the clock on a world at half real time: the
    SIPs, the warnings, the log's rows and the emulator's figures."""
    path = tmp_path_factory.mktemp("behind") / "run.csv"
    records = []
    handler = logging.Handler(logging.WARNING)
    handler.emit = records.append
    S.log.addHandler(handler)
    try:
        emu = SimulatedEmulator(robots=1, costs={"step": STEP_COST}, log_path=path)
        try:
            c = emu.client(0)
            c.connect_robot()
            first = c.next_sip(3.0)
            sips = [first]
            end = c.now() + RUN
            while c.now() < end:
                c.vel(300)                              # within the watchdog's 2 s
                sips += c.sips_for(0.5)
            during = [r.getMessage() for r in records]
            figures = emu.emulator.timing()
            shown = frame(emu.emulator, None)["timing"]
            world_time, dropped = emu.emulator.world.time, emu.emulator.dropped
            c.close()
        finally:
            emu.stop()
    finally:
        S.log.removeHandler(handler)
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return {"sips": sips, "during": during, "all": [r.getMessage() for r in records],
            "figures": figures, "shown": shown, "rows": rows, "world_time": world_time,
            "dropped": dropped, "overruns": figures["overruns"]}


def test_it_counts_the_overruns_and_the_time_dropped(behind):
    f = behind["figures"]
    assert f["overruns"] >= 10, f
    # at 2 ms a step, about half the clock's time is simulated, the rest dropped
    assert 0.4 < f["realtime_factor"] < 0.6, f
    assert behind["dropped"] > 0.4 * RUN, behind["dropped"]
    assert behind["shown"] == f                     # the live view's frames carry them


def test_it_warns_on_stderr_at_most_every_few_seconds(behind):
    during = behind["during"]
    assert during and all(WARNING.fullmatch(m) for m in during), during
    # one at the first drop, then at most one every WARN_EVERY s
    assert len(during) <= RUN / S.WARN_EVERY + 2, during
    # every overrun said once, with the time it dropped, the last when it stopped
    said = [WARNING.fullmatch(m) for m in behind["all"]]
    assert sum(int(m.group(2)) for m in said) == behind["overruns"]
    assert sum(float(m.group(1)) for m in said) == pytest.approx(behind["dropped"], abs=0.02)


def test_the_sips_carry_the_physics_simulated(behind):
    """The uC time of the SIPs runs at the physics' pace (half the clock's), and the
    odometry is what the physics simulated: VEL 300 for 25 s at half real time covers
    about 0.3 m/s x the physics time, not x the clock's."""
    sips = behind["sips"]
    clock = sips[-1].t - sips[0].t
    physics = (sips[-1].tail["uc_time"] - sips[0].tail["uc_time"]) / 1e6
    assert 0.4 * clock < physics < 0.6 * clock, (clock, physics)
    # the uC time never runs backwards nor ahead of the clock
    ticks = [s.tail["uc_time"] for s in sips]
    assert all(b >= a for a, b in itertools.pairwise(ticks))
    assert all(s.tail["uc_time"] / 1e6 <= s.t + 1e-6 for s in sips)
    # 1 s of ramp at 0.3 m/s^2 (0.15 m), then 0.3 m/s
    expected = 0.3 * (physics - 1.0) + 0.15
    assert sips[-1].x == pytest.approx(expected, abs=0.05), (sips[-1].x, expected)


def test_the_run_log_says_where_it_fell_behind(behind):
    rows = behind["rows"]
    t = [float(r["t"]) for r in rows]
    # t is the physics time: rows 10 ms apart, across every drop
    assert all(abs(b - a - 0.01) < 1e-6 for a, b in itertools.pairwise(t))
    overruns = [int(r["emulator_overruns"]) for r in rows]
    dropped = [float(r["emulator_dropped_s"]) for r in rows]
    assert overruns[0] == 0 and all(b >= a for a, b in itertools.pairwise(overruns))
    assert all(b >= a for a, b in itertools.pairwise(dropped))
    assert overruns[-1] >= behind["overruns"] - 1
    assert dropped[-1] == pytest.approx(behind["dropped"], abs=0.15)


def test_in_step_it_says_nothing():
    """The same drive with steps that cost nothing: no overrun, no warning, factor 1."""
    records = []
    handler = logging.Handler(logging.WARNING)
    handler.emit = records.append
    S.log.addHandler(handler)
    try:
        emu = SimulatedEmulator(robots=1)
        try:
            with emu.client(0) as c:
                c.connect_robot()
                c.vel(300)
                c.sips_for(1.5)
            figures = emu.emulator.timing()
        finally:
            emu.stop()
    finally:
        S.log.removeHandler(handler)
    assert figures["overruns"] == 0 and figures["dropped_s"] == 0
    assert figures["realtime_factor"] == pytest.approx(1.0, abs=0.01)
    assert not records, [r.getMessage() for r in records]
