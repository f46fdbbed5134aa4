"""The ``appell`` command, run as a separate process: output, exit status, errors, files."""
from __future__ import annotations

import json
import re
import subprocess
import sys
from importlib import resources

import pytest

AMIGOBOT = (resources.files("appell.robots") / "data" / "amigobot.toml").read_text(encoding="utf-8")


def appell(*args, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "appell.cli", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=600)


@pytest.fixture
def bad_robot(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(AMIGOBOT.replace('radius = "r"', 'radius = "-r"', 1), encoding="utf-8")
    return path


#: A stage line (appell.progress): what a command was doing, and how it ended (or its
#: begun line, broken by a stage within it).
STAGE_LINE = re.compile(r"appell: (?!error: |warning: )[^\n]*…( (failed|\d+\.\d s|cached))?\n")


def without_stages(stderr: str) -> str:
    """stderr without the stage lines that came before its other lines: an error is still
    one line, after the line of the stage it stopped ("appell: deriving x… failed")."""
    at = 0
    while m := STAGE_LINE.match(stderr, at):
        at = m.end()
    return stderr[at:]


def assert_clean_error(result, *fragments):
    """Exit status 2, one 'appell: error:' line on stderr naming every fragment (after the
    lines of the stages it went through), no traceback."""
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    assert result.stdout == ""
    error = without_stages(result.stderr)
    assert error.startswith("appell: error: "), result.stderr
    assert error.count("\n") == 1, result.stderr
    for fragment in fragments:
        assert str(fragment) in error, result.stderr


def only_stages(stderr: str, *stages: str) -> bool:
    """stderr is exactly the lines of ``stages`` (appell.progress), each with its time
    or 'cached'."""
    ending = r"… (\d+\.\d s|cached)"
    return re.fullmatch("".join(f"appell: {re.escape(s)}{ending}\n" for s in stages),
                        stderr) is not None


def test_derive_prints_the_model_of_amigobot():
    result = appell("derive")
    assert result.returncode == 0, result.stderr
    assert only_stages(result.stderr, "deriving amigobot"), result.stderr
    out = result.stdout
    assert "Dynamic model of amigobot" in out
    for entry in ("M[1,1] = ", "M[1,2] = ", "M[2,2] = ", "C[1,2] = ", "C[2,1] = ",
                  "F[1] = ", "F[2] = ", "Q[1] = M1", "Q[2] = M2"):
        assert entry in out, entry
    assert "independent speeds    = (alpha1_dot, alpha2_dot)" in out


def test_derive_json_parses_and_has_the_contract_keys():
    result = appell("derive", "amigobot", "--format", "json")
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout)
    assert {"robot", "coordinates", "speeds", "parameters", "M", "C", "F", "Q", "D"} <= data.keys()
    assert data["robot"] == "amigobot"
    assert data["coordinates"] == ["x_A", "y_A", "beta", "alpha1", "alpha2"]
    assert data["speeds"] == ["alpha1_dot", "alpha2_dot"]
    assert len(data["M"]) == 2 and all(len(row) == 2 for row in data["M"])
    assert len(data["D"]) == 5 and all(len(row) == 2 for row in data["D"])
    assert data["Q"] == [["M1"], ["M2"]]
    r = data["parameters"]["r"]
    assert r["value"] == 0.05 and r["unit"] == "m" and r["source"]
    assert {"N1", "N2", "N3", "g"} <= data["parameters"].keys()


def test_derive_latex():
    result = appell("derive", "--format", "latex")
    assert result.returncode == 0, result.stderr
    assert "\\" in result.stdout and "alpha" in result.stdout


def test_bad_robot_file_is_one_clear_line(bad_robot):
    result = appell("derive", bad_robot)
    assert_clean_error(result, bad_robot, "wheel[0].radius", "radius must be positive")


def test_invalid_toml_is_one_clear_line(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text(AMIGOBOT.replace("[chassis]", "[chassis"), encoding="utf-8")
    assert_clean_error(appell("derive", path), path, "not valid TOML", "line")


def test_unknown_robot_is_one_clear_line(tmp_path):
    assert_clean_error(appell("derive", "no_such_robot", cwd=tmp_path),
                       "no_such_robot", "no built-in robot", "amigobot")
    assert_clean_error(appell("derive", tmp_path / "missing.toml"), "missing.toml", "no such file")


def test_model_error_is_one_clear_line(tmp_path):
    path = tmp_path / "one_speed.toml"
    path.write_text(AMIGOBOT.replace('["alpha1", "alpha2"]', '["alpha1"]'), encoding="utf-8")
    assert_clean_error(appell("derive", path), "degree(s) of freedom", "alpha1")


def test_verify_reports_a_bad_robot_file_cleanly(bad_robot):
    assert_clean_error(appell("verify", bad_robot), bad_robot, "wheel[0].radius")


def test_output_with_a_bad_robot_leaves_the_existing_file_alone(tmp_path, bad_robot):
    out = tmp_path / "model.txt"
    out.write_text("previous model\n", encoding="utf-8")
    result = appell("derive", bad_robot, "--output", out)
    assert_clean_error(result, bad_robot, "wheel[0].radius")
    assert out.read_text(encoding="utf-8") == "previous model\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml", "model.txt"]


