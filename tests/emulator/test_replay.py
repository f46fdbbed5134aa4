"""A run log played back in the live view (appell replay)."""
from __future__ import annotations

import asyncio
import json
import math

import pytest

import appell
from appell.emulator.maps import load_map
from appell.emulator.replay import ReplaySource
from appell.emulator.view import View
from appell.errors import AppellError

HEADER = ("t,robot,cmd_right_m_s,cmd_left_m_s,right_m_s,left_m_s,M1,M2,x_m,y_m,beta_rad,"
          "odometry_x_m,odometry_y_m,odometry_theta_rad,T_wheel_1_N,T0_wheel_1_N,"
          "T_wheel_2_N,T0_wheel_2_N,N_wheel_1_N,N_wheel_2_N,N_castor_rear_N")


def _log(tmp_path, rows):
    path = tmp_path / "run.csv"
    path.write_text(HEADER + "\n" + "\n".join(rows) + "\n")
    return path


def _row(t, robot, x, T=3.0, T0=4.0, N=10.0):
    return (f"{t},{robot},0.2,0.2,0.19,0.21,0.01,0.02,{x},0.5,0.1,{x - 0.01},0.49,0.09,"
            f"{T},{T0},0,0,{N},{N},1.0")


def test_frames_follow_the_log_and_recover_the_friction_use(tmp_path):
    rows = [_row(k * 0.1, r, r + k * 0.01) for k in range(50) for r in (0, 1)]
    source = ReplaySource(_log(tmp_path, rows), appell.load_robot("amigobot"),
                          load_map("office"))
    assert source.count == 2 and source.t1 == pytest.approx(4.9)
    source.time_now = lambda: 2.05                     # between the rows at 2.0 and 2.1
    frame = source.frame()
    a, b = frame["robots"]
    assert a["pose"] == [0.2, 0.5, 0.1] and b["pose"] == [1.2, 0.5, 0.1]
    assert a["odometry"] == [0.19, 0.49, 0.09] and a["torques"] == [0.01, 0.02]
    mu = float(appell.load_robot("amigobot").wheels[0].friction_coefficient.xreplace(
        appell.load_robot("amigobot").values()))
    assert a["friction_use"][0] == pytest.approx(5.0 / (mu * 10.0), abs=1e-3)   # |(3, 4)|
    assert a["friction_use"][1] == 0.0
    world = source.describe()
    assert world["robots"] == 2 and world["lines"][0] == [-1.0, -1.0, 11.0, -1.0]


def test_the_replay_loops_at_the_recorded_speed(tmp_path):
    rows = [_row(k * 0.1, 0, k * 0.01) for k in range(11)]
    source = ReplaySource(_log(tmp_path, rows), appell.load_robot("amigobot"), None, 2.0)
    import appell.emulator.replay as R
    clock = iter([100.0, 100.0, 100.3, 100.6])
    R.time.monotonic, saved = (lambda: next(clock)), R.time.monotonic
    try:
        assert source.time_now() == pytest.approx(0.0)
        assert source.time_now() == pytest.approx(0.6)          # 0.3 s at twice the speed
        assert source.time_now() == pytest.approx(0.2)          # 1.2 s: looped at 1.0 s
    finally:
        R.time.monotonic = saved


@pytest.mark.parametrize("rows, problem", [
    (["0.1,0.5," + _row(0.1, 0, 0).split(",", 2)[2]], "robot numbers 0 to 99"),
    ([_row(0.1, 1, 0)], "no rows of robot 0"),
    ([_row(0.1, 0, 0).replace(",0.5,", ",nan,", 1)], "not a finite number"),
])
def test_a_bad_log_is_one_clear_error(tmp_path, rows, problem):
    with pytest.raises(AppellError) as info:
        ReplaySource(_log(tmp_path, rows), appell.load_robot("amigobot"), None)
    assert str(info.value).startswith(str(tmp_path / "run.csv")) and problem in str(info.value)


def test_the_view_serves_the_replay(tmp_path):
    import aiohttp
    rows = [_row(k * 0.1, 0, k * 0.01) for k in range(100)]
    source = ReplaySource(_log(tmp_path, rows), appell.load_robot("amigobot"), None)

    async def look():
        view = View(source, "127.0.0.1", 0)
        await view.start()
        try:
            async with aiohttp.ClientSession() as s:
                async with s.get(view.url + "world.json") as r:
                    world = await r.json()
                async with s.ws_connect(view.url + "ws") as ws:
                    hello = json.loads((await ws.receive(timeout=60)).data)
                    frames = [json.loads((await ws.receive(timeout=60)).data) for _ in range(5)]
        finally:
            await view.stop()
        return world, hello, frames

    world, hello, frames = asyncio.run(look())
    assert world["replay"] == "run.csv" and world["robots"] == 1      # its name, not its path
    assert "trails" in hello and "t" not in hello                     # then the frames
    times = [f["t"] for f in frames]
    assert times == sorted(times) and times[-1] > times[0]
    for f in frames:                      # x = t / 10 in this log, at the row's time
        x, t = f["robots"][0]["pose"][0], f["t"]
        assert x == pytest.approx(math.floor(t * 10 + 1e-9) / 100, abs=0.011)


