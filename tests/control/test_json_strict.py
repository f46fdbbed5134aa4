"""Every ``--format json`` output is strict JSON (no NaN, no Infinity) and comes without
warnings, also for the docs' minimal robot, which gives no ``friction_coefficient``."""
from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

DOCS = Path(__file__).parents[2] / "docs" / "robot-file.md"


def strict_json(text: str):
    """json.loads that refuses NaN, Infinity and -Infinity (Python's json accepts them)."""
    def refuse(name):
        raise ValueError(f"not JSON: {name}")
    return json.loads(text, parse_constant=refuse)


def appell(*args, cwd):
    return subprocess.run([sys.executable, "-W", "default", "-m", "appell.cli",
                           *map(str, args)], cwd=cwd, capture_output=True, text=True,
                          timeout=600)


def assert_quiet(result):
    assert result.returncode == 0, result.stderr
    assert "Warning" not in result.stderr and "Traceback" not in result.stderr, result.stderr


@pytest.fixture(scope="module")
def minimal_robot(tmp_path_factory):
    """The robot of docs/robot-file.md's "A minimal example", as the docs write it."""
    text = DOCS.read_text(encoding="utf-8")
    section = text[text.index("## A minimal example"):]
    toml = re.search(r"```toml\n(.*?)```", section, re.S).group(1)
    assert "friction_coefficient" not in toml
    path = tmp_path_factory.mktemp("robots") / "my_robot.toml"
    path.write_text(toml, encoding="utf-8")
    return path


def test_strict_json_refuses_nan():
    for text in ('{"a": NaN}', '[Infinity]', '[-Infinity]'):
        with pytest.raises(ValueError):
            strict_json(text)


def test_track_minimal_robot_json_is_strict(minimal_robot, tmp_path):
    result = appell("track", minimal_robot, "--format", "json", "--duration", "4",
                    cwd=tmp_path)
    assert_quiet(result)
    metrics = strict_json(result.stdout)
    assert metrics["peak_friction_use"] is None          # documented: no friction cone
    assert metrics["slip_events"] == 0
    assert 0 <= metrics["rms_position_error_m"] < 0.05


def test_track_minimal_robot_text_says_why(minimal_robot, tmp_path):
    result = appell("track", minimal_robot, "--duration", "4", cwd=tmp_path)
    assert_quiet(result)
    assert "no friction_coefficient in the robot file" in result.stdout, result.stdout
    assert "nan" not in result.stdout.lower()


def test_track_amigobot_json_keeps_a_number(tmp_path):
    result = appell("track", "amigobot", "--format", "json", "--duration", "4", cwd=tmp_path)
    assert_quiet(result)
    metrics = strict_json(result.stdout)
    assert 0 < metrics["peak_friction_use"] < 1


@pytest.mark.parametrize("robot", ["amigobot", "minimal"])
def test_derive_json_is_strict(robot, minimal_robot, tmp_path):
    result = appell("derive", minimal_robot if robot == "minimal" else robot,
                    "--format", "json", cwd=tmp_path)
    assert_quiet(result)
    data = strict_json(result.stdout)
    assert data
