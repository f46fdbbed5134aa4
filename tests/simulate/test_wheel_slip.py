"""Wheel slip, the hybrid rolling/sliding system, against closed forms and invariants."""
import math

import numpy as np
import pytest
from scipy.integrate import trapezoid

import appell
from appell.errors import AppellError
from appell.numeric import compile_model
from appell.robots.spec import with_slope
from appell.simulate import simulate
from appell.simulate.wheel_slip import (ROLLING, SLIDING, V_SLIP, contact_state, full_model,
                                        least_use_split, moreau_step, simulate_wheel_slip)

SMOOTH = 1e-4


@pytest.fixture(scope="module")
def amigo(amigobot):
    return compile_model(amigobot)


def _braking(p, mu, slope=0.0):
    """Locked wheels sliding straight (downhill on a slope): the chassis' deceleration from
    Newton-Euler by hand.  The rear castor carries load but no friction; moments about
    its contact point (x_c behind the axle) with the centre of mass at (x_G, h):

        N_w (-x_c) = m g cos(a) (x_G - x_c) + mu N_w h,   m a_x = m g sin(a) - mu N_w
    """
    m = p["m3"] + 2 * p["m1"]
    x_G = -p["l2"] * p["m3"] / m
    h = (p["m3"] * p["h3"] + 2 * p["m1"] * p["r"]) / m
    x_c, g = p["xc"], p["g"]
    N_w = m * g * math.cos(slope) * (x_G - x_c) / (-x_c - mu * h)
    return g * math.sin(slope) - mu * N_w / m, N_w, m * g * math.cos(slope) - N_w


def _kinetic(fm, run, i):
    M = fm.parts(run.q[i], run.qd[i], run.tau[i])[0]
    return 0.5 * run.qd[i] @ M @ run.qd[i]


def test_the_full_equations_are_the_reduced_model_while_every_wheel_rolls(derived):
    """q-ddot from all coordinates with every rolling constraint equals D u-dot + D-dot u of
    the Maggi model, at random states (wheels, castors, motors' rotors)."""
    rng = np.random.default_rng(5)
    for name in ("amigobot", "amigobot_castor", "pioneer3dx"):
        model = derived(name)
        c = compile_model(model)
        c = c.with_parameters(sign_smoothing_speed=SMOOTH)
        fm = full_model(model, c.parameters, SMOOTH)
        rolling = np.full(len(fm.wheels), ROLLING)
        for _ in range(4):
            q = rng.uniform(-1, 1, c.n)
            u = rng.uniform(-3, 3, c.m)
            tau = rng.uniform(-0.2, 0.2, c.k)
            qdot, udot = c.forward_dynamics(q, u, tau)
            state = contact_state(fm, q, qdot, tau, rolling)
            np.testing.assert_allclose(state.qdd, c.qddot(q, u, udot), rtol=1e-9, atol=1e-9)
            np.testing.assert_allclose(state.slip, 0.0, atol=1e-12)


def test_the_least_use_split_is_the_minimax_over_the_indeterminate_forces(amigobot, amigo):
    fm = full_model(amigobot, amigo.parameters)
    rng = np.random.default_rng(2)
    for _ in range(20):
        A = fm.parts(rng.uniform(-1, 1, 5), np.zeros(5), np.zeros(2))[2]
        b = A @ rng.normal(size=4)
        capacity = rng.uniform(0.5, 3.0, 2)
        lam, use = least_use_split(A, b, capacity)
        np.testing.assert_allclose(A @ lam, b, atol=1e-12)
        z = np.linalg.svd(A)[2][-1]
        scan = min(np.max(np.linalg.norm((lam + t * z).reshape(2, 2), axis=1) / capacity)
                   for t in np.linspace(-20, 20, 40001))
        assert use == pytest.approx(np.max(np.linalg.norm(lam.reshape(2, 2), axis=1)
                                           / capacity), rel=1e-12)
        assert use <= scan + 1e-9 and use >= scan - 1e-3


@pytest.fixture(scope="module")
def braking(amigobot, amigo):
    """AmigoBot at 0.5 m/s whose wheels lock on a low-mu floor (mu = 0.1)."""
    c = amigo.with_parameters(mu=0.1)
    fm = full_model(amigobot, c.parameters)
    qd0 = np.array([0.5, 0.0, 0.0, 0.0, 0.0])
    run = simulate_wheel_slip(amigobot, c, np.zeros(5), qd0, [0.0, 0.0], 0.8, dt=1e-3,
                              brakes=("alpha1", "alpha2"), fm=fm)
    return c, fm, run


