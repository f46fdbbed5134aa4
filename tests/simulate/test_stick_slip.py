"""The exact stick-slip law of rolling resistance against closed forms."""
import numpy as np
import pytest

from appell.errors import AppellError
from appell.numeric import compile_model
from appell.simulate import simulate


@pytest.fixture(scope="module")
def amigo(amigobot):
    return compile_model(amigobot)


def _straight_inertia(c):
    """M11 + M12 for equal wheel speeds, from the bodies by hand: (m1 + m3/2) r^2 + Iz1."""
    p = c.parameters
    return (p["m1"] + p["m3"] / 2) * p["r"] ** 2 + p["Iz1"]


@pytest.mark.parametrize("method", ["DOP853", "rk4"])
def test_a_torque_below_break_away_leaves_the_robot_exactly_at_rest(amigo, method):
    hold = amigo.parameters["N1"] * amigo.parameters["f1"]
    run = simulate(amigo, np.zeros(5), np.zeros(2), [0.9 * hold, -0.5 * hold], 2.0,
                   method=method, dt=0.01)
    assert np.all(run.u == 0.0) and np.all(run.q == 0.0)
    assert np.all(run.friction_modes == 0)
    np.testing.assert_allclose(run.friction_signs[:, 0], 0.9, rtol=1e-12)
    np.testing.assert_allclose(run.friction_signs[:, 1], -0.5 * hold / (
        amigo.parameters["N2"] * amigo.parameters["f2"]), rtol=1e-12)


@pytest.mark.parametrize("method", ["DOP853", "rk4"])
def test_coasting_stops_when_and_where_the_closed_form_says_and_stays(amigo, method):
    """Straight, no torque: J w' = -N f, so w reaches 0 at t* = J w0 / (N f) after
    r w0 t* / 2 of travel, and then stays exactly 0 (not a tanh creep)."""
    w0 = 2.0
    run = simulate(amigo, np.zeros(5), [w0, w0], [0.0, 0.0], 1.0, method=method, dt=0.01)
    p = amigo.parameters
    J, Nf = _straight_inertia(amigo), p["N1"] * p["f1"]
    t_stop = J * w0 / Nf
    assert 0.2 < t_stop < 0.9
    stops = [iv for iv in run.stick_intervals if iv[1] == 1]
    assert [iv[0] for iv in stops] == [0, 1]
    for _, _, start, end in stops:
        assert end == pytest.approx(t_stop, rel=1e-9)
    after = run.t > t_stop
    assert np.all(run.u[after] == 0.0)
    assert np.all(run.q[after] == run.q[-1])           # not a creep
    assert run.q[-1, 0] == pytest.approx(p["r"] * w0 * t_stop / 2, rel=1e-9)
    before = run.t < t_stop
    np.testing.assert_allclose(run.u[before, 0], w0 - Nf / J * run.t[before], rtol=1e-9)


def test_a_growing_torque_breaks_the_wheels_away_when_it_reaches_N_f(amigo):
    p = amigo.parameters
    Nf, k = p["N1"] * p["f1"], 0.05          # N m per second
    run = simulate(amigo, np.zeros(5), np.zeros(2), lambda t: [k * t, k * t], 1.0)
    held = [iv for iv in run.stick_intervals if iv[1] == 0]
    assert [iv[0] for iv in held] == [0, 1]
    for _, _, start, end in held:
        assert start == 0.0 and end == pytest.approx(Nf / k, rel=1e-9)
    moving = run.t > Nf / k
    # J w' = k t - N f from the break-away on: w = k (t - t_b)^2 / (2 J)
    J, tb = _straight_inertia(amigo), Nf / k
    np.testing.assert_allclose(run.u[moving, 0], k * (run.t[moving] - tb) ** 2 / (2 * J),
                               rtol=1e-8, atol=1e-12)
    assert np.all(run.u[~moving] == 0.0)


def test_a_wheel_reversed_by_a_large_torque_goes_through_zero_without_sticking(amigo):
    p = amigo.parameters
    Nf = p["N1"] * p["f1"]
    run = simulate(amigo, np.zeros(5), [1.0, 1.0], [-3 * Nf, -3 * Nf], 1.0)
    assert run.u[-1, 0] < 0
    modes = run.friction_modes[:, 0]
    assert set(modes) == {1, -1}
    J = _straight_inertia(amigo)
    # decelerates at 4 N f / J, then accelerates backwards at 2 N f / J
    t0 = J / (4 * Nf)
    late = run.t > t0
    np.testing.assert_allclose(run.u[late, 0], -2 * Nf / J * (run.t[late] - t0), rtol=1e-8,
                               atol=1e-9)


def test_smoothing_and_the_plain_sign_stay_available(amigo):
    hold = amigo.parameters["N1"] * amigo.parameters["f1"]
    smooth = amigo.with_parameters(sign_smoothing_speed=1e-4)
    run = simulate(smooth, np.zeros(5), np.zeros(2), [0.5 * hold, 0.0], 1.0,
                   friction="smooth")
    assert 0 < abs(run.u[-1, 0]) < 1e-3            # the tanh law creeps
    assert run.friction_modes is None
    with pytest.raises(AppellError, match="sign_smoothing_speed must be 0"):
        simulate(smooth, np.zeros(5), np.zeros(2), [0, 0], 1.0, friction="stick-slip")
    with pytest.raises(AppellError, match="friction must be one of"):
        simulate(amigo, np.zeros(5), np.zeros(2), [0, 0], 1.0, friction="viscous")


