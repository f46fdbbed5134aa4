"""A robot on a slope: gravity's share of F, the holding torque, normal loads, slip."""
import math

import numpy as np
import pytest
import sympy as sp

import appell
from appell.contact import contact_forces, slip_report
from appell.errors import RobotFileError
from appell.numeric import compile_model
from appell.robots.spec import with_slope
from appell.simulate import SimulationResult, simulate


@pytest.fixture(scope="module")
def sloped():
    spec = with_slope(appell.load_robot("amigobot"), 0.1)
    model = appell.derive(spec)
    return spec, model, compile_model(model)


def _mass(c):
    p = c.parameters
    return 2 * p["m1"] + p["m3"]


def test_gravitys_share_of_F_is_the_gradient_of_the_potential_energy(sloped):
    """V = g sin(a) sum m_b x_b, the bodies' x by hand (chassis l2 behind A, wheels on the
    axle): F at rest = D^T dV/dq, at random headings."""
    _, model, _ = sloped
    P = {p.name: p.symbol for p in model.parameters.values()}
    x, y, beta = model.q[:3]
    g, a, m1, m3, l2 = P["g"], P["ground_slope"], P["m1"], P["m3"], P["l2"]
    V = g * sp.sin(a) * (m3 * (x - l2 * sp.cos(beta)) + 2 * m1 * x)   # the wheels' x sum to 2x
    dV = sp.Matrix([sp.diff(V, q) for q in model.q])
    rest = {u: 0 for u in model.u}
    F_rest = model.F.xreplace(rest)
    assert sp.simplify(F_rest - model.D.T * dV) == sp.zeros(2, 1)


def test_the_holding_torque_is_m_g_r_sin_a_over_2_per_wheel(sloped):
    _, model, c = sloped
    p = c.parameters
    for heading in (0.0, 0.7, math.pi):
        q = np.array([0.3, -0.2, heading, 0.0, 0.0])
        tau = c.inverse_dynamics(q, np.zeros(2), np.zeros(2))
        lever = p["l2"] * p["m3"] * math.sin(heading) / (p["l1"] * _mass(c))
        expected = _mass(c) * p["g"] * p["r"] * math.sin(0.1) / 2 * (
            math.cos(heading) + np.array([lever, -lever]))
        np.testing.assert_allclose(tau, expected, rtol=1e-12, atol=1e-15)


def test_below_the_holding_slope_the_robot_stays_and_above_it_rolls_down():
    """With the stick-slip law: rolling resistance N f (N = cos(a) of the level load) holds
    the robot while m g r sin(a) / 2 <= N f, i.e. tan a <= 2 N0 f / (m g r)."""
    level = compile_model(appell.derive("amigobot"))
    p = level.parameters
    a_hold = math.atan(2 * p["N1"] * p["f1"] / (_mass(level) * p["g"] * p["r"]))
    for a in (0.5 * a_hold, 2 * a_hold):
        c = compile_model(appell.derive(with_slope(appell.load_robot("amigobot"), a)))
        run = simulate(c, np.zeros(5), np.zeros(2), [0.0, 0.0], 1.0)
        if a < a_hold:
            assert np.all(run.u == 0.0) and np.all(run.q == 0.0)
        else:
            J = (p["m1"] + p["m3"] / 2) * p["r"] ** 2 + p["Iz1"]
            drive = _mass(c) * p["g"] * p["r"] * math.sin(a) / 2
            w_dot = -(drive - c.parameters["N1"] * p["f1"]) / J
            np.testing.assert_allclose(run.u[:, 0], w_dot * run.t, rtol=1e-9, atol=1e-13)
            assert run.q[-1, 0] < 0                       # downhill


def _at_rest(c, heading, samples=3):
    q = np.tile([0.0, 0.0, heading, 0.0, 0.0], (samples, 1))
    tau = np.tile(c.inverse_dynamics(q[0], np.zeros(2), np.zeros(2)), (samples, 1))
    return SimulationResult(np.arange(samples) * 0.1, q, np.zeros((samples, 2)), tau,
                            c.coordinate_names, c.speed_names, c.input_names,
                            udot=np.zeros((samples, 2)))


def test_normal_loads_at_rest_on_the_slope_follow_its_statics():
    """Facing uphill the supports carry cos(a) m g, and the weight's downhill component
    at the centre-of-mass heights moves load to the rear castor: the level statics with
    the centre of mass shifted by -sum m_b z_b tan(a) / m."""
    from appell.robots.statics import support_loads
    a = 0.3
    spec = with_slope(appell.load_robot("amigobot"), a)
    model = appell.derive(spec)
    c = compile_model(model)
    p = c.parameters
    forces = contact_forces(model, c, _at_rest(c, 0.0))
    m = _mass(c)
    z = (p["m3"] * p["h3"] + 2 * p["m1"] * p["r"]) / m
    x_com = -p["m3"] * p["l2"] / m - z * math.tan(a)
    N, _ = support_loads(m * p["g"] * math.cos(a), (x_com, 0.0),
                         [(0, -p["l1"]), (0, p["l1"]), (p["xc"], 0)])
    np.testing.assert_allclose(forces.normal[0], N, rtol=1e-9)
    assert forces.residual < 1e-12


def test_a_slope_too_steep_for_mu_is_reported_as_slip():
    for a, slips in ((0.2, False), (0.55, True)):
        spec = with_slope(appell.load_robot("amigobot"), a)
        model = appell.derive(spec)
        c = compile_model(model)
        report = slip_report(contact_forces(model, c, _at_rest(c, 0.0)))
        assert ("No slip" not in report) == slips, report


def test_ground_slope_in_a_robot_file_and_its_errors():
    import copy
    from appell.robots import parse_robot
    import tomllib
    from importlib import resources
    raw = tomllib.loads((resources.files("appell.robots") / "data" / "amigobot.toml")
                        .read_text())
    sloped = copy.deepcopy(raw)
    sloped["parameters"]["a"] = {"value": 0.1, "unit": "rad", "description": "slope",
                                 "source": "test"}
    sloped["ground"] = {"slope": "a"}
    spec = parse_robot(sloped, "s.toml")
    N_level = parse_robot(raw, "l.toml")
    from appell.robots.build import normal_load_parameters
    ratio = [x.value / y.value for x, y in zip(normal_load_parameters(spec),
                                                 normal_load_parameters(N_level))]
    np.testing.assert_allclose(ratio, math.cos(0.1), rtol=1e-12)
    for ground, message in (({"slope": 1.5}, "steeper than"), ({"slope": 0.1, "tilt": 0.1}, "unknown key")):
        bad = copy.deepcopy(raw)
        bad["ground"] = ground
        with pytest.raises(RobotFileError, match=message) as err:
            parse_robot(bad, "b.toml")
        assert "ground." in str(err.value)
    with pytest.raises(RobotFileError, match="not a finite angle"):
        with_slope(appell.load_robot("amigobot"), 2.0)


def test_cli_slope(tmp_path, capsys):
    from appell.cli import main
    assert main(["simulate", "--slope", "0.2", "--torques", "0,0", "--duration", "1",
                 "-o", str(tmp_path / "r.csv")]) == 0
    rows = np.loadtxt(tmp_path / "r.csv", delimiter=",", skiprows=1)
    assert rows[-1, 1] < -0.01                           # rolled downhill
    assert main(["verify", "--slope", "0.1"]) == 0
    assert "all checks passed" in capsys.readouterr().out
