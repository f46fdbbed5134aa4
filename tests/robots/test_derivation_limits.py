"""Derivations that never end (issue 22, item 8): refused, quickly, at the key.

Short expressions in a robot file used to run ``appell derive`` past 120 s or out of
memory (a wheel turned by 1e-9 rad, sqrt nested 20 deep, 64 radicals in a mass...).
Each is now refused with one line naming the key: at parse time where one value is the
cause (appell.robots.expressions, appell.robots.spec), else by the derivation's work
budget (appell.symbolic.budget), which bounds what goes down SymPy's general route.

* every hostile file of the issue, as a real ``appell derive`` process: exit status 2,
  one line naming the key, no traceback, within a ceiling only a hang can reach;
* the budget alone (the parse-time check stepped around): it stops the derivation of a
  wheel turned by 1e-9 rad at that wheel's key; MemoryError becomes the same one line;
* the built-in robots and a tractor with trailers: their measured use of the budget and
  of the parse-time bounds stays far below the bounds (a change that nears them fails).
"""
from __future__ import annotations

import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest
import sympy as sp

import appell
from appell.examples import tractor_with_trailers
from appell.robots import expressions as ex
from appell.robots.build import expression_keys
from appell.symbolic import budget as bd
from appell.symbolic.simplify import tidy

CORPUS = Path(__file__).resolve().parents[1] / "corpus" / "robots"
#: The files of the issue (tests/corpus/robots), each with the key its refusal names.
ISSUE_FILES = {
    "hang_orientation_tiny": "wheel[0].orientation",
    "hang_orientation_tiny_radical": "wheel[0].orientation",
    "hang_orientation_sine_of_radicals": "wheel[0].orientation",
    "hang_radius_nested_sqrt": "wheel[0].radius",
    "hang_radius_nested_sqrt_40": "wheel[0].radius",
    "hang_radius_nested_radicals": "wheel[0].radius",
    "hang_trail_sines_of_radicals": "wheel[2].trail",
    "hang_mass_64_radicals": "chassis.mass",
    "hang_swedish_irrational_angles": "wheel[0].orientation",
}
CEILING = 90          # seconds: each took over 120 s before; no load makes a refusal this slow
MARGIN = 10           # the built-ins must stay this many times below every bound


@pytest.mark.parametrize("name", sorted(ISSUE_FILES))
def test_the_issue_files_are_refused_at_their_key(name, tmp_path):
    path = CORPUS / f"{name}.toml"
    result = subprocess.run([sys.executable, "-m", "appell.cli", "derive", str(path)],
                            cwd=tmp_path, capture_output=True, text=True, timeout=CEILING,
                            stdin=subprocess.DEVNULL)
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    assert result.stderr.count("\n") == 1, result.stderr
    assert result.stderr.startswith(f"appell: error: {path}: {ISSUE_FILES[name]}: "), \
        result.stderr
    assert "[parameters]" in result.stderr or "fraction p/q" in result.stderr   # the hint
    assert result.stdout == ""


def _amigobot_turned(angle: sp.Expr) -> appell.RobotSpec:
    """amigobot with its first wheel turned by ``angle``, past the loader's checks (as a
    combination that no single value's check sees would be)."""
    spec = appell.load_robot("amigobot")
    first = replace(spec.wheels[0], orientation=angle)
    return replace(spec, wheels=(first, *spec.wheels[1:]))


def test_the_budget_alone_stops_a_tiny_angle_at_its_key():
    spec = _amigobot_turned(sp.Rational(1, 10**9))
    with bd.budget(bounded=False) as usage:
        with pytest.raises(appell.RobotFileError) as info:
            appell.derive(spec)
    err = info.value
    assert err.key == "wheel[0].orientation", str(err)
    assert "outgrew its bounds" in err.reason and "[parameters]" in err.reason
    assert "\n" not in str(err)
    # stopped at the first expression past a bound, not after the work was done
    assert usage.peak_terms > bd.MAX_TERMS or usage.peak_nodes > bd.MAX_NODES
    assert usage.total_nodes <= bd.MAX_TOTAL_NODES + bd.MAX_NODES


