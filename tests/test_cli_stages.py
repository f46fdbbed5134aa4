"""Long commands say on stderr what they are doing (appell.progress), ``--quiet`` silences
it, and their standard output is the same either way."""
from __future__ import annotations

import os
import re
import subprocess
import sys

import pytest

ENDING = r"… (\d+\.\d s|cached)"


def appell(*args, cache=None) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    if cache is not None:
        env["APPELL_CACHE_DIR"] = str(cache)
    return subprocess.run([sys.executable, "-m", "appell.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=900, env=env)


def stages(stderr: str) -> list[str]:
    """The stage lines of stderr, without their endings, in the order they ended; fails on
    any other line.  A stage whose line was broken by a stage within it (``appell:
    X…`` alone) must be written whole again when it ends."""
    out, broken = [], []
    for line in stderr.splitlines():
        begun = re.fullmatch(r"appell: (.*)…", line)
        if begun:
            broken.append(begun.group(1))
            continue
        m = re.fullmatch(r"appell: (.*?)" + ENDING, line)
        assert m, f"not a stage line: {line!r}"
        out.append(m.group(1))
    assert all(b in out for b in broken), stderr
    return out


def loud_and_quiet(*args, cache=None, timed=False):
    """The command's stage lines, after checking that --quiet silences them and leaves
    its standard output as it was (but for the times a ``timed`` report gives)."""
    loud = appell(*args, cache=cache)
    assert loud.returncode == 0, loud.stderr
    quiet = appell(*args, "--quiet", cache=cache)
    assert quiet.returncode == 0, quiet.stderr
    assert quiet.stderr == ""
    untimed = (lambda s: re.sub(r"\d+(\.\d+)? s\b", "T s", s)) if timed else (lambda s: s)
    assert untimed(quiet.stdout) == untimed(loud.stdout)
    return stages(loud.stderr), loud


def test_simulate_says_derive_generate_compile_simulate(tmp_path):
    cache = tmp_path / "cache"
    args = ("simulate", "amigobot", "--torques", "0.05,0.02", "--duration", "1")
    cold = appell(*args, cache=cache)
    assert cold.returncode == 0, cold.stderr
    assert stages(cold.stderr) == ["deriving amigobot", "generating C for amigobot",
                                   "compiling amigobot", "simulating 1 s"]
    assert "cached" not in cold.stderr
    said, warm = loud_and_quiet(*args, cache=cache)
    assert said == stages(cold.stderr)
    assert [line.rsplit("… ", 1)[1] for line in warm.stderr.splitlines()[:3]] == \
        ["cached"] * 3                          # the second run derives and builds nothing
    assert warm.stdout == cold.stdout


def test_wheel_slip_says_its_stages():
    said, _ = loud_and_quiet("simulate", "amigobot", "--torques", "0.05,0.02",
                             "--duration", "0.2", "--wheel-slip")
    assert said[-2:] == ["preparing amigobot's equations in all coordinates (wheel slip)",
                         "simulating 0.2 s with wheel slip"]


@pytest.mark.slow
def test_derive_inverse_and_track_say_they_derive():
    for args in (("derive", "tricycle"), ("inverse", "amigobot", "--trajectory", "line",
                                          "--duration", "1"),
                 ("track", "amigobot", "--trajectory", "line", "--duration", "1")):
        said, _ = loud_and_quiet(*args)
        assert said[0] == f"deriving {args[1]}", args


def test_verify_says_each_check():
    said, result = loud_and_quiet("verify", "amigobot", timed=True)
    assert said[0] == "deriving amigobot"
    checks = [s.removeprefix("verifying amigobot: ") for s in said[1:]]
    assert "Lagrange's equations" in checks
    for name in ("J D = 0", "M symmetric", "SymPy KanesMethod: M and forcing"):
        assert name in checks and name in result.stdout


def test_study_says_its_runs():
    said, _ = loud_and_quiet("study", "amigobot", "--trajectory", "line", "--duration", "1",
                             "--samples", "2", "--scheduler", "single",
                             "--controller", "computed-torque", timed=True)
    # the model first (the workers then find it in the cache), then the runs' bar
    assert said == ["deriving amigobot", "generating C for amigobot", "compiling amigobot",
                    "study: 2 runs"]


@pytest.mark.parametrize("quiet", [False, True])
def test_emulate_quiet_silences_its_start(quiet):
    # warmed first (the session's cache): the start is then well within --duration's grace
    import appell as api
    from appell.numeric import compile_model
    from appell.robots.spec import with_payload
    compile_model(api.derive(with_payload(api.load_robot("amigobot"))))
    result = appell("emulate", "amigobot", "--port", "0", "--duration", "5",
                    *(["--quiet"] if quiet else []))
    assert result.returncode == 0, result.stderr
    assert "listening" in result.stdout
    assert ("appell: deriving amigobot…" in result.stderr) is not quiet
    assert ("appell: compiling amigobot…" in result.stderr) is not quiet


def test_a_library_call_is_silent_and_a_command_leaves_it_so(tmp_path):
    """``appell.derive()`` from a program writes nothing on its stderr, even after an
    in-process ``appell`` command (which says its stages) has run."""
    code = f"""
import os, sys
os.environ["APPELL_CACHE_DIR"] = {str(tmp_path / "cache")!r}
import appell
from appell.cli import main
appell.derive(appell.load_robot("amigobot"))
sys.stderr.write("--\\n")
main(["derive", "amigobot", "--output", {str(tmp_path / "m.json")!r}])
sys.stderr.write("--\\n")
appell.derive(appell.load_robot("amigobot_castor"))
"""
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=900)
    assert run.returncode == 0, run.stderr
    before, during, after = run.stderr.split("--\n")
    assert before == "" and after == "", run.stderr
    assert stages(during), run.stderr            # the command itself did say its stages