def test_locked_wheels_slide_the_closed_form_braking_distance(braking):
    c, fm, run = braking
    a, N_w, N_c = _braking(c.parameters, 0.1)
    v0 = 0.5
    assert a < 0 and N_c > 0                      # a deceleration; the castor stays down
    assert run.q[-1, 0] == pytest.approx(v0 ** 2 / (2 * -a), rel=1e-8)
    assert [(iv.wheel, iv.open) for iv in run.intervals] == [("wheel_1", False),
                                                             ("wheel_2", False)]
    for iv in run.intervals:
        assert iv.start == 0.0
        assert iv.end == pytest.approx(v0 / -a, rel=1e-4)
        assert iv.peak_slip == pytest.approx(v0)
    sliding = run.t < 0.99 * v0 / -a
    assert np.all(run.modes[sliding] == SLIDING) and np.all(run.modes[~sliding][-1] == ROLLING)
    np.testing.assert_allclose(run.qd[sliding, 0], v0 + a * run.t[sliding], atol=1e-9)
    np.testing.assert_allclose(run.normal[sliding, :2].sum(axis=1), N_w, rtol=1e-9)
    np.testing.assert_allclose(-run.force[sliding, :, 0], 0.1 * run.normal[sliding, :2],
                               rtol=1e-9)
    assert np.all(run.qd[run.t > 1.01 * v0 / -a] == pytest.approx(0.0, abs=1e-12))


def test_the_kinetic_energy_lost_sliding_is_the_friction_work(braking):
    """d/dt T = f . v at the contacts (the brakes hold still, so do no work): the samples'
    trapezoidal friction work matches (the power is linear in t), and the re-stick takes
    no more than a slip speed V_SLIP's energy."""
    c, fm, run = braking
    power = np.einsum("nwk,nwk->n", run.force, run.slip)
    stop = np.searchsorted(run.t, run.intervals[0].end)
    work = trapezoid(power[:stop], run.t[:stop])
    lost = _kinetic(fm, run, 0) - _kinetic(fm, run, stop - 1)
    assert lost == pytest.approx(-work, rel=1e-6)
    mass = c.parameters["m3"] + 2 * c.parameters["m1"]
    assert 0 <= run.impulse_energy <= mass * (2 * V_SLIP) ** 2


@pytest.fixture(scope="module")
def turning(amigobot, amigo):
    """0.05 and 0.02 N m from rest: a left turn speeding up until the lateral friction
    it needs, m v w, is more than mu N gives (mu = 0.6)."""
    c = amigo.with_parameters(sign_smoothing_speed=SMOOTH)
    fm = full_model(amigobot, c.parameters, SMOOTH)
    hybrid = simulate_wheel_slip(amigobot, c, np.zeros(5), np.zeros(5), [0.05, 0.02], 7.0,
                                 fm=fm)
    rolling = simulate(c, np.zeros(5), np.zeros(2), [0.05, 0.02], 7.0, friction="smooth")
    return c, fm, hybrid, rolling


def test_turning_faster_than_friction_allows_drifts_outward(turning):
    c, fm, hybrid, rolling = turning
    first = hybrid.intervals[0]
    assert 5.0 < first.start < 5.6
    assert {iv.wheel for iv in hybrid.intervals if iv.start == first.start} == \
        {"wheel_1", "wheel_2"}          # one axle: its lateral force saturates both at once
    before = hybrid.t < first.start
    np.testing.assert_allclose(hybrid.q[before], rolling.q[before], atol=1e-6)
    sliding = (hybrid.t > first.start) & (hybrid.t < first.end)
    assert sliding.sum() > 10
    assert np.all(hybrid.qd[sliding, 2] > 0)                 # turning left...
    assert np.all(hybrid.slip[sliding, :, 1] < 0)            # ...the axle slides right: out
    assert np.all(hybrid.force[sliding, :, 1] > 0)           # friction against it
    np.testing.assert_allclose(np.linalg.norm(hybrid.force[sliding], axis=2),
                               0.6 * hybrid.normal[sliding][:, :2], rtol=1e-9)
    after = hybrid.t > first.end
    assert np.all(hybrid.q[after, 2] < rolling.q[after, 2])  # it turned less: the wider arc


def test_the_hybrid_run_converges_to_the_rolling_run_as_mu_grows(amigobot, turning):
    c, _, hybrid, rolling = turning
    gaps = []
    for mu in (0.6, 0.7, 0.75, 1.0):
        cm = c.with_parameters(mu=mu)
        run = hybrid if mu == 0.6 else simulate_wheel_slip(
            amigobot, cm, np.zeros(5), np.zeros(5), [0.05, 0.02], 7.0)
        gaps.append(np.abs(run.q[:, :3] - rolling.q[:, :3]).max())
        if mu == 1.0:
            assert run.intervals == [] and run.switches == 0
    assert gaps[0] > 0.1
    assert all(later < earlier for earlier, later in zip(gaps, gaps[1:]))
    assert gaps[-1] < 1e-6


@pytest.fixture(scope="module")
def on_slope():
    spec = with_slope(appell.load_robot("amigobot"), 0.15)
    model = appell.derive(spec)
    return model, compile_model(model).with_parameters(mu=0.1)