@pytest.mark.slow
def test_the_budget_measures_before_it_expands():
    s, c = sp.sin(sp.Rational(1, 10**9)), sp.cos(sp.Rational(1, 10**9))
    x, y = sp.symbols("x y")
    base = x * s + y * c + s * c + x + y + 1                  # six terms
    assert bd.expanded_terms(base**4) == 126                  # C(9, 4)
    with bd.budget() as usage:
        tidy(base**4, readable=False)
    assert usage.peak_terms == 126 and usage.expressions >= 1
    assert bd.expanded_terms(base**30) == 324632              # C(35, 30): never expanded
    with bd.budget(), pytest.raises(bd.DerivationTooLarge, match="324632 terms"):
        tidy(base**30, readable=False)


def test_nothing_is_bounded_outside_a_budget():
    x, y, z = sp.symbols("x y z")
    swelling = (x + y + z + sp.sin(sp.Rational(1, 10**9)) + 1) ** 40   # C(44, 40) terms
    bd.charge(swelling)                                       # a user's own SymPy work
    with bd.budget(bounded=False) as usage:
        bd.charge(swelling)
    assert usage.peak_terms == 135751 > bd.MAX_TERMS
    with bd.budget(), pytest.raises(bd.DerivationTooLarge):
        bd.charge(swelling)


def test_memory_error_is_one_line_not_a_traceback(monkeypatch, capsys):
    from appell.cli import main
    from appell.symbolic import model

    def exhausted(system, structured):
        raise MemoryError
    monkeypatch.setattr(model, "_derive", exhausted)
    monkeypatch.setenv("APPELL_CACHE", "off")      # derived here, not loaded
    with pytest.raises(appell.RobotFileError, match="ran out of memory"):
        appell.derive(appell.load_robot("amigobot"))
    capsys.readouterr()
    assert main(["derive", "amigobot", "--quiet"]) == 2
    out, err = capsys.readouterr()
    assert err.startswith("appell: error: ") and err.count("\n") == 1, err
    assert "ran out of memory" in err and "Traceback" not in err
    assert main(["derive", "amigobot"]) == 2          # the stage that failed, then the error
    stage, error = capsys.readouterr().err.splitlines()
    assert stage == "appell: deriving amigobot… failed" and error.startswith("appell: error: ")


def test_every_key_that_enters_the_model_is_listed():
    spec = appell.load_robot("amigobot_castor")
    keys = dict(expression_keys(spec))
    assert keys["wheel[2].trail"] == spec.wheels[2].trail
    assert keys["wheel[2].pivot[0]"] == spec.wheels[2].position[0]
    assert keys["chassis.center_of_mass[0]"] == spec.chassis.center_of_mass[0]
    assert {"chassis.mass", "wheel[0].radius", "wheel[1].orientation"} <= keys.keys()


# ----------------------------------------------------------------------------
# The built-ins stay far below every bound

_ROBOTS = appell.builtin_robots()


@pytest.fixture(scope="module")
def usage_of_builtins():
    from appell.symbolic.simplify import clear_caches
    out = {}
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("APPELL_CACHE", "off")   # derived, not loaded from the suite's model cache
        for name in _ROBOTS:
            clear_caches()         # measured cold: a derivation earlier in the run is cached
            with bd.budget(bounded=False) as usage:
                appell.derive(appell.load_robot(name))
            out[name] = usage
    return out


def test_the_builtins_are_all_measured(usage_of_builtins):
    assert set(usage_of_builtins) == {"amigobot", "pioneer3dx", "amigobot_castor", "mecanum4",
                                      "kiwi3", "tricycle", "car", "tractor_trailer"}
    # kiwi3's sqrt(3) takes the general route: the measure is not vacuous
    assert usage_of_builtins["kiwi3"].expressions > 0


