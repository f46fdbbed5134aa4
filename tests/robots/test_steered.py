"""Centred steerable wheels: the tricycle and the car-like robot against the textbook
kinematics, energy conservation, Campion's types, and both verifications."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import sympy as sp

import appell
from appell.numeric import compile_model
from appell.robots.mobility import mobility
from appell.simulate import simulate
from appell.verify.kane import kane_comparison
from appell.verify.report import verify_model, verify_robot


@pytest.mark.parametrize("name, wheel", [("tricycle", "phiF"), ("car", "phiF")])
def test_the_kinematics_are_the_bicycle_model(derived, name, wheel):
    """Rear-axle speed v = r w_F cos(delta), yaw rate v tan(delta) / L, and each rear
    wheel at v +- b w (e.g. Siegwart and Nourbakhsh, Autonomous Mobile Robots, sec. 3.3),
    derived here from the wheels' rolling constraints alone."""
    model = derived(name)
    c = model.system.coords
    p = {k: v.symbol for k, v in model.parameters.items()}
    beta, delta = c.q[c.index("beta")], c.q[c.index("delta")]
    wF, d_dot = model.u
    qdot = model.D * sp.Matrix(model.u)
    v = p["r"] * wF * sp.cos(delta)
    w = p["r"] * wF * sp.sin(delta) / p["L"]
    expected = {"x_A": v * sp.cos(beta), "y_A": v * sp.sin(beta), "beta": w, "delta": d_dot,
                "phiR": (v + p["b"] * w) / p["r"], "phiL": (v - p["b"] * w) / p["r"]}
    for coord, value in expected.items():
        assert sp.simplify(qdot[c.index(coord)] - value) == 0, coord


def test_campion_types_with_steered_wheels(tmp_path):
    assert mobility(appell.load_robot("tricycle")).type == (1, 1)
    assert mobility(appell.load_robot("car")).type == (1, 1)
    from importlib.resources import files
    base = (files("appell.robots") / "data" / "tricycle.toml").read_text()
    # the rear axle's two fixed wheels made steered: no fixed wheel left, three steered
    # wheels at generic angles fix the centre of rotation only: type (1,2)
    text = base.replace('name = "R"\n', 'name = "R"\ntype = "steered"\nsteering = "dR"\n', 1)
    text = text.replace('name = "L"\n', 'name = "L"\ntype = "steered"\nsteering = "dL"\n', 1)
    path = tmp_path / "three_steered.toml"
    path.write_text(text)
    assert mobility(appell.load_robot(path)).type == (1, 2)


@pytest.mark.parametrize("name", ["tricycle", "car"])
def test_lagrange_and_kane_agree(name):
    report = verify_robot(appell.load_robot(name))
    assert report.ok, report.text()
    kane = next(c for c in report.checks if c.name.startswith("SymPy KanesMethod"))
    assert "eliminated in numbers" in kane.detail        # Kane's output is too big to simplify


def test_kanes_numeric_comparison_sees_a_wrong_model(derived):
    model = derived("tricycle")
    spec = appell.load_robot("tricycle")
    assert kane_comparison(model, spec, points=3)[0]
    M = sp.Matrix(model.M)
    M[1, 1] *= sp.Rational(101, 100)
    assert not kane_comparison(dataclasses.replace(model, M=M), spec, points=3)[0]


@pytest.mark.parametrize("name", ["tricycle", "car"])
def test_coasting_with_a_free_steering_keeps_the_energy_and_the_constraints(derived, name):
    """No torque, no rolling resistance: the kinetic energy stays to 1e-12 over 10 s, the
    rear axle never moves sideways, and the yaw rate is v tan(delta) / L throughout."""
    c = compile_model(derived(name)).with_parameters(f=0.0)
    q0 = np.zeros(c.n)
    names = list(c.coordinate_names)
    q0[names.index("delta")] = 0.3
    run = simulate(c, q0, np.array([8.0, 0.4]), np.zeros(c.k), 10.0, friction="sign",
                   rtol=1e-13, atol=1e-14)
    T = np.array([0.5 * u @ c.mass_matrix(q) @ u for q, u in zip(run.q, run.u)])
    np.testing.assert_allclose(T, T[0], rtol=1e-12)
    L = c.parameters["L"]
    ix, iy, ib, id_ = (names.index(k) for k in ("x_A", "y_A", "beta", "delta"))
    for q, u in zip(run.q[::50], run.u[::50]):
        qd = c.qdot(q, u)
        b = q[ib]
        forward = qd[ix] * np.cos(b) + qd[iy] * np.sin(b)
        assert abs(-qd[ix] * np.sin(b) + qd[iy] * np.cos(b)) < 1e-12
        assert qd[ib] == pytest.approx(forward * np.tan(q[id_]) / L, abs=1e-12)
    assert np.ptp(run.q[:, ib]) > 1.0                    # it really turned


