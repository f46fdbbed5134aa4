"""The ``appell`` command starts at once: ``--version``, ``--help``, a command's
``--help`` and an argument error import neither SymPy nor the numeric stack; and an
argument error is reported before anything is derived.

What is checked is what a run imports and calls, not how long it takes: no test here
depends on the machine's speed.
"""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

import appell
import appell.symbolic.model
from appell.cli import main

#: Imported only by the commands that need them (each costs 0.1-0.5 s to import).
HEAVY = ("sympy", "mpmath", "numpy", "scipy", "matplotlib", "dask", "distributed",
         "aiohttp", "cffi", "tqdm")
COMMANDS = ("derive", "verify", "simulate", "inverse", "track", "study", "emulate",
            "replay", "robots")

_PROBE = """
import json, sys
from appell.cli import main
try:
    code = main(json.loads(sys.argv[1]))
except SystemExit as exc:
    code = exc.code
heavy = sorted({name.split(".")[0] for name in sys.modules} & set(json.loads(sys.argv[2])))
print(json.dumps({"code": code, "heavy": heavy}), file=sys.__stdout__)
"""


def probe(*argv: str) -> tuple[int, list[str], str]:
    """Run ``appell ARGV`` in a fresh interpreter: (exit status, the heavy packages it
    imported, its standard error)."""
    result = subprocess.run([sys.executable, "-c", _PROBE, json.dumps(argv), json.dumps(HEAVY)],
                            capture_output=True, text=True, timeout=120)
    last = result.stdout.strip().splitlines()[-1]
    answer = json.loads(last)
    return answer["code"], answer["heavy"], result.stderr


@pytest.mark.parametrize("argv", [("--version",), ("--help",), ()]
                         + [(command, "--help") for command in COMMANDS],
                         ids=lambda argv: " ".join(argv) or "(bare)")
def test_help_and_version_import_nothing_heavy(argv):
    code, heavy, _ = probe(*argv)
    assert code == (2 if not argv else 0)
    assert heavy == []


@pytest.mark.parametrize("argv, message", [
    (("frobnicate",), "invalid choice: 'frobnicate'"),
    (("simulate", "--torques", "0,0", "--duration", "-1"), "--duration: must be positive"),
    (("derive", "--format", "pdf"), "--format: invalid choice"),
    (("track", "--period", "nan"), "--period: must be a finite number"),
    (("emulate", "--port", "70000"), "--port: must be from 0 to 65535"),
    (("inverse", "--dt", "0.01", "--bogus"), "unrecognized arguments: --bogus"),
])
def test_an_argument_error_imports_nothing_heavy(argv, message):
    code, heavy, stderr = probe(*argv)
    assert code == 2
    assert message in stderr and stderr.startswith("appell")
    assert heavy == []


def test_the_probe_sees_heavy_imports():
    """The probe can fail: a command that does its work imports SymPy and NumPy."""
    code, heavy, _ = probe("robots")
    assert code == 0
    assert {"sympy", "numpy"} <= set(heavy)