@pytest.mark.parametrize("name", _ROBOTS)
def test_the_builtins_use_a_small_part_of_the_budget(usage_of_builtins, name):
    usage = usage_of_builtins[name]
    assert usage.peak_nodes * MARGIN <= bd.MAX_NODES, usage
    assert usage.peak_terms * MARGIN <= bd.MAX_TERMS, usage
    assert usage.total_nodes * MARGIN <= bd.MAX_TOTAL_NODES, usage
    # kiwi3's one sqrt(3): small integers leave no tenfold margin, threefold is kept
    assert usage.peak_constants * 3 <= bd.MAX_CONSTANTS, usage


def test_a_tractor_with_trailers_stays_in_the_ring():
    """Trailers are polynomial in sines and cosines of the headings: nothing of theirs
    takes the general route, however many (the derivation of ten takes minutes, so two
    stand for them here; BENCHMARKS.md has the measure up to ten)."""
    with bd.budget(bounded=False) as usage:
        appell.derive(tractor_with_trailers(2))
    assert usage.expressions == 0


@pytest.mark.parametrize("name", _ROBOTS)
def test_the_builtins_keys_are_within_the_parse_bounds(name):
    spec = appell.load_robot(name)
    for key, e in expression_keys(spec):
        assert len(ex.irrationals(e)) * 2 <= ex.MAX_IRRATIONALS, key
        assert ex.irrational_nesting(e) * 2 <= ex.MAX_IRRATIONAL_NESTING, key


def _amigobot_file(tmp_path, first: str, second: str, extra: str = "") -> Path:
    from importlib.resources import files
    text = (files("appell.robots") / "data" / "amigobot.toml").read_text()
    text = text.replace('position = [0, "-l1"]', f'position = [0, "-l1"]\norientation = {first}')
    text = text.replace('position = [0, "l1"]', f'position = [0, "l1"]\norientation = {second}')
    text = text.replace("[parameters]\n", f"[parameters]\n{extra}")
    path = tmp_path / "robot.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("angle", ['"pi/6"', '"atan(sqrt(5))"', '"-pi/2"', "0"])
def test_an_angle_with_exact_sine_and_cosine_is_accepted(tmp_path, angle):
    spec = appell.load_robot(_amigobot_file(tmp_path, angle, angle))
    assert not sp.sin(spec.wheels[0].orientation).has(sp.sin)


def test_an_angle_as_a_parameter_is_accepted(tmp_path):
    extra = 'theta = { value = 1e-9, unit = "rad", description = "toe", source = "test" }\n'
    spec = appell.load_robot(_amigobot_file(tmp_path, '"theta"', '"theta"', extra))
    assert spec.wheels[1].orientation == spec.parameters["theta"].symbol


@pytest.mark.parametrize("angle", ["0.3", '"1e-9"', '"pi/7"', '"1 + sqrt(2)"'])
def test_a_number_angle_with_inexact_sine_is_refused_at_its_key(tmp_path, angle):
    with pytest.raises(appell.RobotFileError) as info:
        appell.load_robot(_amigobot_file(tmp_path, "0", angle))
    assert info.value.key == "wheel[1].orientation"
    assert 'orientation = "theta"' in info.value.reason


def test_the_documented_limits_are_the_code_s():
    doc = Path(__file__).resolve().parents[2] / "docs" / "robot-file.md"
    if not doc.exists():
        pytest.skip("docs/robot-file.md is not next to the tests")
    text = doc.read_text(encoding="utf-8")
    for fragment in (f"at most {ex.MAX_IRRATIONALS} distinct in one expression",
                     f"nested at most {ex.MAX_IRRATIONAL_NESTING} deep",
                     f"q ≤ {ex.MAX_EXPONENT_DENOMINATOR}",
                     f"{bd.MAX_NODES} nodes or terms", f"{bd.MAX_CONSTANTS} distinct irrational",
                     f"{bd.MAX_TOTAL_NODES / 1e6:.1f} million nodes"):
        assert fragment in text, fragment
    assert bd.MAX_NODES == bd.MAX_TERMS
