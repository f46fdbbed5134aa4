"""Drive motors: the rotor in M, closed-form speed and time constants, power balance."""
import tomllib
from importlib import resources

import numpy as np
import pytest
import sympy as sp
from scipy.linalg import expm

import appell
from appell.actuators import motors_of
from appell.errors import RobotFileError
from appell.numeric import compile_model
from appell.robots import parse_robot
from appell.simulate import simulate


@pytest.fixture(scope="module")
def pioneer(derived):
    model = derived("pioneer3dx")
    return model, compile_model(model), motors_of(appell.load_robot("pioneer3dx"))


def test_the_rotor_adds_n2_Jm_to_each_wheel_and_its_diametral_inertia_to_the_yaw(pioneer):
    model, _, _ = pioneer
    P = {p.name: p.symbol for p in model.parameters.values()}
    n, Jm, r, l1 = P["ng"], P["Jm"], P["r"], P["l1"]
    without = model.M.xreplace({Jm: 0})
    # two rotors of diametral inertia Jm/2 (default) spin with the chassis' yaw
    yaw = 2 * (Jm / 2) * r**2 / (4 * l1**2)
    expected = n**2 * Jm * sp.eye(2) + yaw * sp.Matrix([[1, -1], [-1, 1]])
    assert sp.simplify(model.M - without - expected) == sp.zeros(2, 2)
    v = model.system.values
    diag = float(model.M[0, 0].xreplace(v))
    assert diag / float(without[0, 0].xreplace(v)) > 2      # the 75:1 gearbox doubles it


def _straight(c, motor):
    """J per wheel for straight motion, from the bodies by hand, with the rotor."""
    p = c.parameters
    return (p["m1"] + p["m3"] / 2) * p["r"] ** 2 + p["Iz1"] + motor.reflected_inertia


def test_steady_speed_at_a_constant_voltage(pioneer):
    _, c, motors = pioneer
    m = motors[0]
    p = c.parameters
    V = 6.0
    run = simulate(c, np.zeros(c.n), np.zeros(c.m), [V, V], 30.0, drive="voltage",
                   motors=motors, dt=0.1)
    i_ss = p["N1"] * p["f1"] / m.torque_per_ampere        # holds the rolling resistance
    w_ss = (V - m.resistance * i_ss) / (m.back_emf_constant * m.gear_ratio)
    assert run.u[-1, 0] == pytest.approx(w_ss, rel=1e-9)
    assert run.current[-1, 0] == pytest.approx(i_ss, rel=1e-7)


