"""The regressor form M u_r-dot + C u_r + F = Y theta against the derived models."""
import functools
import time

import numpy as np
import pytest
import sympy as sp

from appell.control.regressor import default_known, regressor, regressor_function
from appell.symbolic.simplify import is_zero

ROBOTS = ["amigobot", "amigobot_castor", "pioneer3dx"]


@functools.cache
def _reg(model):
    return regressor(model)


def _values(model, **scale):
    return {n: p.value * scale.get(n, 1.0) for n, p in model.parameters.items()}


def _lhs(model, reg, values):
    """M u_r-dot + C u_r + F at the given parameter values, a function of the state."""
    L = model.M * sp.Matrix(reg.accels_r) + model.C * sp.Matrix(reg.speeds_r) + model.F
    L = L.xreplace({p.symbol: values[n] for n, p in model.parameters.items()})
    f = sp.lambdify([model.q, model.u, reg.speeds_r, reg.accels_r], L, "numpy")
    return lambda *state: np.asarray(f(*state), dtype=float).ravel()


def _states(model, n, seed=0):
    rng = np.random.default_rng(seed)
    m = len(model.u)
    for _ in range(n):
        yield (rng.uniform(-np.pi, np.pi, len(model.q)), rng.uniform(-5, 5, m),
               rng.uniform(-5, 5, m), rng.uniform(-20, 20, m))


@pytest.mark.parametrize("name", ROBOTS)
def test_Y_theta_is_the_model_symbolically(derived, name):
    model = derived(name)
    reg = _reg(model)
    L = model.M * sp.Matrix(reg.accels_r) + model.C * sp.Matrix(reg.speeds_r) + model.F
    assert is_zero(reg.Y * sp.Matrix(reg.theta) - L)


@pytest.mark.parametrize("name", ROBOTS)
def test_Y_holds_only_signals_and_known_geometry(derived, name):
    model = derived(name)
    reg = _reg(model)
    allowed = {*model.q, *model.u, *reg.speeds_r, *reg.accels_r,
               *(model.parameters[n].symbol for n in reg.known)}
    assert reg.Y.free_symbols <= allowed
    unknown = {p.symbol for n, p in model.parameters.items() if n not in reg.known}
    assert all(t.free_symbols & unknown for t in reg.theta)


