"""The Appell-Maggi model of every built-in robot equals an independent Kane derivation."""
import ast
import dataclasses
import inspect

import pytest
import sympy as sp

import appell
from appell.verify import kane as kane_module
from appell.verify.compare import numerically_equal, symbolically_equal
from appell.verify.kane import KaneResult, kane_equations_agree, kane_model


def _is_slow(name: str) -> bool:
    """Castor robots take minutes to derive; their comparison is numeric."""
    return any(w.kind == "castor" for w in appell.load_robot(name).wheels)


def _steered(name: str) -> bool:
    """KanesMethod's raw output for steered wheels is too large to simplify: those robots
    are compared with Kane's eliminations done in numbers (tests/robots/test_steered.py)."""
    return any(w.kind == "steered" for w in appell.load_robot(name).wheels)


ROBOTS = [pytest.param(n, marks=[pytest.mark.slow] if _is_slow(n) else [], id=n)
          for n in appell.builtin_robots() if not _steered(n)]

_CACHE: dict[str, tuple] = {}


def derived(name: str):
    """(spec, Appell-Maggi model, Kane result), derived once per robot."""
    if name not in _CACHE:
        spec = appell.load_robot(name)
        _CACHE[name] = (spec, appell.derive(spec), kane_model(spec))
    return _CACHE[name]


def _method(name: str) -> str:
    """Numeric for castor robots (slow) and for structured models (trailers)."""
    return "numeric" if _is_slow(name) or appell.load_robot(name).trailers else "symbolic"


def test_amigobot_is_checked_symbolically():
    assert "amigobot" in appell.builtin_robots()
    assert _method("amigobot") == "symbolic"


@pytest.mark.parametrize("name", ROBOTS)
def test_kane_result_shape(name):
    spec, model, kane = derived(name)
    n = len(spec.independent_speeds)
    assert isinstance(kane, KaneResult)
    assert kane.mass_matrix.shape == (n, n) and kane.forcing.shape == (n, 1)
    assert kane.u == tuple(model.u) and kane.u_dot == tuple(model.u_dot)
    # Only appell's plain symbols: no functions of time, no dependent speeds left.
    dependent = {s for s in model.qd if s not in model.u}
    for e in (*kane.mass_matrix, *kane.forcing):
        assert not e.atoms(sp.Derivative) and not e.atoms(sp.core.function.AppliedUndef)
        assert not e.free_symbols & dependent


@pytest.mark.parametrize("name", ROBOTS)
def test_mass_matrix_equals_kane(name):
    spec, model, kane = derived(name)
    if _method(name) == "symbolic":
        assert symbolically_equal(model.M, kane.mass_matrix)
    else:
        assert numerically_equal(model.M, kane.mass_matrix, values=model.system.values,
                                 points=20, digits=50, intermediates=model.intermediates)


@pytest.mark.parametrize("name", ROBOTS)
def test_equations_agree_with_kane(name):
    spec, model, kane = derived(name)
    assert kane_equations_agree(model, spec, _method(name), kane=kane)
    if _method(name) == "symbolic":
        assert kane_equations_agree(model, spec, "numeric", kane=kane)


def test_amigobot_forcing_is_the_papers():
    """Q - C u - F: drive torques, rolling resistance and the l2 centripetal terms."""
    spec, model, kane = derived("amigobot")
    s = model.symbols
    a1, a2 = s["alpha1_dot"], s["alpha2_dot"]
    k = s["l2"] * s["m3"] * s["r"] ** 3 / (4 * s["l1"] ** 2)
    expected = sp.Matrix([
        s["M1"] - s["N1"] * s["f1"] * sp.sign(a1) + k * a2 * (a1 - a2),
        s["M2"] - s["N2"] * s["f2"] * sp.sign(a2) + k * a1 * (a2 - a1)])
    assert sp.simplify(kane.forcing - expected) == sp.zeros(2, 1)


@pytest.mark.parametrize("method", ["symbolic", "numeric"])
def test_a_wrong_mass_matrix_is_detected(method):
    spec, model, kane = derived("amigobot")
    M = model.M.copy()
    M[0, 1] = M[1, 0] = -M[0, 1]           # one sign swapped
    wrong = dataclasses.replace(model, M=M)
    assert not kane_equations_agree(wrong, spec, method, kane=kane)


@pytest.mark.parametrize("method", ["symbolic", "numeric"])
def test_a_wrong_forcing_is_detected(method):
    spec, model, kane = derived("amigobot")
    assert not kane_equations_agree(dataclasses.replace(model, C=sp.zeros(2, 2)), spec,
                                    method, kane=kane)
    F = model.F.copy()
    F[0] = -F[0]                           # rolling resistance helping the motion
    assert not kane_equations_agree(dataclasses.replace(model, F=F), spec, method, kane=kane)


def test_unknown_method_is_refused():
    spec, model, kane = derived("amigobot")
    with pytest.raises(ValueError, match="method"):
        kane_equations_agree(model, spec, "guess", kane=kane)


def test_kane_kinematics_are_independent_of_appell():
    """The adapter must not reuse appell's kinematics or robot builder."""
    tree = ast.parse(inspect.getsource(kane_module))
    imported = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            imported.add("." * node.level + (node.module or ""))
        elif isinstance(node, ast.Import):
            imported.update(a.name for a in node.names)
    forbidden = ("kinematics", "build", "constraints", "gibbs", "maggi", "appell.symbolic")
    assert not [m for m in imported if any(f in m for f in forbidden)], imported


@pytest.mark.slow
def test_kane_on_a_mechanical_system_agrees_with_appell():
    """KanesMethod on the same MechanicalSystem (appell.verify.kane_system): the castor robot
    and a tractor with one trailer, simplified to zero against appell's model."""
    from appell.examples import tractor_with_trailers
    from appell.symbolic.simplify import is_zero
    from appell.verify.kane_system import kane_system_model
    for system in (appell.build_system(appell.load_robot("amigobot_castor")),
                   tractor_with_trailers(1)):
        model = appell.derive(system).expanded()
        kane = kane_system_model(system)
        assert kane.u == tuple(model.u)
        assert is_zero(kane.mass_matrix - model.M)
        assert is_zero(kane.forcing - (model.Q - model.C * sp.Matrix(model.u) - model.F))