@pytest.mark.parametrize("slope", [0.05, 0.15])
def test_braked_on_a_slope_it_holds_or_slides_as_the_closed_form_says(on_slope, slope):
    """Parked facing downhill, wheels braked: it holds while the friction the slope needs
    fits in the cone (tan a <= mu (x_G - x_c) / (-x_c) for this frictionless castor),
    else it slides down with the closed-form acceleration."""
    model, c = on_slope
    c = c.with_parameters(ground_slope=slope)
    p = c.parameters
    a, _, N_c = _braking(p, 0.1, slope)
    holds = math.tan(slope) <= 0.1 * ((-p["l2"] * p["m3"] / (p["m3"] + 2 * p["m1"]))
                                      - p["xc"]) / -p["xc"]
    q0 = np.array([0.0, 0.0, math.pi, 0.0, 0.0])            # forward = downhill (-x)
    run = simulate_wheel_slip(model, c, q0, np.zeros(5), [0.0, 0.0], 1.0, dt=0.01,
                              brakes=("alpha1", "alpha2"))
    if holds:
        assert slope == 0.05
        assert run.intervals == []
        np.testing.assert_allclose(run.q, np.tile(q0, (len(run.t), 1)), atol=1e-12)
        return
    assert slope == 0.15 and a > 0 and N_c > 0
    assert [iv.open for iv in run.intervals] == [True, True]
    # from rest the slip's first V_SLIP is viscous (the force finds its direction), which
    # leaves the speed ahead of a t by less than V_SLIP
    speed = -run.qd[:, 0]
    assert np.all(np.abs(speed - a * run.t) < V_SLIP)
    assert -run.q[-1, 0] == pytest.approx(0.5 * a * run.t[-1] ** 2, rel=1e-4)


def test_bad_arguments_are_refused_by_name(amigobot, amigo):
    with pytest.raises(AppellError, match="brakes: wheel_9 not coordinates"):
        simulate_wheel_slip(amigobot, amigo, np.zeros(5), np.zeros(5), [0, 0], 1.0,
                            brakes=("wheel_9",))
    with pytest.raises(AppellError, match="duration"):
        simulate_wheel_slip(amigobot, amigo, np.zeros(5), np.zeros(5), [0, 0], 0.0)
    with pytest.raises(AppellError, match="not finite"):
        simulate_wheel_slip(amigobot, amigo, np.zeros(5), [np.nan] * 5, [0, 0], 1.0)


def test_the_time_stepping_law_brakes_within_a_step_of_the_closed_form(braking):
    """Moreau's fixed step (the emulator's) on the locked-wheel stop: first order, short
    of v^2 / (2a) by about v dt / 2, and at rest exactly once stopped."""
    c, fm, _ = braking
    a, N_w, _ = _braking(c.parameters, 0.1)
    q, qd, qdd, dt = np.zeros(5), np.array([0.5, 0, 0, 0, 0]), None, 1e-3
    for k in range(800):
        step = moreau_step(fm, q, qd, np.zeros(2), dt, held=(3, 4), qdd=qdd)
        q, qd, qdd = step.q, step.qd, step.qdd
        if k == 100:
            assert np.all(step.sliding)
            np.testing.assert_allclose(step.normal[:2].sum(), N_w, rtol=1e-9)
            np.testing.assert_allclose(np.linalg.norm(step.impulse, axis=1),
                                       0.1 * step.normal[:2] * dt, rtol=1e-9)
    exact = 0.5 ** 2 / (2 * -a)
    assert exact - 0.5 * dt <= q[0] <= exact
    assert q[0] == pytest.approx(exact - 0.5 * dt / 2, abs=2e-5)
    assert np.all(np.abs(qd) < 1e-12) and not np.any(step.sliding)


def test_the_time_stepping_law_slides_where_the_hybrid_run_does(turning):
    """As the emulator uses it: the rolling model's cone test starts it where the wheels
    saturate; from the hybrid run's state just after that, Moreau's steps slide at once
    and roll again near where the hybrid run's wheels do (first order: within 30 ms of
    a 0.6 s slide)."""
    c, fm, hybrid, _ = turning
    first = hybrid.intervals[0]
    i0 = int(np.searchsorted(hybrid.t, first.start))
    q, qd, qdd, dt = hybrid.q[i0], hybrid.qd[i0], None, 1e-3
    slid = []
    for k in range(1000):
        step = moreau_step(fm, q, qd, np.array([0.05, 0.02]), dt, qdd=qdd)
        q, qd, qdd = step.q, step.qd, step.qdd
        slid.append(np.all(step.sliding))
    slid = np.array(slid)
    t = hybrid.t[i0] + dt * np.arange(1, len(slid) + 1)
    assert slid[0]
    assert t[np.argmax(~slid)] == pytest.approx(first.end, abs=0.03)
