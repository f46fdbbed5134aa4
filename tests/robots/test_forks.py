"""Forks of steered and castor wheels (issue 23): a fork given only its yaw inertia is a
body of the model, and every swivelling wheel's fork mass is in the statics.  The car's
mass matrix against a Lagrange derivation written here from its rolling constraints, its
steering response against the closed form, the tricycle's normal loads against its
statics from the file's figures."""
from __future__ import annotations

import tomllib
from importlib.resources import files

import numpy as np
import pytest
import sympy as sp

import appell
from appell.numeric import compile_model
from appell.robots.build import normal_load_parameters
from appell.simulate import simulate


def _text(name: str) -> str:
    return (files("appell.robots") / "data" / f"{name}.toml").read_text()


@pytest.mark.slow
def test_the_car_mass_matrix_is_lagrange_s_with_the_steering_knuckles(derived):
    """The bicycle model's kinetic energy, its dependent speeds solved here from the
    rolling constraints: the chassis (centre of mass xb ahead of A), the front axle's
    wheels (mass 2 mw at the front contact, spin 2 Is, yaw 2 Id), the knuckles (yaw If
    about the steering axis, their mass in mb as car.toml says) and the rear wheels.
    M = the Hessian of T in the independent speeds (phiF-dot, delta-dot)."""
    model = derived("car")
    p = {k: v.symbol for k, v in model.parameters.items()}
    r, L, b, xb = p["r"], p["L"], p["b"], p["xb"]
    beta, delta = sp.symbols("beta delta", real=True)
    wF, dd, xd, yd, bd, wR, wL = sp.symbols("wF dd xd yd bd wR wL", real=True)
    e, n = sp.Matrix([sp.cos(beta), sp.sin(beta)]), sp.Matrix([-sp.sin(beta), sp.cos(beta)])
    vA = sp.Matrix([xd, yd])
    vel = lambda dx, dy: vA + bd * (-dy * e + dx * n)        # of the chassis point (dx, dy)
    heading = sp.Matrix([sp.cos(beta + delta), sp.sin(beta + delta)])
    rolling = [*(vel(L, 0) - r * wF * heading)]               # the front wheel rolls on
    rolling += [vel(0, 0).dot(n)]                              # the rear axle slides not
    rolling += [vel(0, -b).dot(e) - r * wR, vel(0, b).dot(e) - r * wL]
    dependent = sp.solve(rolling, [xd, yd, bd, wR, wL], dict=True)[0]
    speed2 = lambda v: v.dot(v)
    T = (p["mb"] * speed2(vel(xb, 0)) + p["Ib"] * bd**2
         + 2 * p["mw"] * speed2(vel(L, 0)) + 2 * p["Is"] * wF**2 + 2 * p["Id"] * (bd + dd)**2
         + p["If"] * (bd + dd)**2
         + p["mw"] * (speed2(vel(0, -b)) + speed2(vel(0, b)))
         + p["Is"] * (wR**2 + wL**2) + 2 * p["Id"] * bd**2) / 2
    T = T.subs(dependent)
    M = sp.hessian(T, (wF, dd))
    q = {s.name: s for s in model.q}
    M = M.xreplace({beta: q["beta"], delta: q["delta"]})
    assert sp.simplify(model.M - M) == sp.zeros(2, 2)
    values = model.system.values
    assert float(model.M[1, 1].xreplace(values)) == pytest.approx(3.26e-4, rel=1e-12)


def test_a_steering_torque_turns_the_car_against_its_knuckles_too(derived):
    """From rest, tauS alone with the drive held by rolling resistance (stick-slip): the
    steering's inertia is 2 Id + If, so delta = tauS t^2 / (2 (2 Id + If)): 0.0613 rad
    after 0.2 s at 1 mN m (0.159 rad when the knuckles were dropped)."""
    model = derived("car")
    c = compile_model(model)
    values = {k: v.value for k, v in model.parameters.items()}
    assert [s.name for s in model.inputs] == ["tauR", "tauL", "tauS"]
    run = simulate(c, np.zeros(c.n), np.zeros(len(model.u)), np.array([0.0, 0.0, 1e-3]), 0.2)
    delta = run.q[-1, list(c.coordinate_names).index("delta")]
    inertia = 2 * values["Id"] + values["If"]
    assert delta == pytest.approx(1e-3 * 0.2**2 / (2 * inertia), rel=1e-6)
    assert delta == pytest.approx(0.0613, abs=1e-4)


def test_the_tricycle_s_normal_loads_carry_its_fork():
    """Moments about the rear axle (at A, x = 0), every mass over its contact or centre:
    NF L = g (mb xb + (mw + mf) L); the rear wheels share the rest equally."""
    v = {k: t["value"] for k, t in tomllib.loads(_text("tricycle"))["parameters"].items()}
    g = 9.80665
    weight = g * (v["mb"] + 3 * v["mw"] + v["mf"])
    NF = g * (v["mb"] * v["xb"] + (v["mw"] + v["mf"]) * v["L"]) / v["L"]
    loads = {p.name: p.value for p in normal_load_parameters(appell.load_robot("tricycle"))}
    assert loads["NF"] == pytest.approx(NF, rel=1e-12) and NF == pytest.approx(20.10, abs=0.01)
    assert loads["NR"] == pytest.approx((weight - NF) / 2, rel=1e-12) == loads["NL"]
    assert sum(loads.values()) == pytest.approx(weight, rel=1e-12)


def test_a_castor_fork_given_only_its_yaw_inertia_is_a_body(tmp_path):
    """amigobot_castor without its fork_mass: the fork is still a body, of mass 0 (its mass
    in the chassis), whose Izf the castor's swivel feels; and a fork whose figures are both
    the number 0 is none."""
    text = _text("amigobot_castor")
    assert text.count('fork_mass = "mf"\n') == 1
    path = tmp_path / "inertia_only.toml"
    path.write_text(text.replace('fork_mass = "mf"\n', ""))
    spec = appell.load_robot(path)
    system = appell.build_system(spec)
    fork = system.body("fork_3")
    assert fork.mass == 0 and fork.inertia[2, 2] == spec.parameters["Izf"].symbol
    assert not any(getattr(f, "body", None) == "fork_3" for f in system.loads)   # no weight
    assert spec.parameters["Izf"].symbol in appell.derive(spec).M.free_symbols
    bare = tmp_path / "no_fork.toml"
    bare.write_text(text.replace('fork_mass = "mf"\n', "").replace('fork_yaw_inertia = "Izf"\n',
                                                                    "fork_yaw_inertia = 0\n"))
    assert not any(b.name.startswith("fork_")
                   for b in appell.build_system(appell.load_robot(bare)).bodies)
