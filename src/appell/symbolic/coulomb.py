"""The dry-friction (set-valued) part of F: F = F_0 + sum_j G_j sign(s_j), s_j = A_j u.

Rolling resistance N f sign(w) is Coulomb's law on a wheel's spin w.  Its torque
about an axis e with the rate s = e . omega_rel has the generalized force
-c sign(s) ds/du (virtual power), so each distinct sign(s_j) in F comes with a
column G_j = c_j A_j^T, and s_j is linear in the speeds.  Written this way the law
can be handled exactly: while s_j = 0 the wheel is stuck, sign(s_j) is replaced by
an unknown sigma_j in [-1, 1] and s_j = 0 is one more constraint,

    A_j u-dot + b_j = 0,   b_j = (ds_j/dq) D u,

which is what :mod:`appell.simulate.stick_slip` does.
"""
from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from ..errors import ModelError


@dataclass(frozen=True)
class CoulombTerms:
    """F = F0 + G sign(s) with s = A u; b = ds/dt - A u-dot."""
    slip: tuple[sp.Expr, ...]      # s_j(q, u)
    A: sp.Matrix                   # (nc, m) ds/du
    b: sp.Matrix                   # (nc, 1)
    G: sp.Matrix                   # (m, nc)
    F0: sp.Matrix                  # (m, 1) F without its sign terms


def coulomb_terms(model) -> CoulombTerms:
    """Split a model's F into its smooth part and its dry-friction terms."""
    m = len(model.u)
    atoms = sorted(model.F.atoms(sp.sign), key=sp.default_sort_key)
    marks = [sp.Dummy(f"sigma{j}") for j in range(len(atoms))]
    marked = model.F.xreplace(dict(zip(atoms, marks)))
    G = marked.jacobian(marks) if marks else sp.zeros(m, 0)
    F0 = marked.xreplace({s: 0 for s in marks})
    if G.has(*marks) or G.has(sp.sign):
        raise ModelError(f"{model.name}: F is not linear in its sign(...) terms; the "
                         "stick-slip law needs F = F0 + G sign(s)")
    slip = tuple(a.args[0] for a in atoms)
    u = sp.Matrix(model.u)
    A = sp.Matrix(slip).jacobian(u) if slip else sp.zeros(0, m)
    for j, s in enumerate(slip):
        if A[j, :].has(*model.u) or sp.expand(s - (A[j, :] * u)[0]) != 0:
            raise ModelError(f"{model.name}: the dry friction's sign({s}) is not of a speed "
                             "linear in the independent speeds")
    b = sp.Matrix([model.rate(s) for s in slip]) if slip else sp.zeros(0, 1)
    return CoulombTerms(slip, A, b, G, F0)
