"""Simulation against closed-form motions and the power balance."""
import numpy as np
import pytest
import sympy as sp
from scipy.integrate import simpson

import appell
from appell.numeric import compile_model
from appell.simulate import SimulationError, simulate


@pytest.fixture(scope="module")
def amigo(amigobot):
    return compile_model(amigobot)


def _p(compiled, *names):
    return [compiled.parameters[n] for n in names]


def test_straight_line_from_rest_matches_closed_form(amigo):
    """Equal torques, no rolling resistance: (M11 + M12) w' = tau, x = r tau t^2 / (2 (M11 + M12))."""
    plant = amigo.with_parameters(f1=0.0, f2=0.0)
    m1, m3, r, Iz1 = _p(plant, "m1", "m3", "r", "Iz1")
    tau, T = 0.01, 2.0
    res = simulate(plant, np.zeros(5), np.zeros(2), [tau, tau], T, dt=0.01)
    inertia = (2 * m1 + m3) * r**2 / 2 + Iz1          # from the bodies, by hand
    t = res.t
    np.testing.assert_allclose(res.u[:, 0], tau * t / inertia, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(res.q[:, 0], r * tau * t**2 / (2 * inertia), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(res.q[:, 1:3], 0, atol=1e-12)          # y_A, beta


def test_turning_in_place_matches_closed_form(amigo):
    """Opposite torques, centre of mass on the axle (l2 = 0): a pure rotation about A."""
    plant = amigo.with_parameters(f1=0.0, f2=0.0, l2=0.0)
    m1, m3, r, l1, Iz1, Ix1, Iz3 = _p(plant, "m1", "m3", "r", "l1", "Iz1", "Ix1", "Iz3")
    tau, T = 0.002, 1.5
    res = simulate(plant, np.zeros(5), np.zeros(2), [tau, -tau], T, dt=0.01)
    I_A = 2 * m1 * l1**2 + Iz3 + 2 * Ix1               # chassis and wheels about A
    inertia = I_A * r**2 / (2 * l1**2) + Iz1
    beta = r * tau * res.t**2 / (2 * l1 * inertia)
    np.testing.assert_allclose(res.q[:, 2], beta, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(res.q[:, :2], 0, atol=1e-12)


def test_power_balance_over_ten_seconds(amigobot, amigo):
    """Work of the torques minus rolling-resistance losses = change of kinetic energy."""
    res = simulate(amigo, np.zeros(5), np.zeros(2), [0.05, 0.04], 10.0, dt=1e-3,
                   rtol=1e-11, atol=1e-11)
    names = amigobot.symbols
    values = amigobot.system.values
    F = sp.lambdify([*amigobot.q, *amigobot.u], amigobot.F.subs(values), "numpy")
    M = sp.lambdify([*amigobot.q], amigobot.M.subs(values), "numpy")
    power = [(tau - np.ravel(F(*q, *u))) @ u for q, u, tau in zip(res.q, res.u, res.tau)]
    work = simpson(power, x=res.t)
    kinetic = [0.5 * u @ np.array(M(*q), dtype=float) @ u for q, u in (zip(res.q[[0, -1]],
                                                                         res.u[[0, -1]]))]
    assert names["f1"] in amigobot.F.free_symbols                 # losses are in the balance
    assert abs((kinetic[1] - kinetic[0]) - work) <= 1e-8 * abs(kinetic[1] - kinetic[0])


def test_rk4_converges_with_order_four(amigo):
    amigo = amigo.with_parameters(f1=0.0, f2=0.0)     # a smooth right-hand side
    x_ref = simulate(amigo, np.zeros(5), [1.0, 0.5], [0.02, -0.01], 1.0, dt=0.5,
                     method="DOP853", rtol=1e-13, atol=1e-13)
    ref = np.concatenate([x_ref.q[-1], x_ref.u[-1]])
    errors = []
    for h in (0.1, 0.05, 0.025):
        r = simulate(amigo, np.zeros(5), [1.0, 0.5], [0.02, -0.01], 1.0, dt=h, method="rk4")
        errors.append(np.linalg.norm(np.concatenate([r.q[-1], r.u[-1]]) - ref))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all((orders > 3.8) & (orders < 4.3)), orders


def test_torques_from_a_function_a_table_and_a_controller_agree(amigo, tmp_path):
    amigo = amigo.with_parameters(f1=0.0, f2=0.0)
    table = tmp_path / "torques.csv"
    table.write_text("t,M1,M2\n0,0.01,0.0\n1,0.03,0.02\n")
    ramp = lambda t: [0.01 + 0.02 * t, 0.02 * t]
    a = simulate(amigo, np.zeros(5), np.zeros(2), ramp, 1.0, dt=0.1)
    b = simulate(amigo, np.zeros(5), np.zeros(2), str(table), 1.0, dt=0.1)
    c = simulate(amigo, np.zeros(5), np.zeros(2), lambda t, q, u: ramp(t), 1.0, dt=0.1)
    np.testing.assert_allclose(a.q, b.q, rtol=1e-7, atol=1e-10)
    np.testing.assert_allclose(a.q, c.q, rtol=1e-12, atol=1e-14)


def test_csv_has_the_documented_columns(amigo, tmp_path):
    res = simulate(amigo, np.zeros(5), np.zeros(2), [0.03, 0.03], 0.1, dt=0.05)
    path = tmp_path / "run.csv"
    res.to_csv(path)
    header = path.read_text().splitlines()[0]
    assert header == "t,x_A,y_A,beta,alpha1,alpha2,alpha1_dot,alpha2_dot,M1,M2"
    assert len(path.read_text().splitlines()) == 1 + len(res.t)


def test_a_diverging_run_stops_with_a_clear_message(amigo):
    plant = amigo.with_parameters(Iz1=1e-30, m1=1e-30, m3=1e-30, Iz3=1e-30, Ix1=1e-30)
    with pytest.raises(SimulationError, match="diverged at t ="):
        simulate(plant, np.zeros(5), np.zeros(2), [1.0, 0.5], 10.0, dt=0.1, method="rk4")


def test_wrong_torque_count_is_reported(amigo):
    with pytest.raises(appell.AppellError, match="expected 2 values"):
        simulate(amigo, np.zeros(5), np.zeros(2), [1.0], 1.0)


def test_a_chattering_run_stops_instead_of_stalling(amigo):
    """Wheel 2 held near rest by a torque below N2 f2: the plain sign(speed) chatters."""
    with pytest.raises(SimulationError, match="stalled"):
        simulate(amigo, np.zeros(5), np.zeros(2), [0.0, 0.01], 1.0, max_evaluations=20_000,
                 friction="sign")


# --------------------------------------------------------------------------- batch


@pytest.mark.parametrize("backend", ["c", "numpy"])
def test_batch_equals_one_at_a_time(amigobot, backend):
    """Every robot of a batch (own torques, own parameters) is bit for bit the robot
    simulated alone with simulate(method='rk4')."""
    from appell.simulate import simulate_batch
    try:
        cm = compile_model(amigobot, backend=backend)
    except appell.AppellError:
        pytest.skip("no C compiler")
    rng = np.random.default_rng(3)
    count = 6
    names = cm.parameter_names
    P = np.tile(cm.parameter_vector, (count, 1))
    for name in ("m3", "Iz3", "l2"):
        P[:, names.index(name)] *= rng.uniform(0.8, 1.2, count)
    tau = rng.uniform(0.03, 0.08, (count, 2))
    u0 = rng.uniform(-1, 1, (count, 2))
    runs = simulate_batch(cm, np.zeros(cm.n), u0, tau, 1.0, dt=0.01, parameters=P,
                          samples=11, progress=False, friction="sign")
    assert runs.q.shape == (count, 11, cm.n) and np.allclose(runs.t, np.linspace(0, 1, 11))
    for i in range(count):
        alone = cm.with_parameters(**dict(zip(names, P[i])))
        one = simulate(alone, np.zeros(cm.n), u0[i], tau[i], 1.0, method="rk4", dt=0.01,
                           friction="sign")
        assert np.array_equal(runs.q[i], one.q[::10]) and np.array_equal(runs.u[i], one.u[::10])
    assert not runs.failed.any()
    assert len(set(np.round(runs.q[:, -1, 0], 9))) == count        # they differ


def test_batch_flags_failed_rows_and_shows_progress(amigobot, capsys):
    from appell.simulate import simulate_batch
    cm = compile_model(amigobot)
    tau = np.array([[0.05, 0.04], [np.nan, 0.0]])
    runs = simulate_batch(cm, np.zeros(cm.n), np.zeros(2), tau, 0.5, dt=0.01, progress=True)
    assert runs.failed.tolist() == [False, True]
    assert "simulating" in capsys.readouterr().err
    with pytest.raises(appell.AppellError, match="torques: expected 2 values"):
        simulate_batch(cm, np.zeros(cm.n), np.zeros(2), [1.0, 2.0, 3.0], 0.5)


def test_drawn_parameters_carry_their_own_normal_loads(amigobot):
    from appell.simulate import draw_parameters, inertial_parameters
    cm = compile_model(amigobot)
    names = inertial_parameters(amigobot)
    assert names == ("l2", "m1", "m3", "Iz1", "Ix1", "Iz3", "h3")
    P = draw_parameters(cm, names, 0.3, 5, seed=2, model=amigobot)
    idx = {n: i for i, n in enumerate(cm.parameter_names)}
    g = cm.parameters["g"]
    for row in P:
        weight = (row[idx["m3"]] + 2 * row[idx["m1"]]) * g
        assert row[idx["N1"]] + row[idx["N2"]] + row[idx["N3"]] == pytest.approx(weight, 1e-12)
    nominal = draw_parameters(cm, names, 0.3, 5, seed=2)          # without the model
    assert np.all(nominal[:, idx["N1"]] == cm.parameters["N1"])
    physical = nominal[:, idx["Iz1"]] <= 2 * nominal[:, idx["Ix1"]]   # others drawn again
    assert np.array_equal(nominal[physical][:, idx["m3"]], P[physical][:, idx["m3"]])


def test_drawn_robots_are_physical_and_the_others_unchanged(derived):
    """--vary 0.5 on AmigoBot draws Iz1 > 2 Ix1 (a wheel no solid can be) in about 40 % of
    the rows; those rows are drawn again, every other row is the plain draw."""
    from appell.numeric import compile_model
    from appell.simulate import draw_parameters, inertial_parameters
    from appell.simulate.batch import unphysical_rows
    model = derived("amigobot")
    compiled = compile_model(model, backend="numpy")
    names = inertial_parameters(model)
    plain = draw_parameters(compiled, names, 0.5, 500, seed=3)
    checked = draw_parameters(compiled, names, 0.5, 500, seed=3, model=model)
    col = {n: compiled.parameter_names.index(n) for n in names}
    bad = plain[:, col["Iz1"]] > 2 * plain[:, col["Ix1"]]
    assert 100 < bad.sum() < 400
    assert np.array_equal(unphysical_rows(model, compiled, plain), np.flatnonzero(bad))
    assert np.all(checked[:, col["Iz1"]] <= 2 * checked[:, col["Ix1"]])
    np.testing.assert_array_equal(checked[~bad][:, list(col.values())],
                                  plain[~bad][:, list(col.values())])
    again = draw_parameters(compiled, names, 0.5, 500, seed=3, model=model)
    np.testing.assert_array_equal(again, checked)                  # reproducible


def test_a_draw_leaves_the_kinematics_alone(tmp_path):
    """A robot file whose wheels' inertia is mw*r**2/2: --vary and --mismatch draw mw, not r
    (a plant with another wheel radius has other kinematics), unless --draw asks for r."""
    from pathlib import Path

    from appell.simulate import chosen_parameters, inertial_parameters
    from test_cli import appell as run, assert_clean_error
    mini = str(Path(__file__).resolve().parents[2] / "examples" / "mini.toml")
    model = appell.derive(appell.load_robot(mini))
    assert model.parameters["r"].symbol in model.system.bodies[1].inertia.free_symbols
    assert inertial_parameters(model) == ("mw", "mb", "Ib")
    assert chosen_parameters(model, "r,mw") == ("r", "mw")
    out = run("simulate", mini, "--torques", "0.01,0.01", "--batch", "4", "--vary", "0.2",
              "--duration", "0.1", "-o", "b.csv", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert "each of mw, mb, Ib drawn within +-0.2" in out.stdout
    header = (tmp_path / "b.csv").read_text().splitlines()[0].split(",")
    assert "r" not in header and {"mw", "mb", "Ib"} <= set(header)
    out = run("simulate", mini, "--torques", "0.01,0.01", "--batch", "4", "--vary", "0.2",
              "--draw", "r", "--duration", "0.1", cwd=tmp_path)
    assert out.returncode == 0 and "each of r drawn" in out.stdout
    assert_clean_error(run("simulate", mini, "--torques", "0,0", "--batch", "2", "--vary",
                           "0.1", "--draw", "rr", cwd=tmp_path), "--draw", "rr", "mw")
    assert_clean_error(run("simulate", mini, "--torques", "0,0", "--batch", "2", "--vary",
                           "0.1", "--draw", "NR", cwd=tmp_path), "--draw", "NR", "normal load")