def test_inverse_dynamics_chooses_the_steering_a_path_needs(derived):
    """On a circle of radius R the steering is atan(L / R) (the bicycle model), its rate
    zero once turning; the torques, fed forward, give the path's accelerations back."""
    from appell.inverse.dynamics import inverse_path
    from appell.paths import circle
    c = compile_model(derived("tricycle"))
    path = circle(radius=0.5, speed=0.2, duration=4.0)
    run = inverse_path(c, path, dt=0.01)
    delta = run.q[:, list(c.coordinate_names).index("delta")]
    np.testing.assert_allclose(delta, np.arctan(c.parameters["L"] / 0.5), rtol=1e-9)
    np.testing.assert_allclose(run.u[:, 1], 0.0, atol=1e-9)          # steering rate
    for i in (10, 200, 390):
        np.testing.assert_allclose(c.forward_dynamics(run.q[i], run.u[i], run.tau[i])[1],
                                   run.udot[i], atol=1e-8)


@pytest.mark.parametrize("name, controller", [("car", "computed-torque"),
                                              ("tricycle", "adaptive")])
def test_tracking_steers_onto_the_path(name, controller):
    """From 5 cm and 0.1 rad off, the controller steers onto the figure-eight: the pose
    error falls below a millimetre and the steering angle settles on the reference's
    (the angle at which the path's turn rate is feasible); with 20 % wrong inertial
    masses and inertias for the adaptive law (the centre-of-mass offsets, which --mismatch
    also draws by default, move the normal loads, which the law does not adapt: 1.04 mm)."""
    from appell.control.tracking import tracking_experiment
    from appell.simulate.batch import inertial_parameters
    mismatch = 0.2 if controller == "adaptive" else 0.0
    draw = [n for n in inertial_parameters(appell.derive(name)) if n[0] in "mI"]
    exp = tracking_experiment(name, "figure8", controller, duration=12.0, mismatch=mismatch,
                              draw=draw)
    assert exp.metrics["rms_position_error_m"] < 1e-3
    motion, ref = exp.result.motion, exp.reference
    i = motion.q_names.index("delta")
    late = ref.t > 8.0
    np.testing.assert_allclose(motion.q[late, i], ref.q[late, i], atol=0.02)    # ~1 degree
    assert np.ptp(ref.q[:, i]) > 0.2                       # it really steered both ways


def _driven_castor_robot(tmp_path):
    """amigobot_castor with its two drive wheels made driven castors: each spin driven and
    each swivel turned by a steering torque (a powered-castor base, type (3,0))."""
    from importlib.resources import files
    text = (files("appell.robots") / "data" / "amigobot_castor.toml").read_text()
    for k in ("1", "2"):
        side = "-l1" if k == "1" else "l1"
        text = text.replace(
            f'name = "{k}"\ntype = "fixed"\nposition = [0, "{side}"]\n',
            f'name = "{k}"\ntype = "castor"\npivot = ["d", "{side}"]\ntrail = "d"\n'
            f'swivel = "psi{k}"\nsteering_torque = "S{k}"\nfork_mass = "mf"\n'
            f'fork_yaw_inertia = "Izf"\n', 1)
    text = text.replace('independent_speeds = ["alpha1", "alpha2"]',
                        'independent_speeds = ["x_A", "y_A", "beta"]', 1)
    path = tmp_path / "driven_castors.toml"
    path.write_text(text)
    return appell.load_robot(path)


@pytest.mark.slow
def test_driven_castors_make_a_holonomic_base(tmp_path):
    spec = _driven_castor_robot(tmp_path)
    assert mobility(spec).type == (3, 0)
    assert spec.input_names == ("M1", "M2", "S1", "S2")
    model = appell.derive(spec)
    report = verify_model(model, spec)
    assert report.ok, report.text()
    c = compile_model(model).with_parameters(f1=0.0, f2=0.0, fc=0.0)
    # coasting sideways while turning: no work, so the kinetic energy stays
    q0 = np.zeros(c.n)
    q0[list(c.coordinate_names).index("psi1")] = 1.2
    run = simulate(c, q0, np.array([0.1, 0.2, 0.5]), np.zeros(c.k), 5.0, friction="sign",
                   rtol=1e-13, atol=1e-14)
    T = np.array([0.5 * u @ c.mass_matrix(q) @ u for q, u in zip(run.q, run.u)])
    np.testing.assert_allclose(T, T[0], rtol=1e-11)
    # four inputs for three speeds: the least-norm torques give the accelerations back
    q, u, udot = run.q[10], run.u[10], np.array([0.3, -0.2, 0.5])
    np.testing.assert_allclose(c.forward_dynamics(q, u, c.inverse_dynamics(q, u, udot))[1],
                               udot, atol=1e-9)