def test_first_and_second_order_step_responses(pioneer):
    """f = 0. With L = 0: w = w_ss (1 - exp(-t / tau_m)), tau_m = J R / (eta n^2 kt ke).
    With L: x' = A x + b for x = (i, w), solved by the matrix exponential."""
    _, c, motors = pioneer
    plant = c.with_parameters(f1=0.0, f2=0.0)
    m = motors[0]
    J, V = _straight(plant, m), 4.0
    n, kt, ke, R, L, eta = (m.gear_ratio, m.torque_constant, m.back_emf_constant,
                            m.resistance, m.inductance, m.gear_efficiency)
    from dataclasses import replace
    quick = tuple(replace(x, inductance=0.0) for x in motors)
    run = simulate(plant, np.zeros(c.n), np.zeros(c.m), [V, V], 2.0, drive="voltage",
                   motors=quick, dt=0.01)
    tau_m = J * R / (eta * n**2 * kt * ke)
    w_ss = V / (ke * n)
    np.testing.assert_allclose(run.u[:, 0], w_ss * (1 - np.exp(-run.t / tau_m)), rtol=1e-8,
                               atol=1e-10)
    run = simulate(plant, np.zeros(c.n), np.zeros(c.m), [V, V], 0.5, drive="voltage",
                   motors=motors, dt=0.005)
    A = np.array([[-R / L, -ke * n / L, V / L], [eta * n * kt / J, 0, 0], [0, 0, 0]])
    exact = np.array([(expm(A * t) @ [0, 0, 1])[:2] for t in run.t])
    # DOP853's steps meet rtol 1e-10; its dense output between them (the samples) is not
    # error-controlled: 1e-7 of the current there once its steps have grown
    np.testing.assert_allclose(run.current[:, 0], exact[:, 0], rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(run.u[:, 0], exact[:, 1], rtol=1e-7, atol=1e-9)
    # the two time constants: L/R (electrical) and, since L/R << tau_m, about tau_m
    rates = np.sort(-np.linalg.eigvals(A[:2, :2]).real)
    assert 1 / rates[1] == pytest.approx(L / R, rel=0.05)
    assert 1 / rates[0] == pytest.approx(tau_m, rel=0.05)


def test_power_balance_to_1e_9(pioneer):
    """electrical = copper + magnetic + gear + drive work, and drive work = kinetic energy
    + rolling resistance, which is sum N f alpha for wheels that never turn back."""
    _, c, motors = pioneer
    run = simulate(c, np.zeros(c.n), np.zeros(c.m), [5.0, 4.0], 5.0, drive="voltage",
                   motors=motors, dt=0.01)
    E = {k: v[-1] for k, v in run.energy.items()}
    magnetic = sum(0.5 * m.inductance * run.current[-1, j] ** 2 for j, m in enumerate(motors))
    assert E["electrical"] == pytest.approx(E["copper"] + magnetic + E["gear"] + E["drive"],
                                            rel=1e-9)
    p = c.parameters
    assert np.all(run.u >= 0)
    rolling = sum(p[f"N{k}"] * p[f"f{k}"] * run.q[-1, c.coordinate_names.index(f"alpha{k}")]
                  for k in (1, 2))
    kinetic = 0.5 * run.u[-1] @ c.mass_matrix(run.q[-1]) @ run.u[-1]
    assert E["drive"] == pytest.approx(kinetic + rolling, rel=1e-9)
    assert E["gear"] > 0 and E["copper"] > 0


def test_current_and_voltage_limits_hold(pioneer):
    _, c, motors = pioneer
    from dataclasses import replace
    limited = tuple(replace(m, max_current=1.0) for m in motors)
    run = simulate(c, np.zeros(c.n), np.zeros(c.m), [30.0, 30.0], 1.0, drive="voltage",
                   motors=limited, dt=0.01)
    assert np.max(np.abs(run.current)) <= 1.0 + 1e-6      # the step that reaches it
    assert np.max(run.voltage) <= 12.0                    # the file's max_voltage
    run = simulate(c, np.zeros(c.n), np.zeros(c.m), [0.5, 0.5], 1.0, drive="current",
                   motors=motors, dt=0.01)
    np.testing.assert_allclose(run.tau, 0.5 * motors[0].torque_per_ampere)


_BASE = tomllib.loads(
    (resources.files("appell.robots") / "data" / "pioneer3dx.toml")
    .read_text())


@pytest.mark.parametrize("change, key, message", [
    ({"gear_efficiency": 1.5}, "wheel[0].motor.gear_efficiency", "must lie in"),
    ({"resistance": -1}, "wheel[0].motor.resistance", "must be positive"),
    ({"torque": 3}, "wheel[0].motor.torque", "unknown key"),
    ({"rotor_diametral_inertia": "Jm/4"}, "wheel[0].motor.rotor_diametral_inertia",
     "triangle inequality"),
])
def test_bad_motor_tables_name_the_key(change, key, message):
    import copy
    raw = copy.deepcopy(_BASE)
    raw["wheel"][0]["motor"].update(change)
    with pytest.raises(RobotFileError, match=message) as err:
        parse_robot(raw, "p.toml")
    assert key in str(err.value)


def test_a_motor_on_an_undriven_wheel_is_refused():
    import copy
    raw = copy.deepcopy(_BASE)
    raw["wheel"][0]["driven"] = False
    del raw["wheel"][0]["torque"]
    with pytest.raises(RobotFileError, match="only a driven wheel has a motor"):
        parse_robot(raw, "p.toml")


def test_cli_drives_by_voltage_and_refuses_a_robot_without_motors(tmp_path, capsys):
    from appell.cli import main
    assert main(["simulate", "pioneer3dx", "--voltages", "3,2.8", "--duration", "2",
                 "-o", str(tmp_path / "run.csv")]) == 0
    out = capsys.readouterr().out
    assert "motor M1: current" in out and "energy: electrical" in out
    header = (tmp_path / "run.csv").read_text().splitlines()[0].split(",")
    assert header[-4:] == ["i_M1", "i_M2", "V_M1", "V_M2"]
    assert main(["simulate", "amigobot", "--voltages", "3,3"]) == 2
    assert "have no [wheel.motor]" in capsys.readouterr().err
