"""--speedup and --commands: a run faster than real time, and the same run twice.

At ``--speedup max`` the emulator runs on its own time (a free-running virtual loop):
with the same seed, map and command table two runs write the same log, byte for byte,
whatever the machine's load.  ``--speedup K``'s clock is checked against a clock the
test moves by hand; what K this machine reaches is measured in BENCHMARKS.md."""
from __future__ import annotations

import hashlib
import subprocess
import sys

import pytest

from appell.emulator import clock as C

APPELL = [sys.executable, "-m", "appell.cli"]
TABLE = "t,robot,v,w\n0,0,0.3,0\n0,1,0.2,0.6\n2,0,0.3,0.5\n5,1,0,0\n6,0,-0.2,0\n"


def _emulate(tmp_path, name: str, seed: int, table: str = TABLE, *extra):
    (tmp_path / "cmds.csv").write_text(table)
    return subprocess.run([*APPELL, "emulate", "--speedup", "max", "--duration", "8",
                           "--seed", str(seed), "--map", "office", "--robots", "2",
                           "--commands", "cmds.csv", "--log", name, "--port", "0",
                           "--quiet", *extra], cwd=tmp_path, capture_output=True, text=True,
                          timeout=600)


@pytest.mark.slow
def test_two_runs_with_the_same_seed_write_the_same_log(tmp_path):
    runs = [_emulate(tmp_path, name, seed) for name, seed in
            (("a.csv", 7), ("b.csv", 7), ("c.csv", 8))]
    for run in runs:
        assert run.returncode == 0, run.stderr
    digest = [hashlib.sha256((tmp_path / n).read_bytes()).hexdigest() for n in
              ("a.csv", "b.csv", "c.csv")]
    assert digest[0] == digest[1] and digest[2] != digest[0]        # the sonar's noise
    import csv
    with open(tmp_path / "a.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    last = {r["robot"]: r for r in rows}
    assert float(rows[-1]["t"]) == pytest.approx(8.0, abs=0.02)    # all of it simulated
    first = {r["robot"]: r for r in reversed(rows)}
    # robot 0 went forward, then turned, then back; robot 1 turned and stopped at 5 s
    assert float(last["0"]["odometry_x_m"]) != pytest.approx(float(first["0"]["odometry_x_m"]))
    assert abs(float(last["1"]["odometry_theta_rad"])) > 1.0
    assert all(r["emulator_overruns"] == "0" for r in rows)


@pytest.mark.parametrize("table, message", [
    ("t,robot,v,w\n1,0,0.1,0\n0.5,0,0,0\n", "line 3, column 't': 0.5 s comes before"),
    ("t,robot,v,w\n0,2,0.1,0\n", "line 2, column 'robot': 2 is not one of the robots 0..1"),
    ("t,robot,v,w\n0,0.5,0.1,0\n", "column 'robot': 0.5 is not one"),
    ("t,robot,v,w,v_lat\n0,0,0.1,0,0.1\n", "column 'v_lat': this robot cannot move sideways"),
    ("t,robot,v,w\n0,0,nan,0\n", "line 2, column 'v': 'nan' is not a finite number"),
    ("t,robot,v\n0,0,0.1\n", "missing column(s) w"),
])
def test_a_bad_command_table_is_refused_naming_the_line(tmp_path, table, message):
    from appell.emulator.script import read_commands
    from appell.errors import AppellError
    (tmp_path / "cmds.csv").write_text(table)
    with pytest.raises(AppellError) as refused:
        read_commands(tmp_path / "cmds.csv", 2, holonomic=False)
    assert message in str(refused.value) and "cmds.csv" in str(refused.value)


def test_the_command_line_refuses_a_bad_table_before_it_builds_anything(tmp_path):
    run = _emulate(tmp_path, "x.csv", 1, "t,robot,v,w\n0,2,0.1,0\n")
    assert run.returncode == 2 and "Traceback" not in run.stderr
    assert "column 'robot': 2 is not one of the robots 0..1" in run.stderr
    assert not (tmp_path / "x.csv").exists() and "listening" not in run.stdout


class FakeMonotonic:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


def test_a_scaled_loop_runs_its_clock_k_times_the_machines(monkeypatch):
    fake = FakeMonotonic()
    monkeypatch.setattr(C.time, "monotonic", fake)
    loop = C.ScaledTimeLoop(20.0)
    try:
        t0 = loop.time()
        fake.now += 0.5
        assert loop.time() - t0 == pytest.approx(10.0)
        waits = []
        monkeypatch.setattr(C.selectors.DefaultSelector, "select",
                            lambda self, timeout=None: waits.append(timeout) or [])
        loop._selector.select(2.0)                # 2 s of the loop's time: 0.1 s real
        loop._selector.select(None)
        assert waits == [pytest.approx(0.1), None]
    finally:
        monkeypatch.undo()
        loop.close()
    with pytest.raises(ValueError):
        C.ScaledTimeLoop(0.0)


@pytest.mark.parametrize("value", ["0", "-3", "1001", "fast", "nan", "inf"])
def test_a_speedup_outside_its_range_is_an_argument_error(value):
    run = subprocess.run([*APPELL, "emulate", "--speedup", value], capture_output=True,
                         text=True)
    assert run.returncode == 2 and "--speedup" in run.stderr and "Traceback" not in run.stderr
