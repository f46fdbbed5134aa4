"""``appell simulate`` and ``appell inverse`` as separate processes: files, words, errors."""
from __future__ import annotations

import numpy as np
import pytest

from test_cli import appell, assert_clean_error

COLUMNS = "t,x_A,y_A,beta,alpha1,alpha2,alpha1_dot,alpha2_dot,M1,M2"
PNG = b"\x89PNG\r\n\x1a\n"


def test_simulate_writes_the_issue_columns_and_a_plot(tmp_path):
    result = appell("simulate", "amigobot", "--torques", "0.05,0.02", "--duration", "10",
                    "--output", "run.csv", "--plot", "run.png", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    lines = (tmp_path / "run.csv").read_text().splitlines()
    assert lines[0] == COLUMNS and len(lines) == 1002
    table = np.loadtxt(tmp_path / "run.csv", delimiter=",", skiprows=1)
    assert np.allclose(table[:, 8:], [0.05, 0.02]) and table[-1, 0] == 10.0
    assert (tmp_path / "run.png").read_bytes().startswith(PNG)
    out = result.stdout
    # turning in place ever faster: the centripetal force outgrows the friction
    assert "SLIP" in out and "wheel_1" in out and "Statically indeterminate: T01 - T02" in out
    assert "energy: drive work" in out


@pytest.mark.slow
def test_simulate_wheel_slip_names_the_slip_intervals_it_simulated(tmp_path):
    """The README's run with --wheel-slip: the slide is simulated, not only warned about."""
    result = appell("simulate", "--torques", "0.05,0.02", "--duration", "7", "--wheel-slip",
                    "--output", "slip.csv", "--plot", "slip.png", "--contacts", "c.csv",
                    cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    out = result.stdout
    assert "wheel slip: wheel_1 slid from 5.3" in out and "wheel slip: wheel_2 slid" in out
    assert "SLIP" not in out and "re-stick impulses" in out
    header = (tmp_path / "slip.csv").read_text().splitlines()[0].split(",")
    assert header[:11] == ["t", "x_A", "y_A", "beta", "alpha1", "alpha2", "x_A_dot", "y_A_dot",
                           "beta_dot", "alpha1_dot", "alpha2_dot"]
    table = np.loadtxt(tmp_path / "slip.csv", delimiter=",", skiprows=1)
    col = {name: table[:, j] for j, name in enumerate(header)}
    sliding = col["sliding_wheel_1"] == 1
    assert 10 < sliding.sum() < len(table) / 2
    assert np.all(np.abs(col["slip0_wheel_1"][sliding]) > 1e-5)        # it moves sideways
    assert np.all(np.abs(col["slip0_wheel_1"][~sliding]) < 1e-6)       # rolling: it does not
    mu_N = 0.6 * col["N_wheel_1"][sliding]
    np.testing.assert_allclose(np.hypot(col["T_wheel_1"], col["T0_wheel_1"])[sliding], mu_N,
                               rtol=1e-9)
    assert (tmp_path / "slip.png").read_bytes().startswith(PNG)
    assert (tmp_path / "c.csv").read_text().startswith("t,T_wheel_1,T0_wheel_1")


def test_simulate_wheel_slip_with_locked_wheels_says_where_the_model_stops_holding(tmp_path):
    """Wheels locked at 0.5 m/s on mu = 0.6: the braking tips AmigoBot's light rear up."""
    result = appell("simulate", "--torques", "0,0", "--initial", "alpha1_dot=10,alpha2_dot=10",
                    "--duration", "0.2", "--dt", "0.001", "--wheel-slip", "--brake",
                    "alpha1,alpha2", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "alpha1, alpha2 braked" in result.stdout
    assert "wheel_1 slid from 0 s to 0.0716" in result.stdout
    assert "castor_rear" in result.stdout and "lifts off from t = 0.000 s" in result.stdout


@pytest.mark.slow
def test_inverse_torques_drive_the_robot_along_the_figure_eight(tmp_path):
    """inverse -> torques.csv -> simulate --torques torques.csv retraces the path."""
    result = appell("inverse", "amigobot", "--trajectory", "figure8", "--output", "torques.csv",
                    "--plot", "torques.png", "--contacts", "contacts.csv", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "No slip" in result.stdout
    assert (tmp_path / "torques.png").read_bytes().startswith(PNG)
    ref = np.loadtxt(tmp_path / "torques.csv", delimiter=",", skiprows=1)
    header = (tmp_path / "torques.csv").read_text().splitlines()[0]
    assert header == COLUMNS and ref[-1, 0] == pytest.approx(20.0)
    assert (tmp_path / "contacts.csv").read_text().startswith("t,T_wheel_1,T0_wheel_1")
    start = f"beta={ref[0, 3]:.17g},alpha1_dot={ref[0, 6]:.17g},alpha2_dot={ref[0, 7]:.17g}"
    replay = appell("simulate", "--torques", "torques.csv", "--duration", "20", "--initial",
                    start, "--output", "replay.csv", cwd=tmp_path)
    assert replay.returncode == 0, replay.stderr
    run = np.loadtxt(tmp_path / "replay.csv", delimiter=",", skiprows=1)
    # torques interpolated linearly between 10 ms samples: millimetres after 20 s open loop
    assert np.max(np.hypot(run[:, 1] - ref[:, 1], run[:, 2] - ref[:, 2])) < 5e-3


def test_inverse_of_waypoints_and_of_wheel_angles(tmp_path):
    t = np.linspace(0, 8, 9)
    (tmp_path / "route.csv").write_text("t,x,y\n" + "\n".join(
        f"{a},{0.3 * a},{0.2 * np.sin(a / 2)}" for a in t))
    result = appell("inverse", "--trajectory", "route.csv", "--output", "w.csv", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    table = np.loadtxt(tmp_path / "w.csv", delimiter=",", skiprows=1)
    assert np.allclose(table[::100, 1], 0.3 * t, atol=1e-9)          # through the waypoints
    ts = np.linspace(0, 2, 21)
    (tmp_path / "wheels.csv").write_text("t,alpha1,alpha2\n" + "\n".join(
        f"{a},{3 * a * a},{3 * a * a}" for a in ts))
    result = appell("inverse", "--trajectory", "wheels.csv", "--output", "k.csv", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    k = np.loadtxt(tmp_path / "k.csv", delimiter=",", skiprows=1)
    assert np.allclose(k[:, 6], 6 * k[:, 0], rtol=1e-8) and np.allclose(k[1:, 8], k[1, 8])


@pytest.mark.parametrize("args, fragments", [
    (["simulate", "--torques", "0.05"], ["--torques", "expected 2 values", "M1, M2"]),
    (["simulate", "--torques", "nosuch.csv"], ["--torques", "nosuch.csv", "neither numbers"]),
    (["simulate", "--torques", "0.1,0.1", "--initial", "gamma=1"], ["--initial", "gamma"]),
    (["simulate", "--torques", "0.1,0.1", "--initial", "beta=x"], ["--initial", "beta"]),
    (["simulate", "--torques", "0.1,0.1", "--duration", "-1"], ["--duration"]),
    (["simulate", "--torques", "0,0", "--brake", "alpha1"], ["--brake", "--wheel-slip"]),
    (["simulate", "--torques", "0,0", "--wheel-slip", "--brake", "alpha9"],
     ["--brake", "alpha9", "not a coordinate"]),
    (["simulate", "--voltages", "1,1", "--wheel-slip"], ["--wheel-slip", "--voltages"]),
    (["simulate", "--torques", "0,0", "--wheel-slip", "--method", "rk4"],
     ["--wheel-slip", "--method rk4"]),
    (["simulate", "--torques", "0,0", "--wheel-slip", "--friction", "sign"],
     ["--wheel-slip", "--friction sign"]),
    (["inverse", "--trajectory", "spiral"], ["--trajectory", "spiral"]),
    (["inverse", "--trajectory", "circle", "--size", "2"], ["circle", "size"]),
])
def test_bad_motion_arguments_are_clean_errors(tmp_path, args, fragments):
    (tmp_path / "run.csv").write_text("kept")
    assert_clean_error(appell(*args, "--output", "run.csv", cwd=tmp_path), *fragments)
    assert (tmp_path / "run.csv").read_text() == "kept"


def test_bad_trajectory_file_names_file_and_line(tmp_path):
    (tmp_path / "route.csv").write_text("t,x,y\n0,0,0\n1,oops,0\n")
    assert_clean_error(appell("inverse", "--trajectory", "route.csv", cwd=tmp_path),
                       "route.csv", "line 3")
    (tmp_path / "odd.csv").write_text("time,a,b\n0,0,0\n")
    assert_clean_error(appell("inverse", "--trajectory", "odd.csv", cwd=tmp_path),
                       "odd.csv", "t,x,y")


def test_simulate_batch_matches_single_runs(tmp_path):
    """--batch with drawn parameters: each row is the single rk4 run of its parameters."""
    result = appell("simulate", "--torques", "0.05,0.04", "--batch", "20", "--vary", "0.2",
                    "--seed", "4", "--duration", "1", "--dt", "0.001", "--output", "b.csv",
                    cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "20 robots" in result.stdout and "m3" in result.stdout
    lines = (tmp_path / "b.csv").read_text().splitlines()
    header = lines[0].split(",")
    assert header[:3] == ["robot", "x_A", "y_A"]
    assert header[-10:] == ["l2", "m1", "m3", "Iz1", "Ix1", "Iz3", "h3", "N1", "N2", "N3"]
    row = dict(zip(header, lines[7].split(",")))
    assert row["robot"] == "6" and row["failed"] == "0"
    import appell as api
    from appell.numeric import compile_model
    from appell.simulate import simulate
    cm = compile_model(api.derive("amigobot")).with_parameters(
        **{n: float(row[n]) for n in header[-10:]})
    one = simulate(cm, np.zeros(5), np.zeros(2), [0.05, 0.04], 1.0, method="rk4", dt=0.001)
    assert float(row["x_A"]) == pytest.approx(one.q[-1, 0], rel=1e-13)
    masses = np.array([float(line.split(",")[header.index("m3")]) for line in lines[1:]])
    assert masses.min() >= 3.4 * 0.8 and masses.max() <= 3.4 * 1.2 and masses.std() > 0.1


def test_inverse_says_when_a_path_is_beyond_the_robots_limits(tmp_path):
    fast = appell("inverse", "--trajectory", "line", "--speed", "5", "--duration", "2",
                  cwd=tmp_path)
    assert fast.returncode == 0, fast.stderr
    assert "beyond the robot file's [limits]: max_speed 5 > 0.75 m/s" in fast.stdout
    gentle = appell("inverse", "--trajectory", "line", "--speed", "0.3", "--duration", "2",
                    cwd=tmp_path)
    assert gentle.returncode == 0 and "beyond" not in gentle.stdout


@pytest.mark.parametrize("robot", ["amigobot", "tricycle"])
def test_a_built_in_circle_runs_with_the_default_step(tmp_path, robot):
    """The circle lasts 2 pi r / v = 15.708 s, not a whole number of --dt 0.01 steps:
    the run ends on the last whole step before the path's end, and says so."""
    result = appell("inverse", robot, "--trajectory", "circle", "--output", "c.csv",
                    cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    table = np.loadtxt(tmp_path / "c.csv", delimiter=",", skiprows=1)
    assert table[-1, 0] == pytest.approx(15.70) and len(table) == 1571
    assert "the path lasts 15.708 s: sampled to its last whole --dt step" in result.stdout
    # an explicit --duration must still be a whole number of steps
    assert_clean_error(appell("inverse", robot, "--trajectory", "circle", "--duration",
                              "1.005", "--dt", "0.01", cwd=tmp_path), "--duration", "--dt")