def test_the_castor_robots_castor_wheel_sticks_too(derived):
    """A dependent wheel's spin (the castor's) is one of the terms; its held rolling
    resistance keeps the full Appell equations closed (contact recovery)."""
    from appell.contact import contact_forces
    model = derived("amigobot_castor")
    c = compile_model(model)
    assert c.layout.friction_terms == 3
    run = simulate(c, np.zeros(c.n), np.zeros(c.m), [0.01, 0.02], 1.0)
    assert np.all(run.u[:, 0] == 0.0) and run.u[-1, 1] > 0
    forces = contact_forces(model, c, run)
    assert forces.residual < 1e-12


@pytest.mark.parametrize("name", ["amigobot", "amigobot_castor", "pioneer3dx"])
@pytest.mark.parametrize("backend", ["c", "numpy"])
def test_the_batch_loop_steps_each_robot_as_simulate_does(derived, name, backend):
    """rk4_stick_slip_batch (the loop in C, or stick_slip.integrate_rk4 for NumPy) against
    simulate(method='rk4') one robot at a time: same switches, same state to rounding;
    robots that start at rest below break-away stay exactly there."""
    from appell.simulate import simulate_batch
    try:
        c = compile_model(derived(name), backend=backend)
    except AppellError:
        pytest.skip("no C compiler")
    rng = np.random.default_rng(5)
    count = 6
    u0 = rng.uniform(-2, 2, (count, c.m))
    u0[0] = 0.0
    tau = rng.uniform(-0.03, 0.03, (count, c.k))
    hold = c.parameters["N1"] * c.parameters["f1"]
    tau[0] = [0.5 * hold, -0.5 * hold]
    runs = simulate_batch(c, np.zeros(c.n), u0, tau, 1.0, dt=0.01, samples=11, progress=False)
    assert runs.switches is not None and runs.switches.sum() > 0
    for i in range(count):
        one = simulate(c, np.zeros(c.n), u0[i], tau[i], 1.0, method="rk4", dt=0.01)
        np.testing.assert_allclose(runs.q[i], one.q[::10], rtol=0, atol=1e-12)
        np.testing.assert_allclose(runs.u[i], one.u[::10], rtol=0, atol=1e-12)
    assert np.all(runs.u[0] == 0.0) and np.all(runs.q[0] == 0.0)
    stopped = np.all(runs.u[:, -1] == 0.0, axis=1)
    assert stopped.sum() >= 2                   # coasted to rest and held there exactly


def test_the_batch_loop_stops_a_coasting_robot_where_the_closed_form_says(amigo):
    from appell.simulate import simulate_batch
    w0 = 2.0
    runs = simulate_batch(amigo, np.zeros(5), [w0, w0], [0.0, 0.0], 1.0, dt=0.01,
                          samples=101, progress=False)
    p = amigo.parameters
    t_stop = _straight_inertia(amigo) * w0 / (p["N1"] * p["f1"])
    assert runs.q[0, -1, 0] == pytest.approx(p["r"] * w0 * t_stop / 2, rel=1e-9)
    assert np.all(runs.u[0, runs.t > t_stop] == 0.0)
    assert runs.switches[0] in (1, 2)          # both wheels together, or one after the other


def test_the_batch_loop_refuses_output_arrays_of_the_wrong_kind(amigo):
    """The C loop writes into modes, status and switches: wrong shapes or dtypes never reach
    it (a short array would be written past its end)."""
    x, tau = np.zeros((3, 7)), np.zeros((3, 2))
    modes = np.full((3, 2), 2, dtype=np.int32)
    for kw, what in ((dict(status=np.zeros(2, np.int32)), "status"),
                     (dict(status=np.zeros(3, np.int64)), "status"),
                     (dict(switches=np.zeros(2, np.int64)), "switches"),
                     (dict(switches=np.zeros(3, np.int32)), "switches")):
        with pytest.raises(ValueError, match=what):
            amigo.rk4_stick_slip_batch(x, modes, tau, 0.01, 1, **kw)
    with pytest.raises(ValueError, match="modes"):
        amigo.rk4_stick_slip_batch(x, np.full((3, 1), 2, np.int32), tau, 0.01, 1)
    assert np.all(x == 0.0)


@pytest.mark.parametrize("backend", ["c", "numpy"])
def test_a_stepper_steps_its_arrays_as_the_batch_loop_does(derived, backend):
    """The emulator's stepper (checked once, then the loop called on the same arrays):
    every step bit for bit the batch loop's, parameter rows changed in place included."""
    try:
        c = compile_model(derived("amigobot"), backend=backend)
    except AppellError:
        pytest.skip("no C compiler")
    rng = np.random.default_rng(2)
    x = np.zeros((4, c.n + c.m))
    x[:, c.n:] = rng.uniform(-2, 2, (4, c.m))
    tau = rng.uniform(-0.03, 0.03, (4, c.k))
    params = np.tile(c.parameter_vector, (4, 1))
    modes = np.full((4, max(c.layout.friction_terms, 1)), 2, np.int32)
    status = np.zeros(4, np.int32)
    twin = [a.copy() for a in (x, modes, tau, params, status)]
    step = c.stick_slip_stepper(x, modes, tau, params, status)
    for k in range(30):
        if k == 10:                                     # a payload, as the world puts on
            params[1, 0] *= 1.5
            twin[3][1, 0] *= 1.5
        tau[:] = twin[2][:] = rng.uniform(-0.03, 0.03, (4, c.k))
        step(0.01, 1)
        c.rk4_stick_slip_batch(twin[0], twin[1], twin[2], 0.01, 1, twin[3], twin[4])
        assert np.array_equal(x, twin[0]) and np.array_equal(modes, twin[1])
    with pytest.raises(ValueError, match="not copies"):
        c.stick_slip_stepper(x, modes, np.asfortranarray(np.zeros((4, c.k, 1))[:, :, 0]),
                             params, status)
