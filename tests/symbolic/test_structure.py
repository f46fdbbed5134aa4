"""Chains solved block by block, with named intermediates (appell.symbolic.structure)."""
import numpy as np
import pytest
import sympy as sp

import appell
from appell.examples import tractor_with_trailers
from appell.numeric import compile_model
from appell.symbolic.simplify import is_zero
from appell.symbolic.structure import expansion, matched_blocks, solve_dependent
from appell.verify.compare import max_difference
from appell.verify.lagrange import forward_dynamics_agree
from appell.verify.report import skew_symmetry_holds


def test_blocks_come_after_the_blocks_they_mention():
    a, b, c, d = sp.symbols("a b c d", positive=True)
    # rows and columns shuffled: column 2 alone, then {0, 3} (coupled), then column 1
    Jd = sp.Matrix([[0, 0, c, 0],
                    [a, 0, b, 1],
                    [0, d, 0, a],
                    [1, 0, 0, b]])
    blocks = matched_blocks(Jd)
    assert [sorted(cols) for _, cols in blocks] == [[2], [0, 3], [1]]
    seen = set()
    for rows, cols in blocks:
        mentioned = {j for r in rows for j in range(4) if Jd[r, j] != 0}
        assert mentioned - set(cols) <= seen
        seen |= set(cols)


def test_solving_by_blocks_names_only_the_middle_of_a_chain():
    a, b, c = sp.symbols("a b c", positive=True)
    # x0 = 1/a; x1 from x0; x2 from x1: only x1 is both fed and feeding
    Jd = sp.Matrix([[a, 0, 0], [b, 1, 0], [0, c, 1]])
    rhs = sp.Matrix([1, 0, 0])
    X, inter = solve_dependent(Jd, rhs)
    assert len(inter.definitions) == 1
    z, value = inter.definitions[0]
    assert X[1] == z and is_zero(value + b / a)
    assert is_zero(X.xreplace(expansion(inter)) - Jd.LUsolve(rhs))


def test_robot_files_keep_the_canonical_form(derived):
    for robot in ("amigobot", "amigobot_castor"):
        assert not derived(robot).intermediates


@pytest.fixture(scope="module")
def two_trailers():
    return appell.derive(tractor_with_trailers(2))


@pytest.mark.slow
def test_a_chain_of_two_trailers_expands_to_the_canonical_model(two_trailers):
    """The structured model written out is exactly the one derived without naming."""
    model = two_trailers
    assert model.intermediates and model.M.free_symbols & model.intermediates.symbols
    plain = appell.derive(model.system, structured=False)
    assert not plain.intermediates
    full = model.expanded()
    for name in ("D", "M", "C", "F", "Q"):
        assert is_zero(getattr(full, name) - getattr(plain, name)), name


@pytest.mark.slow
def test_structured_model_agrees_with_lagrange_and_keeps_the_skew_symmetry(two_trailers):
    assert forward_dynamics_agree(two_trailers, points=3, digits=40) < 1e-25
    assert skew_symmetry_holds(two_trailers)
    broken = sp.Matrix(two_trailers.C)
    broken[0, 1] += two_trailers.intermediates.definitions[0][0] * two_trailers.u[0]
    with_error = type(two_trailers).__new__(type(two_trailers))
    with_error.__dict__.update(two_trailers.__dict__)
    object.__setattr__(with_error, "C", broken)
    assert not skew_symmetry_holds(with_error)


def test_absolute_and_relative_headings_give_the_same_motion():
    """psi_1 = beta + theta_1: the same robot in two sets of coordinates."""
    absolute = compile_model(appell.derive(tractor_with_trailers(1)))
    relative = compile_model(appell.derive(tractor_with_trailers(1, headings="relative")))
    names = list(relative.coordinate_names)
    rng = np.random.default_rng(3)
    for _ in range(5):
        q_rel = rng.uniform(-np.pi, np.pi, len(names))
        q_abs = q_rel.copy()
        q_abs[names.index("theta1")] += q_rel[names.index("beta")]
        u, tau = rng.uniform(-2, 2, 2), rng.uniform(-0.1, 0.1, 2)
        qd_a, ud_a = absolute.forward_dynamics(q_abs, u, tau)
        qd_r, ud_r = relative.forward_dynamics(q_rel, u, tau)
        np.testing.assert_allclose(ud_a, ud_r, atol=1e-12)
        i = names.index("theta1")
        assert qd_a[i] == pytest.approx(qd_r[i] + qd_r[names.index("beta")], abs=1e-12)


@pytest.mark.slow
def test_three_trailers_coast_with_constant_kinetic_energy():
    """No torque and no rolling resistance: the constraints do no work."""
    model = appell.derive(tractor_with_trailers(3))
    # the NumPy backend: the C of a model this size takes longer to generate and build
    # (19 s) than its whole check; the C backend is checked against it on every robot
    numeric = compile_model(model, backend="numpy").with_parameters(ft=0.0, f1=0.0, f2=0.0)
    from scipy.integrate import solve_ivp
    n = numeric.n

    def rhs(t, x):
        qd, ud = numeric.forward_dynamics(x[:n], x[n:], np.zeros(2))
        return np.concatenate([qd, ud])

    energy = lambda x: 0.5 * x[n:] @ numeric.mass_matrix(x[:n]) @ x[n:]
    x0 = np.concatenate([np.zeros(n), [6.0, 2.0]])
    x0[list(numeric.coordinate_names).index("psi2")] = 0.4
    run = solve_ivp(rhs, (0, 10), x0, method="DOP853", rtol=1e-12, atol=1e-12)
    assert run.success
    e = [energy(x) for x in run.y.T]
    assert max(abs(v - e[0]) for v in e) < 1e-12 * max(e[0], 1.0)
    assert np.ptp(run.y[list(numeric.coordinate_names).index("psi3")]) > 0.1   # it turned


def test_structured_zero_tests_see_the_intermediates(two_trailers):
    inter = two_trailers.intermediates
    z, value = inter.definitions[0]
    values = two_trailers.system.values
    assert max_difference(z, value, values=values, points=3, intermediates=inter) < 1e-40
    assert max_difference(z, 2 * value, values=values, points=3, intermediates=inter) > 1e-6


def test_the_printers_define_every_intermediate(two_trailers):
    """A structured model's text, LaTeX and JSON carry the intermediates' definitions."""
    import json
    from appell.printing import to_json, to_latex, to_text
    definitions = two_trailers.intermediates.definitions
    text = to_text(two_trailers)
    for k, (z, _) in enumerate(definitions, start=1):
        assert f"Z[{k},1] = {z.name}\n" in text
    rows = json.loads(to_json(two_trailers))["Z"]
    assert [row[0] for row in rows] == [z.name for z, _ in definitions]
    assert [row[1] for row in rows] == [sp.sstr(e) for _, e in definitions]
    assert "named intermediates" in to_latex(two_trailers)
