"""The checks that read the robot file again (appell.verify.file_checks): every built-in
passes them, and each one sees the kind of error issue 23 found (a figure the build
drops, a weight the statics leave out, a mass matrix short of a body's term)."""
from __future__ import annotations

import dataclasses
import subprocess
import sys
import tomllib
from importlib.resources import files

import pytest
import sympy as sp

import appell
from appell.verify import file_checks as fc


def _doc(name: str) -> dict:
    """The built-in's TOML read here with tomllib, not through appell's reader."""
    return tomllib.loads((files("appell.robots") / "data" / f"{name}.toml").read_text())


def _without(system, body: str):
    """The system as a build that dropped ``body`` (and its weight) would make it."""
    return dataclasses.replace(system, bodies=tuple(b for b in system.bodies if b.name != body),
                               loads=tuple(f for f in system.loads if f.body != body))


@pytest.mark.parametrize("robot", appell.builtin_robots())
def test_every_builtin_passes_the_file_checks(derived, robot):
    """Issue 23: the car failed the first and third (its steering knuckles' If dropped),
    the tricycle the second (its fork's 0.3 kg missing from the normal loads)."""
    model, doc = derived(robot), _doc(robot)
    for check in (fc.parameter_coverage(model.system, doc), fc.statics_balance(model.system, doc),
                  fc.kinetic_energy_agrees(model, doc)):
        assert check[0], check[1]


def test_the_document_is_the_file_and_none_for_a_spec_changed_after_loading():
    spec = appell.load_robot("car")
    assert fc.document_of(spec) == _doc("car")
    changed = dataclasses.replace(spec, wheels=spec.wheels[:1] + spec.wheels[1:][::-1])
    assert fc.document_of(changed) is None        # the file no longer describes it


def test_coverage_names_the_key_whose_figure_the_build_dropped(derived):
    system, doc = derived("tricycle").system, _doc("tricycle")
    ok, detail = fc.parameter_coverage(_without(system, "fork_F"), doc)
    assert not ok
    assert "wheel[0].fork_mass = 'mf' names mf" in detail
    assert "wheel[0].fork_yaw_inertia = 'If' names If" in detail


def test_coverage_names_a_parameter_no_key_uses(derived):
    doc = _doc("amigobot")
    doc["parameters"]["spare"] = {"value": 1.0, "unit": "kg", "description": "x", "source": "y"}
    ok, detail = fc.parameter_coverage(derived("amigobot").system, doc)
    assert not ok and detail.startswith("parameters.spare: defined, but no key")


def test_coverage_accepts_parameters_only_limits_or_a_motor_s_electrics_use(derived):
    doc = _doc("pioneer3dx")
    doc["parameters"]["vmax"] = {"value": 1.0, "unit": "m/s", "description": "x", "source": "y"}
    doc.setdefault("limits", {})["max_speed"] = "vmax"
    motor = next(w["motor"] for w in doc["wheel"] if "motor" in w)
    assert fc.parameter_coverage(derived("pioneer3dx").system, doc)[0]
    assert isinstance(motor["resistance"], str)      # a parameter that only the motor uses


def test_statics_names_the_body_whose_weight_the_loads_leave_out(derived):
    system, doc = derived("amigobot_castor").system, _doc("amigobot_castor")
    fork = next(b.name for b in system.bodies if b.name.startswith("fork_"))
    ok, detail = fc.statics_balance(_without(system, fork), doc)
    assert not ok             # the loads still carry the fork the model no longer has
    assert "the bodies weigh" in detail


def test_statics_sees_loads_that_balance_the_weight_but_not_its_moment(derived):
    system = derived("amigobot").system
    loads = [p for p in system.parameters if p.name in ("N1", "N2")]
    assert len(loads) == 2
    shifted = {loads[0].name: loads[0].value + 1.0, loads[1].name: loads[1].value - 1.0}
    parameters = tuple(dataclasses.replace(p, value=shifted.get(p.name, p.value))
                       for p in system.parameters)
    ok, detail = fc.statics_balance(dataclasses.replace(system, parameters=parameters))
    assert not ok and "moment" in detail
    assert fc.statics_balance(system)[0]


def test_kinetic_energy_names_the_term_m_lacks(derived):
    model, doc = derived("tricycle"), _doc("tricycle")
    If = model.parameters["If"].symbol
    short = dataclasses.replace(model, M=model.M.xreplace({If: 0}))
    ok, detail = fc.kinetic_energy_agrees(short, doc)
    assert not ok and detail.startswith("wheel[0].fork_yaw_inertia: its term")


@pytest.mark.parametrize("robot", ["amigobot_castor", "kiwi3", "tractor_trailer"])
def test_kinetic_energy_sees_a_one_percent_error_in_m(derived, robot):
    model = derived(robot)
    M = sp.Matrix(model.M)
    M[0, 0] *= sp.Rational(101, 100)
    ok, _ = fc.kinetic_energy_agrees(dataclasses.replace(model, M=M), _doc(robot))
    assert not ok


def test_the_file_s_kinetic_energy_of_amigobot_turning_in_place():
    """Turning on the spot at w: the chassis (centre of mass l2 behind A) has
    1/2 (Iz3 + m3 l2^2) w^2; each wheel, l1 from A, 1/2 m1 (l1 w)^2 + 1/2 Iz1 (l1 w / r)^2
    (its spin) + 1/2 Ix1 w^2 (its yaw, a diametral axis)."""
    doc = _doc("amigobot")
    assert (doc["chassis"]["center_of_mass"], doc["wheel"][0]["position"]) == (["-l2", 0],
                                                                              [0, "-l1"])
    v = {k: p["value"] for k, p in doc["parameters"].items()}
    w = 0.7
    spin = v["l1"] * w / v["r"]
    q = dict.fromkeys(["x_A", "y_A", "beta", "alpha1", "alpha2"], 0.3)
    qd = {"x_A": 0.0, "y_A": 0.0, "beta": w, "alpha1": -spin, "alpha2": spin}
    terms = fc.file_kinetic_energy(doc, v, q, qd)
    expected = (v["Iz3"] + v["m3"] * v["l2"] ** 2) * w**2 / 2 + 2 * (
        v["m1"] * (v["l1"] * w) ** 2 / 2 + v["Iz1"] * spin**2 / 2 + v["Ix1"] * w**2 / 2)
    assert sum(t for _, t in terms) == pytest.approx(expected, rel=1e-12)


def test_verify_prints_one_line_naming_the_key(tmp_path):
    text = (files("appell.robots") / "data" / "amigobot.toml").read_text()
    text = text.replace("[parameters]\n", '[parameters]\nspare = { value = 1.0, unit = "kg", '
                        'description = "left over", source = "test" }\n', 1)
    path = tmp_path / "spare.toml"
    path.write_text(text)
    result = subprocess.run([sys.executable, "-m", "appell.cli", "verify", str(path)],
                            capture_output=True, text=True)
    assert result.returncode == 1 and "Traceback" not in result.stderr
    failing = [line for line in result.stdout.splitlines() if line.lstrip().startswith("FAIL")]
    assert len(failing) == 1 and "parameters.spare: defined, but no key" in failing[0]
