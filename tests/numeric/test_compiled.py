"""appell.numeric: generated C and Python against each other and against SymPy."""
from __future__ import annotations

import os
import shlex
import shutil
import warnings

import numpy as np
import pytest
import sympy as sp

import appell
from appell.numeric import (
    CompiledModel,
    CompilerWarning,
    Data,
    c_emitter,
    codegen,
    compile_model,
    compiled,
)
from appell.numeric import cache as compile_cache

ROBOTS = ["amigobot", "amigobot_castor"]
STATES = 50
RTOL = 1e-12

_cc = shlex.split(os.environ.get("CC") or "cc")
requires_cc = pytest.mark.skipif(not _cc or shutil.which(_cc[0]) is None,
                                 reason="no C compiler on this machine")


def close(a, b, rtol=RTOL):
    """Relative to the size of the expected array (entries may vanish)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert a.shape == b.shape
    scale = max(float(np.max(np.abs(b))), 1e-300) if b.size else 1.0
    err = float(np.max(np.abs(a - b))) if b.size else 0.0
    assert err <= rtol * scale, f"max difference {err:.3e} > {rtol:g} * {scale:.3e}"


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("appell-cache")


@pytest.fixture(scope="module")
def models(derived, cache):
    """name -> {"c": CompiledModel, "numpy": CompiledModel}."""
    out = {}
    for name in ROBOTS:
        out[name] = {"numpy": compile_model(derived(name), backend="numpy")}
        if not (_cc and shutil.which(_cc[0])):
            continue
        out[name]["c"] = compile_model(derived(name), backend="c", cache_dir=cache)
    return out


def states(model, count=STATES, seed=0):
    rng = np.random.default_rng(seed)
    n, m, k = len(model.q), len(model.u), len(model.inputs)
    for _ in range(count):
        yield (rng.uniform(-np.pi, np.pi, n), rng.uniform(-3, 3, m),
               rng.uniform(-0.5, 0.5, k), rng.uniform(-2, 2, m))


class Reference:
    """The symbolic model evaluated by SymPy at 30 digits.

    The parameter values are put into the matrices once (``xreplace``); each
    state then substitutes coordinates, speeds and inputs and evaluates.
    """

    def __init__(self, model, overrides=None):
        self.model = model
        values = {p.symbol: p.value for p in model.parameters.values()}
        for name, v in (overrides or {}).items():
            values[model.parameters[name].symbol] = v
        values = {s: sp.Float(v, 30) for s, v in values.items()}
        u = sp.Matrix(model.u)
        self.M = model.M.xreplace(values)
        self.h = (model.C * u + model.F).xreplace(values)
        self.Q = model.Q.xreplace(values)
        self.qd = (model.D * u).xreplace(values)

    def _eval(self, matrix, q, u=(), tau=()):
        m = self.model
        point = {s: sp.Float(float(v), 30) for s, v in zip(m.q, q)}
        point.update({s: sp.Float(float(v), 30) for s, v in zip(m.u, u)})
        point.update({s: sp.Float(float(v), 30) for s, v in zip(m.inputs, tau)})
        return np.array(matrix.xreplace(point).evalf(30).tolist(), dtype=float)

    def mass(self, q):
        return self._eval(self.M, q)

    def bias(self, q, u):
        return self._eval(self.h, q, u).ravel()

    def inputs(self, q, tau):
        return self._eval(self.Q, q, tau=tau).ravel()

    def qdot(self, q, u):
        return self._eval(self.qd, q, u).ravel()

    def udot(self, q, u, tau):
        return np.linalg.solve(self.mass(q), self.inputs(q, tau) - self.bias(q, u))


def backends(models, name):
    got = models[name]
    if "c" not in got:
        pytest.skip("no C compiler on this machine")
    return got["c"], got["numpy"]


# --------------------------------------------------------------------------- agreement


@requires_cc
@pytest.mark.parametrize("name", ROBOTS)
def test_c_and_numpy_agree(models, derived, name):
    c, py = backends(models, name)
    assert (c.backend, py.backend) == ("c", "numpy")
    for q, u, tau, udot in states(derived(name)):
        for a, b in zip(c.forward_dynamics(q, u, tau), py.forward_dynamics(q, u, tau)):
            close(a, b)
        close(c.mass_matrix(q), py.mass_matrix(q))
        close(c.bias(q, u), py.bias(q, u))
        close(c.inputs(q, tau), py.inputs(q, tau))
        close(c.qdot(q, u), py.qdot(q, u))
        close(c.inverse_dynamics(q, u, udot), py.inverse_dynamics(q, u, udot))
        close(c.inverse_dynamics_generalized(q, u, udot),
              py.inverse_dynamics_generalized(q, u, udot))


@pytest.mark.parametrize("backend", ["c", "numpy"])
@pytest.mark.parametrize("name", ROBOTS)
def test_agrees_with_sympy(models, derived, name, backend):
    if backend not in models[name]:
        pytest.skip("no C compiler on this machine")
    cm, model = models[name][backend], derived(name)
    ref = Reference(model)
    for q, u, tau, udot in states(model, seed=1):
        M = ref.mass(q)
        h = ref.bias(q, u)
        close(cm.mass_matrix(q), M)
        close(cm.bias(q, u), h)
        close(cm.inputs(q, tau), ref.inputs(q, tau))
        qdot, ud = cm.forward_dynamics(q, u, tau)
        close(qdot, ref.qdot(q, u))
        close(ud, np.linalg.solve(M, ref.inputs(q, tau) - h))
        close(cm.inverse_dynamics(q, u, udot), M @ udot + h)      # Q = tau for these robots


@pytest.mark.parametrize("backend", ["c", "numpy"])
@pytest.mark.parametrize("name", ROBOTS)
def test_inverse_of_forward_returns_the_inputs(models, derived, name, backend):
    if backend not in models[name]:
        pytest.skip("no C compiler on this machine")
    cm = models[name][backend]
    for q, u, tau, _ in states(derived(name), seed=2):
        _, udot = cm.forward_dynamics(q, u, tau)
        close(cm.inverse_dynamics(q, u, udot), tau, rtol=1e-11)
        close(cm.inverse_dynamics_generalized(q, u, udot), cm.inputs(q, tau), rtol=1e-11)


def test_amigobot_input_map_is_the_identity(models):
    B, Q0 = models["amigobot"]["numpy"].input_map(np.zeros(5))
    assert np.array_equal(B, np.eye(2)) and np.array_equal(Q0, np.zeros(2))


@pytest.mark.parametrize("backend", ["c", "numpy"])
def test_rolling_resistance_vanishes_at_rest(models, backend):
    """sign(0) = 0: no friction force on a wheel at rest (amigobot: h = F at u = 0)."""
    if backend not in models["amigobot"]:
        pytest.skip("no C compiler on this machine")
    cm = models["amigobot"][backend]
    assert np.array_equal(cm.bias(np.ones(5), np.zeros(2)), np.zeros(2))
    p = cm.parameters
    F2 = p["N2"] * p["f2"]
    close(cm.bias(np.ones(5), np.array([0.0, 1e-300])), [0.0, F2], rtol=1e-12)


# --------------------------------------------------------------------------- Data and batch


@pytest.mark.parametrize("backend", ["c", "numpy"])
def test_data_buffers_are_reused_and_track_in_place_changes(models, derived, backend):
    if backend not in models["amigobot_castor"]:
        pytest.skip("no C compiler on this machine")
    cm = models["amigobot_castor"][backend]
    data = cm.create_data()
    assert isinstance(data, Data)
    (q, u, tau, _), (q2, u2, tau2, _) = list(states(derived("amigobot_castor"), 2, seed=3))
    qdot, udot = cm.forward_dynamics(q, u, tau, data)
    assert qdot is data.qdot and udot is data.udot
    first = udot.copy()
    # the same arrays changed in place: the pointers remembered must see the new values
    q[:], u[:], tau[:] = q2, u2, tau2
    _, udot_again = cm.forward_dynamics(q, u, tau, data)
    assert udot_again is data.udot
    close(udot_again, cm.forward_dynamics(q2.copy(), u2.copy(), tau2.copy())[1])
    assert not np.allclose(first, udot_again)
    assert cm.mass_matrix(q, data) is data.M
    assert cm.bias(q, u, data) is data.h
    # lists and other dtypes are converted, not remembered
    close(cm.forward_dynamics(q.tolist(), u.tolist(), tau.tolist(), data)[1], udot_again)


@pytest.mark.parametrize("backend", ["c", "numpy"])
def test_batch_matches_single_calls(models, derived, backend):
    if backend not in models["amigobot_castor"]:
        pytest.skip("no C compiler on this machine")
    cm = models["amigobot_castor"][backend]
    rows = list(states(derived("amigobot_castor"), 20, seed=4))
    Q, U, T = (np.array([r[i] for r in rows]) for i in range(3))
    qdot, udot = cm.forward_dynamics_batch(Q, U, T)
    assert qdot.shape == (20, cm.n) and udot.shape == (20, cm.m)
    for i, (q, u, tau, _) in enumerate(rows):
        a, b = cm.forward_dynamics(q, u, tau)
        assert np.array_equal(qdot[i], a) and np.array_equal(udot[i], b)


@pytest.mark.parametrize("backend", ["c", "numpy"])
def test_singular_mass_matrix_is_an_error(models, backend):
    if backend not in models["amigobot"]:
        pytest.skip("no C compiler on this machine")
    massless = models["amigobot"][backend].with_parameters(m1=0, m3=0, Iz1=0, Ix1=0, Iz3=0)
    with pytest.raises(appell.AppellError, match="singular"):
        massless.forward_dynamics(np.zeros(5), np.ones(2), np.ones(2))
    with pytest.raises(appell.AppellError, match="singular"):
        massless.forward_dynamics_batch(np.zeros((3, 5)), np.ones((3, 2)), np.ones((3, 2)))


@requires_cc
def test_an_indefinite_mass_matrix_falls_back_to_the_pivoting_solve(models, derived):
    """The C solves M u-dot = b by an unrolled LDL^T, which needs M positive definite; a
    non-physical M (a negative inertia: indefinite, not singular) takes the pivoting
    solve instead and gives what the NumPy backend gives."""
    c, py = backends(models, "amigobot")
    c, py = (b.with_parameters(Iz3=-0.5) for b in (c, py))
    for q, u, tau, _ in states(derived("amigobot"), count=5):
        assert np.linalg.eigvalsh(py.mass_matrix(q)).min() < 0
        for a, b in zip(c.forward_dynamics(q, u, tau), py.forward_dynamics(q, u, tau)):
            close(a, b)


def test_wrong_shapes_are_rejected(models):
    cm = models["amigobot"]["numpy"]
    with pytest.raises(ValueError, match=r"q: expected shape \(5,\)"):
        cm.forward_dynamics(np.zeros(4), np.zeros(2), np.zeros(2))
    with pytest.raises(ValueError):
        cm.forward_dynamics_batch(np.zeros((3, 5)), np.zeros((2, 2)), np.zeros((3, 2)))


# --------------------------------------------------------------------------- parameters


@pytest.mark.parametrize("backend", ["c", "numpy"])
@pytest.mark.parametrize("name", ROBOTS)
def test_with_parameters_follows_the_symbolic_model(models, derived, name, backend):
    if backend not in models[name]:
        pytest.skip("no C compiler on this machine")
    cm, model = models[name][backend], derived(name)
    before = compile_cache.compiler_invocations
    changes = {"m3": 2.5 * model.parameters["m3"].value, "l2": 0.07, "N1": 3.0}
    heavier = cm.with_parameters(**changes)
    assert compile_cache.compiler_invocations == before
    assert isinstance(heavier, CompiledModel) and heavier.backend == cm.backend
    assert heavier.parameters["m3"] == changes["m3"]
    assert cm.parameters["m3"] == model.parameters["m3"].value       # the original is unchanged
    ref = Reference(model, changes)
    for q, u, tau, _ in states(model, 10, seed=5):
        close(heavier.mass_matrix(q), ref.mass(q))
        close(heavier.bias(q, u), ref.bias(q, u))
        close(heavier.forward_dynamics(q, u, tau)[1], ref.udot(q, u, tau))
        assert not np.allclose(heavier.mass_matrix(q), cm.mass_matrix(q))
    with pytest.raises(appell.AppellError, match="no parameter mass"):
        cm.with_parameters(mass=1.0)


def test_compiled_model_is_immutable(models, derived):
    cm = models["amigobot"]["numpy"]
    with pytest.raises(AttributeError):
        cm.backend = "c"
    with pytest.raises(AttributeError):
        cm._values = None
    with pytest.raises(ValueError):
        cm.parameter_vector[0] = 1.0
    assert cm.coordinate_names == ("x_A", "y_A", "beta", "alpha1", "alpha2")
    assert cm.speed_names == ("alpha1_dot", "alpha2_dot")
    assert cm.input_names == ("M1", "M2")
    assert cm.parameter_names == (*derived("amigobot").parameters, "sign_smoothing_speed")
    assert cm.parameters == {**{n: p.value for n, p in derived("amigobot").parameters.items()},
                             "sign_smoothing_speed": 0.0}


# --------------------------------------------------------------------------- cache, fallback


@requires_cc
def test_second_compile_uses_the_cache(derived, tmp_path, monkeypatch):
    model = derived("amigobot")
    first = compile_model(model, backend="c", cache_dir=tmp_path)
    path = first.library_path
    assert path.parent == tmp_path and path.exists() and path.with_suffix(".c").exists()
    assert path.name.startswith("appell_amigobot_")
    mtime = path.stat().st_mtime_ns
    count = compile_cache.compiler_invocations

    def no_compiler(cmd):
        raise AssertionError("the compiler ran for a cached model")
    monkeypatch.setattr(compile_cache, "_run_compiler", no_compiler)
    monkeypatch.setenv("CC", "/nonexistent/cc")       # a cached library needs no compiler
    second = compile_model(model, backend="c", cache_dir=tmp_path)
    assert second.backend == "c" and second.library_path == path
    assert path.stat().st_mtime_ns == mtime and compile_cache.compiler_invocations == count
    q, u, tau = np.ones(5), np.ones(2), np.ones(2)
    close(second.forward_dynamics(q, u, tau)[1], first.forward_dynamics(q, u, tau)[1])


@requires_cc
def test_cache_directory_from_the_environment(derived, tmp_path, monkeypatch):
    monkeypatch.setenv("APPELL_CACHE_DIR", str(tmp_path / "env-cache"))
    cm = compile_model(derived("amigobot"), backend="c")
    assert cm.library_path.parent == tmp_path / "env-cache"


def test_fallback_to_numpy_without_a_compiler(derived, tmp_path, monkeypatch):
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    monkeypatch.setattr(compiled, "_warned", set())
    with pytest.warns(CompilerWarning, match="no C compiler found.*falling back to the NumPy"):
        cm = compile_model(derived("amigobot"), cache_dir=tmp_path / "cache")
    assert cm.backend == "numpy" and cm.library_path is None
    ref = Reference(derived("amigobot"))
    q, u, tau, _ = next(states(derived("amigobot"), seed=6))
    close(cm.forward_dynamics(q, u, tau)[1], ref.udot(q, u, tau))
    with warnings.catch_warnings():                      # warned once only
        warnings.simplefilter("error", CompilerWarning)
        assert compile_model(derived("amigobot_castor"), cache_dir=tmp_path / "cache").backend \
            == "numpy"


def test_failing_compiler_falls_back(derived, tmp_path, monkeypatch):
    monkeypatch.setenv("CC", shutil.which("false") or "false")
    monkeypatch.setattr(compiled, "_warned", set())
    if shutil.which("false") is None:
        pytest.skip("no `false` program")
    with pytest.warns(CompilerWarning, match="the C compiler failed"):
        cm = compile_model(derived("amigobot"), cache_dir=tmp_path)
    assert cm.backend == "numpy"
    assert not list(tmp_path.glob("*.so")) and not list(tmp_path.glob("*.tmp*"))


def test_backend_c_without_a_compiler_raises(derived, tmp_path, monkeypatch):
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    with pytest.raises(appell.AppellError, match="backend='c' is not available: no C compiler"):
        compile_model(derived("amigobot"), backend="c", cache_dir=tmp_path)
    with pytest.raises(appell.AppellError, match="unknown backend"):
        compile_model(derived("amigobot"), backend="fortran")


# --------------------------------------------------------------------------- sources


def test_sources_are_printed_from_cse(derived):
    model = derived("amigobot_castor")
    c = c_emitter.c_source(model)
    for signature in ("void appell_mass(const double *q, const double *p, double *M)",
                      ("int appell_forward(const double *q, const double *u, const double *tau, "
                       "const double *p, double *qdot, double *udot)"),
                      "int appell_forward_batch(int count,",
                      ("void appell_inverse(const double *q, const double *u, "
                       "const double *udot, const double *p, double *Q)")):
        assert signature in c
    assert "const double t0 = " in c and "(x > 0.0) - (x < 0.0)" in c and "#include <math.h>" in c
    py = codegen.numpy_source(model)
    compile(py, "<generated>", "exec")
    assert "t0 = " in py and "math.cos(q[5])" in py and "_sign(" in py
    namespace = {}
    exec(compile(py, "<generated>", "exec"), namespace)
    assert [namespace["_sign"](x, 0.0) for x in (-2.0, 0.0, -0.0, 3.0)] == [-1.0, 0.0, 0.0, 1.0]
    assert namespace["_sign"](1e-3, 1e-3) == pytest.approx(np.tanh(1.0), rel=1e-15)
    lay = codegen.layout(model)
    assert lay.coordinates == tuple(s.name for s in model.q)
    assert lay.parameters == (*model.parameters, codegen.SIGN_SMOOTHING) and lay.square_inputs


def test_compile_model_takes_a_robot_name(tmp_path):
    cm = compile_model("amigobot", backend="numpy")
    assert cm.name == "amigobot" and cm.m == 2


# --------------------------------------------------------------------------- q-ddot, RK4 loop, sign


@pytest.mark.parametrize("backend", ["c", "numpy"])
@pytest.mark.parametrize("name", ROBOTS)
def test_qddot_is_the_time_derivative_of_qdot(models, derived, name, backend):
    """q-ddot(q, u, u-dot) against a central difference of D(q(t)) u(t) along a motion."""
    if backend not in models[name]:
        pytest.skip("no C compiler on this machine")
    cm = models[name][backend]
    for q, u, _, udot in states(derived(name), 5, seed=11):
        h = 1e-6
        ahead = cm.qdot(q + h * cm.qdot(q, u), u + h * udot)
        behind = cm.qdot(q - h * cm.qdot(q, u), u - h * udot)
        close(cm.qddot(q, u, udot), (ahead - behind) / (2 * h), rtol=1e-7)


@pytest.mark.parametrize("name", ROBOTS)
def test_rk4_batch_steps_exactly_like_the_python_rk4(models, derived, name):
    """Bit for bit: the loop in C (or generated Python) and simulate(method='rk4')."""
    from appell.simulate import simulate
    for backend, cm in models[name].items():
        rows = list(states(derived(name), 3, seed=5))
        x = np.array([np.concatenate([q, 0.1 * u]) for q, u, _, _ in rows])
        tau = np.array([t for _, _, t, _ in rows])
        start = x.copy()
        assert cm.rk4_batch(x, tau, 0.01, 50) == 0
        for i in range(len(rows)):
            run = simulate(cm, start[i, :cm.n], start[i, cm.n:], tau[i], 0.5, method="rk4",
                           dt=0.01, friction="sign")
            assert np.array_equal(x[i], np.concatenate([run.q[-1], run.u[-1]])), backend


@pytest.mark.parametrize("backend", ["c", "numpy"])
def test_rk4_batch_takes_one_parameter_set_per_row(models, backend):
    if backend not in models["amigobot"]:
        pytest.skip("no C compiler on this machine")
    cm = models["amigobot"][backend]
    heavy = cm.with_parameters(m3=7.0, Iz3=0.1)
    P = np.array([cm.parameter_vector, heavy.parameter_vector])
    x = np.zeros((2, cm.n + cm.m))
    tau = np.array([[0.05, 0.04], [0.05, 0.04]])
    cm.rk4_batch(x, tau, 0.01, 100, parameters=P)
    alone = np.zeros((1, cm.n + cm.m))
    heavy.rk4_batch(alone, tau[:1], 0.01, 100)
    assert np.array_equal(x[1], alone[0])
    assert abs(x[1, 0]) < abs(x[0, 0])          # the heavier robot went less far


@pytest.mark.parametrize("backend", ["c", "numpy"])
def test_rk4_batch_reports_rows_that_diverge(models, backend):
    if backend not in models["amigobot"]:
        pytest.skip("no C compiler on this machine")
    cm = models["amigobot"][backend]
    x = np.zeros((3, cm.n + cm.m))
    tau = np.array([[0.05, 0.04], [np.inf, 0.0], [0.0, 0.0]])
    status = np.zeros(3, dtype=np.int32)
    assert cm.rk4_batch(x, tau, 0.01, 10, status=status) == 1
    assert status.tolist() == [0, 1, 0]
    assert np.all(np.isfinite(x)) and np.all(x[1] == 0)       # the bad row kept its start
    moved = x.copy()
    assert cm.rk4_batch(x, tau, 0.01, 10, status=status) == 1   # skipped, not retried
    assert np.array_equal(x[1], moved[1]) and not np.array_equal(x[0], moved[0])
    with pytest.raises(ValueError, match="C-contiguous float64"):
        cm.rk4_batch(np.zeros((3, 2)), tau, 0.01, 10)


@pytest.mark.parametrize("backend", ["c", "numpy"])
def test_sign_smoothing_is_tanh_of_speed_over_scale(models, backend):
    """F = N f sign(w) exactly by default; N f tanh(w / s) with sign_smoothing_speed = s."""
    if backend not in models["amigobot"]:
        pytest.skip("no C compiler on this machine")
    cm = models["amigobot"][backend]
    p = cm.parameters
    q, u = np.zeros(cm.n), np.array([2e-4, -5e-4])
    lever = np.array([p["N1"] * p["f1"], p["N2"] * p["f2"]])
    coriolis = cm.bias(q, u) - lever * np.sign(u)         # C u, tiny at these speeds
    assert np.max(np.abs(coriolis)) < 1e-6
    smooth = cm.with_parameters(sign_smoothing_speed=1e-3)
    close(smooth.bias(q, u) - coriolis, lever * np.tanh(u / 1e-3), rtol=1e-10)
    close(smooth.bias(q, [3.0, -3.0]), cm.bias(q, [3.0, -3.0]), rtol=1e-12)