# -- strict JSON, refusals, memory ------------------------------------------------------------
@pytest.mark.parametrize("t", ["-inf", "-1e400", "nan", "1e12"])
def test_a_time_that_is_not_finite_or_too_far_is_refused_naming_the_line(tmp_path, t):
    rows = [_row(0.1, 0, 0), _row(t, 0, 0)]
    with pytest.raises(AppellError) as info:
        ReplaySource(_log(tmp_path, rows), appell.load_robot("amigobot"), None)
    assert str(info.value).startswith(f"{tmp_path / 'run.csv'}: line 3, column 't': ")


def test_the_frames_are_strict_json_at_the_extremes(tmp_path):
    """Times at the bound, forces and loads at the ends of the doubles: every frame still
    encodes without NaN or infinity (the friction use that cannot be computed is null)."""
    rows = [_row(-1e9, 0, 1e308, T=1e308, T0=1e308, N=1e-308), _row(1e9, 0, -1e308, N=0),
            _row(0.0, 0, 0.0, T=0, T0=0, N=0)]
    source = ReplaySource(_log(tmp_path, rows), appell.load_robot("amigobot"), None, 1000.0)
    for now in (-1e9, -1.0, 0.0, 5e8, 1e9):
        source.time_now = lambda: now
        frame = source.frame()
        json.dumps(frame, allow_nan=False)
        assert frame["robots"][0]["friction_use"][0] is None or now == 0.0
    json.dumps(source.describe(), allow_nan=False)


def test_a_file_that_is_not_a_log_is_refused_without_quoting_it(tmp_path):
    path = tmp_path / "passwd"
    path.write_text("root:x:0:0:root:/root:/bin/bash\ndaemon:x:1:1:daemon:/usr/sbin:/bin/sh\n")
    with pytest.raises(AppellError) as info:
        ReplaySource(path, appell.load_robot("amigobot"), None)
    message = str(info.value).removeprefix(f"{path}: ")
    assert "missing column(s) t, robot" in message
    for word in ("root", "bash", "daemon", "sbin"):
        assert word not in message


def test_a_log_above_the_size_limit_is_refused_before_it_is_read(tmp_path):
    path = tmp_path / "huge.csv"
    with open(path, "wb") as f:
        f.truncate((64 << 20) + 1)                       # sparse: nothing written
    with pytest.raises(AppellError, match=r"huge.csv: the run log has 67108865 bytes, more "
                                          r"than the limit of 67108864 bytes"):
        ReplaySource(path, appell.load_robot("amigobot"), None)


def test_a_64_mib_log_is_read_in_a_small_multiple_of_what_it_keeps(tmp_path):
    """About 560 000 rows of 21 columns (94 MB of doubles kept): the whole-text reader with
    a list of floats per row peaked at 1.8 GB on such a file."""
    import subprocess
    import sys
    import textwrap
    path = tmp_path / "big.csv"
    row = _row(0.0, 0, 1.234567).replace("0.0,0,", "", 1)
    with open(path, "w") as f:
        f.write(HEADER + "\n")
        k = 0
        while f.tell() < (64 << 20) - 200:
            f.write(f"{k * 0.01:.3f},{k % 2},{row}\n")
            k += 1
    code = textwrap.dedent(f"""
        import appell

        def peak():
            # VmHWM, this process's own peak: ru_maxrss carries the spawning pytest's over
            for line in open("/proc/self/status"):
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024
        from appell.emulator.replay import ReplaySource
        spec = appell.load_robot("amigobot")
        base = peak()
        source = ReplaySource({str(path)!r}, spec, None)
        kept = sum(r.nbytes for r in source.rows) / 2**20
        print(sum(len(r) for r in source.rows), kept, peak() - base)
        """)
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=600)
    assert run.returncode == 0, run.stderr
    count, kept, grown = run.stdout.split()
    assert int(count) == k
    assert float(grown) < 4 * float(kept) + 50, run.stdout       # old: about 18 x