@pytest.mark.parametrize("name", ROBOTS)
def test_Y_theta_is_the_model_numerically(derived, name):
    model = derived(name)
    reg = _reg(model)
    values = _values(model)
    Y, lhs, theta = regressor_function(reg, model), _lhs(model, reg, values), reg.theta_values(values)
    for state in _states(model, 30):
        assert not np.allclose(state[1], state[2])          # u_r differs from u
        np.testing.assert_allclose(Y(*state) @ theta, lhs(*state), rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("name, p", [("amigobot", 5), ("amigobot_castor", 8), ("pioneer3dx", 5)])
def test_base_parameters_are_minimal(derived, name, p):
    """The columns of Y, stacked over many states, have full rank: no theta_j is redundant."""
    model = derived(name)
    reg = _reg(model)
    assert len(reg.theta) == len(reg.names) == reg.Y.shape[1] == p
    Y = regressor_function(reg, model)
    stacked = np.vstack([Y(*state) for state in _states(model, 60, seed=1)])
    stacked /= np.linalg.norm(stacked, axis=0)
    assert np.linalg.matrix_rank(stacked, tol=1e-8) == p


def test_amigobot_base_parameters(derived):
    model = derived("amigobot")
    reg = _reg(model)
    s = model.symbols
    r, l1, l2, m1, m3 = (s[n] for n in ("r", "l1", "l2", "m1", "m3"))
    Iz1, Ix1, Iz3 = s["Iz1"], s["Ix1"], s["Iz3"]
    expected = [
        (2 * Ix1 * r**2 + 4 * Iz1 * l1**2 + Iz3 * r**2 + (4 * m1 + m3) * l1**2 * r**2
         + l2**2 * m3 * r**2) / l1**2,
        r**2 * (-2 * Ix1 - Iz3 + l1**2 * m3 - l2**2 * m3) / l1**2,
        l2 * m3 * r**3 / l1**2,
        s["N1"] * s["f1"],
        s["N2"] * s["f2"]]
    assert all(is_zero(t - e) for t, e in zip(reg.theta, expected, strict=True))
    assert reg.names == ("theta1", "theta2", "theta3", "theta4", "theta5")


def test_rolling_resistance_is_a_base_parameter_with_sign_in_Y(derived):
    model = derived("amigobot")
    reg = _reg(model)
    s = model.symbols
    j = reg.theta.index(s["N1"] * s["f1"])
    assert reg.Y[:, j] == sp.Matrix([sp.sign(s["alpha1_dot"]), 0])
    assert "f1" not in reg.known and "N1" not in reg.known


def test_perturbed_inertial_parameter_changes_theta_not_Y(derived):
    model = derived("amigobot_castor")
    reg = _reg(model)
    nominal, heavier = _values(model), _values(model, m3=1.2)
    t0, t1 = reg.theta_values(nominal), reg.theta_values(heavier)
    changed = np.flatnonzero(~np.isclose(t0, t1, rtol=1e-12))
    assert 0 in changed and len(changed) < len(t0)          # N1*f1 and others keep their value
    Y, lhs = regressor_function(reg, model), _lhs(model, reg, heavier)
    for state in _states(model, 20, seed=2):
        np.testing.assert_allclose(Y(*state) @ t1, lhs(*state), rtol=1e-9, atol=1e-12)
        assert not np.allclose(Y(*state) @ t0, lhs(*state), rtol=1e-6)


@pytest.mark.parametrize("name", ["amigobot", "amigobot_castor"])
def test_regressor_function_matches_symbolic_Y(derived, name):
    model = derived(name)
    reg = _reg(model)
    values = _values(model, r=1.1, l1=0.9)           # known geometry at other values too
    f = regressor_function(reg, model, {"r": values["r"], "l1": values["l1"]})
    point = {p.symbol: values[n] for n, p in model.parameters.items()}
    for q, u, ur, urd in _states(model, 5, seed=3):
        point.update(zip(model.q, q))
        point.update(zip(model.u, u))
        point.update(zip(reg.speeds_r, ur))
        point.update(zip(reg.accels_r, urd))
        exact = np.array(reg.Y.xreplace(point).evalf(), dtype=float)
        np.testing.assert_allclose(f(q, u, ur, urd), exact, rtol=1e-12, atol=1e-14)


def test_regressor_function_is_fast(derived):
    model = derived("amigobot_castor")
    reg = _reg(model)
    f = regressor_function(reg, model)
    state = next(_states(model, 1))
    # this thread's CPU time, not the wall clock: a loaded machine's other work is not counted
    start = time.thread_time()
    for _ in range(200):
        f(*state)
    assert (time.thread_time() - start) / 200 < 1e-3      # about 20 us here; 10 ms for a 100 Hz loop


def test_default_known_is_the_geometry(derived):
    known = set(default_known(derived("amigobot_castor")))
    assert {"r", "l1", "l2", "l3", "d", "rc", "g"} <= known
    assert not known & {"f1", "f2", "fc", "m1", "m3", "Iz3", "N1", "N3"}


def test_known_inertial_parameters_go_to_the_known_part(derived):
    """Only m3 unknown: one base parameter, everything else in y0."""
    model = derived("amigobot")
    s = model.symbols
    reg = regressor(model, known=[n for n in model.parameters if n != "m3"])
    assert reg.theta == (s["m3"] * s["r"] ** 2 / s["l1"] ** 2,)
    L = model.M * sp.Matrix(reg.accels_r) + model.C * sp.Matrix(reg.speeds_r) + model.F
    assert not is_zero(reg.y0)
    assert is_zero(reg.Y * sp.Matrix(reg.theta) + reg.y0 - L)
    values = _values(model, m3=0.7)
    f, lhs = regressor_function(reg, model, known_part=True), _lhs(model, reg, values)
    for state in _states(model, 5, seed=4):
        Y, y0 = f(*state)
        assert Y.shape == (2, 1) and y0.shape == (2,)
        np.testing.assert_allclose(Y @ reg.theta_values(values) + y0, lhs(*state), rtol=1e-9)


def test_default_known_part_is_zero(derived):
    assert all(_reg(derived(name)).y0.is_zero_matrix for name in ROBOTS)


def test_bad_known_parameters(derived):
    model = derived("amigobot")
    with pytest.raises(ValueError, match="not linear"):
        regressor(model, known=[])                  # l1 divides: not linear in l1
    with pytest.raises(ValueError, match="unknown parameter names"):
        regressor(model, known=["wheelbase"])


def test_theta_values_needs_every_parameter(derived):
    reg = _reg(derived("amigobot"))
    with pytest.raises(KeyError, match="N1"):
        reg.theta_values({"r": 0.05})


def test_a_structured_model_keeps_its_intermediates_in_Y(derived):
    """The trailer's model keeps named intermediates (the cart's heading rate and its
    rates): functions of q and the known geometry, so Y may hold them; Y theta is the
    written-out model at random states, and a heavier cart changes theta, not Y."""
    model = derived("tractor_trailer")
    reg = _reg(model)
    assert reg.Y.free_symbols & model.intermediates.symbols
    unknown = {p.symbol for n, p in model.parameters.items() if n not in reg.known}
    assert not any(e.free_symbols & unknown for _, e in model.intermediates.definitions)
    Y = regressor_function(reg, model)
    for scale in (1.0, 1.3):
        values = _values(model, mt=scale)
        lhs, theta = _lhs(model.expanded(), reg, values), reg.theta_values(values)
        for state in _states(model, 10):
            np.testing.assert_allclose(Y(*state) @ theta, lhs(*state), rtol=1e-9, atol=1e-12)
