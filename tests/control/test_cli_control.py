"""``appell track`` and ``appell study`` as separate processes."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parents[1]))
from test_cli import appell, assert_clean_error  # noqa: E402

KEYS = {"rms_position_error_m", "max_position_error_m", "rms_heading_error_rad",
        "rms_torque_Nm", "peak_torque_Nm", "energy_J", "slip_events"}


def test_track_waypoints_with_pd_prints_the_metrics_as_json(tmp_path):
    t = np.linspace(0, 12, 13)
    (tmp_path / "waypoints.csv").write_text("t,x,y\n" + "\n".join(
        f"{a},{0.25 * a},{0.3 * np.sin(a / 3)}" for a in t))
    result = appell("track", "amigobot", "--trajectory", "waypoints.csv", "--controller", "pd",
                    "--mismatch", "0.2", "--format", "json", "--output", "run.csv",
                    cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    metrics = json.loads(result.stdout)
    assert KEYS <= set(metrics) and metrics["controller"] == "pd"
    assert 0 < metrics["rms_position_error_m"] < 0.01 and metrics["slip_events"] == 0
    assert set(metrics["plant_parameters"]) == {"l2", "m1", "m3", "Iz1", "Ix1", "Iz3", "h3"}
    header = (tmp_path / "run.csv").read_text().splitlines()[0].split(",")
    assert header[:3] == ["t", "x_A", "y_A"] and header[-1] == "position_error"


def test_track_reports_in_words(tmp_path):
    result = appell("track", "--controller", "computed-torque", "--duration", "8", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "computed-torque on amigobot" in result.stdout and "RMS" in result.stdout


@pytest.mark.parametrize("args, fragments", [
    (["track", "--controller", "lqr"], ["--controller", "lqr"]),
    (["track", "--mismatch", "1.5"], ["--mismatch"]),
    (["track", "--trajectory", "nowhere.csv"], ["--trajectory", "nowhere.csv"]),
    (["track", "--k-p", "-3"], ["--k-p"]),
    (["study", "--controller", "pd,magic", "--samples", "2"], ["--controller", "magic"]),
    (["study", "--samples", "0"], ["--samples"]),
])
def test_bad_control_arguments_are_clean_errors(tmp_path, args, fragments):
    assert_clean_error(appell(*args, cwd=tmp_path), *fragments)


def test_study_single_process_writes_csv_and_plot(tmp_path):
    result = appell("study", "--controller", "computed-torque,pd", "--samples", "3",
                    "--mismatch", "0.2", "--duration", "6", "--scheduler", "single",
                    "--no-slip-check", "--output", "s.csv", "--plot", "s.png", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "computed-torque" in result.stdout and "pd" in result.stdout
    lines = (tmp_path / "s.csv").read_text().splitlines()
    assert len(lines) == 1 + 6 and "rms_position_error_m" in lines[0]
    assert (tmp_path / "s.png").read_bytes().startswith(b"\x89PNG")
