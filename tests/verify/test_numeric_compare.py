"""The numeric comparison evaluates compiled mpmath functions: it does not simplify."""
from __future__ import annotations

import sympy as sp

from appell.verify import compare


def test_the_numeric_comparison_neither_simplifies_nor_substitutes(monkeypatch, derived):
    """nsimplify (PSLQ on each parameter) and xreplace-then-N of each entry made
    `verify --numeric` slower than the symbolic check it is the shortcut for."""
    model = derived("amigobot_castor")

    def refused(*args, **kwargs):
        raise AssertionError("the numeric comparison called a symbolic routine")

    monkeypatch.setattr(sp, "nsimplify", refused)
    monkeypatch.setattr(sp.Matrix, "xreplace", refused, raising=False)
    monkeypatch.setattr(sp.Expr, "xreplace", refused, raising=False)
    assert compare.model_equal(model, model.M, model.M.T, numeric=True)
    wrong = model.M.copy()
    wrong[0, 0] += sp.Rational(1, 10**20) * model.q[2]
    assert not compare.model_equal(model, model.M, wrong, numeric=True)