def test_import_appell_is_light_and_its_api_still_there():
    script = ("import sys, appell; light = not {'sympy', 'numpy'} & set(sys.modules); "
              "print(light, sorted(appell.__all__) == sorted(n for n in appell.__all__ "
              "if n in dir(appell)), callable(appell.derive), 'sympy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         timeout=120).stdout.split()
    assert out == ["True", "True", "True", "True"]
    from appell import RobotSpec, build_system, builtin_robots, derive, load_robot
    assert derive is appell.symbolic.model.derive and "amigobot" in builtin_robots()
    assert RobotSpec.__module__ == "appell.robots.parts" and callable(build_system)
    assert load_robot is appell.robots.load_robot
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        appell.nothing                  # noqa: B018  (the attribute access is the test)


@pytest.mark.parametrize("script", [
    "import appell; print(appell.robots.spec.MAX_FILE_BYTES, appell.symbolic.model.derive)",
    "import appell.robots as r; print(r.spec.load_robot, r.build.build_system)",
    "from appell import *; print(load_robot, RobotSpec, DynamicModel, build_system)",
])
def test_what_import_appell_gave_is_still_there(script):
    """``import appell`` used to import the robots and symbolic packages with the API:
    their modules are attributes as before, imported when first asked for."""
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.count("<function") >= 2 or "1048576" in result.stdout


# -- argument errors come before the derivation --------------------------------------------

@pytest.fixture
def no_derivation(monkeypatch):
    """A derivation fails the test: every argument must have been checked before it."""
    def derive(*args, **kwargs):
        raise AssertionError("derived before the arguments were checked")
    monkeypatch.setattr(appell, "derive", derive)
    monkeypatch.setattr(appell.symbolic.model, "derive", derive)


def _table(tmp_path, text: str) -> str:
    path = tmp_path / "table.csv"
    path.write_text(text, encoding="utf-8")
    return str(path)


@pytest.mark.parametrize("argv, message", [
    (("simulate", "--torques", "0,0", "--initial", "nope=1"),
     "--initial: 'nope' is not a coordinate or independent speed of amigobot (x_A, y_A, "
     "beta, alpha1, alpha2; alpha1_dot, alpha2_dot)"),
    (("simulate", "--torques", "0,0", "--initial", "beta"), "--initial: 'beta' is not NAME=VALUE"),
    (("simulate", "--torques", "TABLE"), "missing column(s) M2 (found: t, M1)"),
    (("simulate", "--torques", "0,0", "--wheel-slip", "--brake", "alpha1,wheel"),
     "--brake: 'wheel' is not a coordinate of amigobot"),
    (("simulate", "--torques", "0,0", "--batch", "3", "--draw", "m1"),
     "--draw names what --vary draws: give --vary too"),
    (("simulate", "--torques", "0,0", "--batch", "3", "--vary", "0.1", "--draw", "m1,nope"),
     "--draw: nope is not a parameter of amigobot (its parameters: "),
    (("simulate", "--torques", "0,0", "--batch", "3", "--vary", "0.1", "--draw", "N1"),
     "--draw: N1 is a normal load"),
    (("inverse", "--facing", "0.2"), "--facing needs a holonomic base"),
    (("inverse", "--trajectory", "nowhere.csv"), "nowhere.csv"),
    (("track", "--trajectory", "nowhere.csv"), "nowhere.csv"),
    (("track", "--facing", "0.2"), "--facing needs a holonomic base"),
    (("track", "--mismatch", "0.1", "--draw", "nope"), "--draw: nope is not a parameter"),
    (("study", "--scheduler", "single", "--samples", "1", "--facing", "0.2"),
     "--facing needs a holonomic base"),
    (("study", "--scheduler", "single", "--samples", "1", "--mismatch", "0.1", "--draw",
      "nope"), "--draw: nope is not a parameter"),
    (("derive", "--output", "model.pdf"), "--output"),
    (("derive", "--format", "json", "--output", "model.txt"), "the extension says text"),
    (("verify", "nowhere.toml"), "nowhere.toml: no such file"),
])
def test_argument_errors_come_before_the_derivation(argv, message, no_derivation, tmp_path,
                                                    capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    table = _table(tmp_path, "t,M1\n0,0.1\n1,0.2\n")      # M2 missing
    code = main([table if a == "TABLE" else a for a in argv])
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.startswith("appell: error: ") and message in err, err
    assert "derived before" not in err


def test_the_early_names_are_the_models(derived):
    """The start values and --draw are checked by the robot file's names before the
    derivation: the names the model then has."""
    from appell.motion import speed_names
    from appell.simulate.batch import check_draw, chosen_parameters
    for name in ("amigobot", "amigobot_castor"):
        spec, model = appell.load_robot(name), derived(name)
        assert speed_names(spec) == tuple(str(u) for u in model.u)
        assert spec.coordinate_names == tuple(str(q) for q in model.q)
        loads = [s.normal_load.name for s in model.system.supports]
        for text in ("nope", loads[0], ",".join(list(spec.parameters)[:2])):
            try:
                chosen_parameters(model, text)
                refused = None
            except appell.AppellError as exc:
                refused = str(exc)
            try:
                check_draw(spec, text)
                early = None
            except appell.AppellError as exc:
                early = str(exc)
            assert early == refused