def test_output_with_a_good_robot_writes_the_file(tmp_path):
    out = tmp_path / "model.json"
    out.write_text("previous model\n", encoding="utf-8")
    result = appell("derive", "amigobot", "--format", "json", "--output", out)
    assert result.returncode == 0, result.stderr
    assert result.stdout == f"wrote {out} (json)\n"
    assert only_stages(result.stderr, "deriving amigobot"), result.stderr
    assert json.loads(out.read_text(encoding="utf-8"))["robot"] == "amigobot"
    assert [p.name for p in tmp_path.iterdir()] == ["model.json"]     # no temporary left


def test_output_relative_to_the_working_directory(tmp_path):
    result = appell("derive", "-o", "model.txt", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "M[1,1] = " in (tmp_path / "model.txt").read_text(encoding="utf-8")


def test_output_that_cannot_be_written(tmp_path):
    target = tmp_path / "a_directory"
    target.mkdir()
    assert_clean_error(appell("derive", "--output", target), "cannot write", target)
    assert [p.name for p in tmp_path.iterdir()] == ["a_directory"]    # no temporary left
    assert list(target.iterdir()) == []
    assert_clean_error(appell("derive", "--output", tmp_path / "no" / "dir.txt"), "cannot write")


def test_robots_lists_the_builtin_robots():
    result = appell("robots")
    assert result.returncode == 0, result.stderr
    names = [line.split()[0] for line in result.stdout.splitlines() if line.strip()]
    assert {"amigobot", "pioneer3dx", "amigobot_castor"} <= set(names)
    assert names == sorted(names)
    amigobot_line = next(line for line in result.stdout.splitlines()
                         if line.startswith("amigobot "))
    assert "AmigoBot differential-drive robot" in amigobot_line


def test_usage_errors_exit_2_without_traceback():
    bare = appell()
    assert bare.returncode == 2 and "usage: appell" in bare.stderr
    assert all(c in bare.stderr for c in ("derive", "simulate", "emulate"))  # the commands
    for args, prog in ((["derive", "--format", "pdf"], "appell derive"),
                       (["no_such_command"], "appell")):
        result = appell(*args)
        assert result.returncode == 2 and "Traceback" not in result.stderr
        assert result.stderr.startswith("appell: error: ") and result.stderr.count("\n") == 1
        assert f"(see '{prog} --help')" in result.stderr


def test_the_output_extension_chooses_the_format(tmp_path):
    for name, check in (("m.json", lambda t: json.loads(t)["robot"] == "amigobot"),
                        ("m.tex", lambda t: t.startswith("\\documentclass")),
                        ("m.txt", lambda t: "M[1,1] = " in t)):
        result = appell("derive", "-o", name, cwd=tmp_path)
        assert result.returncode == 0, result.stderr
        assert check((tmp_path / name).read_text(encoding="utf-8")), name


def test_version_and_unknown_options_of_a_subcommand():
    import appell as package
    result = appell("--version")
    assert result.returncode == 0 and result.stdout.strip() == f"appell {package.__version__}"
    result = appell("simulate", "--torques", "0,0", "--no-such-option")
    assert result.returncode == 2 and result.stderr.count("\n") == 1
    assert "unrecognized arguments: --no-such-option" in result.stderr
    assert "(see 'appell simulate --help')" in result.stderr


def test_sigterm_stops_the_emulator_and_puts_its_log_in_place(tmp_path):
    import signal
    proc = subprocess.Popen([sys.executable, "-m", "appell.cli", "emulate", "--port", "0",
                             "--log", "run.csv", "--quiet"], cwd=tmp_path, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            stdin=subprocess.DEVNULL)
    try:
        assert "listening on" in proc.stdout.readline()
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=120) == 0, proc.stderr.read()
    finally:
        proc.kill()
    assert [p.name for p in tmp_path.iterdir()] == ["run.csv"]     # no temporary left
    assert (tmp_path / "run.csv").read_text().startswith("t,robot,")
