"""Source code from a derived model: Python (math) and C99, same functions, same layout.

Pure functions of a :class:`~appell.symbolic.model.DynamicModel`; nothing here
compiles or loads anything (that is :mod:`appell.numeric.backends`).  Every
expression goes through ``sympy.cse`` and is printed by SymPy's own code
printers (``PythonCodePrinter``, ``C99CodePrinter``).

Argument layout
---------------
All arrays are flat ``double`` arrays (NumPy float64, C ``double*``):

========  =====  ==============================================================
name      size   contents
========  =====  ==============================================================
``q``     n      every coordinate, in the order of ``model.q``
``u``     m      the independent speeds, in the order of ``model.u``
``udot``  m      their derivatives, same order (``model.u_dot``)
``tau``   k      the inputs (drive torques), in the order of ``model.inputs``
``p``     np     parameter values, in the order of ``model.parameters``
``qdot``  n      output: q-dot = D(q) u
``M``     m*m    output: mass matrix, row-major
``h``     m      output: h = C(q, u) u + F(q, u)
``Q``     m      output: generalized input forces Q(q, tau)
``B``     m*k    output: dQ/dtau, row-major (Q = B tau + Q0, Q affine in tau)
``Q0``    m      output: Q at tau = 0
========  =====  ==============================================================

Functions (the same names, arguments and meaning in both languages; the C
``int`` results are 0 on success):

* ``appell_qdot(q, u, p, qdot)``
* ``appell_mass(q, p, M)``
* ``appell_bias(q, u, p, h)``
* ``appell_inputs(q, tau, p, Q)``
* ``appell_input_map(q, p, B, Q0)``
* ``appell_friction(q, u, p, f)``: the dry-friction terms of F = F0 + G sign(s)
  (:mod:`appell.symbolic.coulomb`), nc of them, stacked in ``f``: the slip speeds s
  (nc), G (m x nc), A = ds/du (nc x m), b = ds/dt - A u-dot (nc), h0 = C u + F0 (m)
  and w0 = u . F0 (1), :func:`friction_size` numbers in all.
* ``appell_forward(q, u, tau, p, qdot, udot) -> int``: q-dot and the solution
  of M u-dot = Q - h by Gaussian elimination with partial pivoting; 1 (and
  u-dot = NaN) when M is singular (a pivot below 1e-14 times its largest entry,
  or not finite).
* ``appell_forward_batch(count, q, u, tau, p, qdot, udot) -> int``: the same
  for ``count`` rows stacked row-major (q is count x n, ...), one shared ``p``;
  returns the number of rows whose M was singular.
* ``appell_inverse(q, u, udot, p, Q)``: the generalized forces needed,
  Q = M u-dot + C u + F.
* ``appell_inverse_inputs(q, u, udot, p, tau) -> int``: the inputs giving
  them, B tau = M u-dot + C u + F - Q0; 1 when B is singular, 2 when the
  model has no square affine input map (k != m or Q not affine in tau).
* ``appell_qddot(q, u, udot, p, qddot)``: q-ddot = D u-dot + D-dot u (n).
* ``appell_rk4_batch(count, steps, dt, x, tau, p, p_stride, status) -> int``:
  ``steps`` classical RK4 steps of ``dt`` for each of ``count`` states x = (q, u)
  (rows of n + m, in place), tau held; row i uses the parameters at
  ``p + i * p_stride`` (stride 0: one shared set).  ``status`` (count ints):
  rows with a nonzero status are skipped; a row stopped by a singular M or a
  non-finite state gets status 1 and keeps its last finite state.  Returns the
  number of rows with a nonzero status.
* C only: ``appell_rk4_modes_batch(count, steps, dt, x, mode, tau, p, p_stride, status,
  switches) -> int``: the same RK4 with rolling resistance's stick-slip law
  (:mod:`appell.simulate.stick_slip`'s ``integrate_rk4``, step for step): ``mode``
  (count x max(nc, 1) ints, kept across calls; 2 on entry: decide from the state) holds
  each term's mode (+1, -1 sliding, 0 stuck), ``switches`` (count long longs, int64) counts the
  switches; ``appell_forward_modes(q, u, tau, p, mode, qdot, udot, sigma) -> int``: one
  evaluation of those dynamics (sigma: the stuck terms' holding fractions).
* C only: ``appell_dims(int *dims)`` writes n, m, k, np; ``appell_threads(n)`` sets
  the OpenMP threads of ``appell_rk4_batch`` (n > 0) and returns the number in use.

``sign(x)`` (dry friction, e.g. rolling resistance N f sign(w)) is exact,
``(x > 0) - (x < 0)`` with sign(0) = 0, while the extra last parameter
``sign_smoothing_speed`` is 0 (its default); when it is s > 0 it becomes
tanh(x / s), a documented regularization for integrators that cannot step
over the jump (see :func:`appell.simulate.simulate`).

This module holds what both languages share (the :class:`Layout`, the model's matrices
in array elements, the common-subexpression blocks) and the Python emitter; the C
emitter is :mod:`appell.numeric.c_emitter`, the linear solves both print
:mod:`appell.numeric.solve`, the RK4 batch loops :mod:`appell.numeric.batch_loops`.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import sympy as sp
from sympy.printing.pycode import PythonCodePrinter

from ..errors import AppellError
from ..escaping import comment_text
from ..symbolic.coulomb import coulomb_terms
from .batch_loops import python_rk4
from .solve import python_solve

__all__ = ["Expressions", "Layout", "comment_text_lines", "element_assignments", "expressions",
           "friction_size", "inverse_rhs", "layout", "numpy_source", "printed_block"]

GENERATOR_VERSION = 7
SIGN_SMOOTHING = "sign_smoothing_speed"


@dataclass(frozen=True)
class Layout:
    """Names and sizes of the arrays a generated function takes."""
    name: str
    coordinates: tuple[str, ...]
    speeds: tuple[str, ...]
    inputs: tuple[str, ...]
    parameters: tuple[str, ...]
    affine_inputs: bool          # Q = B(q) tau + Q0(q)
    square_inputs: bool          # affine and k == m: the inverse gives tau
    pose: tuple[str, ...] = ()   # the planar pose among the coordinates (x, y, heading)
    friction_slips: tuple[str, ...] = ()   # the dry-friction terms' slip speeds s_j (printed)

    @property
    def n(self) -> int:
        return len(self.coordinates)

    @property
    def m(self) -> int:
        return len(self.speeds)

    @property
    def k(self) -> int:
        return len(self.inputs)

    @property
    def friction_terms(self) -> int:
        """nc: the dry-friction terms sign(s_j) of F."""
        return len(self.friction_slips)

    @property
    def n_parameters(self) -> int:
        return len(self.parameters)

    def describe(self) -> str:
        rows = [("q", self.coordinates), ("u", self.speeds), ("tau", self.inputs),
                ("p", self.parameters)]
        return "\n".join(f"{a}[{len(names)}] = {{{', '.join(names)}}}" for a, names in rows)


@dataclass(frozen=True)
class Expressions:
    """The model's matrices in array elements q[i], u[j], tau[l], p[r], udot[j]."""
    layout: Layout
    qdot: tuple[sp.Expr, ...]        # n
    M: tuple[sp.Expr, ...]           # m*m row-major
    h: tuple[sp.Expr, ...]           # m
    Q: tuple[sp.Expr, ...]           # m
    B: tuple[sp.Expr, ...]           # m*k row-major
    Q0: tuple[sp.Expr, ...]          # m
    udot: tuple[sp.Expr, ...]        # the array elements udot[j]
    qddot: tuple[sp.Expr, ...]       # n: D udot + D-dot u
    friction: tuple[sp.Expr, ...]    # s (nc), G (m*nc), A (nc*m), b (nc), h0 (m), w0 (1)
    # z[i] = expression in q, p and earlier z: a chain's named intermediates, in order
    intermediates: tuple[sp.Expr, ...] = ()


def friction_size(lay: Layout) -> int:
    """Length of appell_friction's output: s, G, A, b, h0, w0."""
    nc, m = lay.friction_terms, lay.m
    return nc + 2 * m * nc + nc + m + 1


def layout(model) -> Layout:
    """The argument layout of the functions generated from ``model``."""
    return expressions(model).layout


def expressions(model) -> Expressions:
    # DynamicModel is a frozen dataclass with eq=False: hashable by identity.
    return _expressions_cached(model)


@lru_cache(maxsize=32)
def _expressions_cached(model) -> Expressions:
    n, m, k = len(model.q), len(model.u), len(model.inputs)
    params = list(model.parameters.values())
    qb = sp.IndexedBase("q", shape=(n,))
    ub = sp.IndexedBase("u", shape=(m,))
    udb = sp.IndexedBase("udot", shape=(m,))
    tb = sp.IndexedBase("tau", shape=(max(k, 1),))
    pb = sp.IndexedBase("p", shape=(len(params) + 1,))
    q_map = {s: qb[i] for i, s in enumerate(model.q)}
    u_map = {s: ub[i] for i, s in enumerate(model.u)}
    t_map = {s: tb[i] for i, s in enumerate(model.inputs)}
    p_map = {par.symbol: pb[i] for i, par in enumerate(params)}
    definitions = model.intermediates.definitions
    zb = sp.IndexedBase("z", shape=(max(len(definitions), 1),))
    z_map = {z: zb[i] for i, (z, _) in enumerate(definitions)}

    def convert(matrix: sp.Matrix, what: str, *allowed: dict) -> list[sp.Expr]:
        mapping = {}
        for a in allowed:
            mapping.update(a)
        stray = sp.Matrix(matrix).free_symbols - set(mapping)
        if stray:
            names = ", ".join(sorted(s.name for s in stray))
            raise AppellError(f"{model.name}: {what} depends on {names}, which is not "
                              "among the coordinates, independent speeds, inputs and "
                              "parameters its numeric function takes")
        return [e.xreplace(mapping) for e in sp.Matrix(matrix)]

    q_map = {**q_map, **z_map}          # the intermediates are functions of q
    z_defs = convert(sp.Matrix([e for _, e in definitions]), "an intermediate", q_map, p_map)
    u_vec = sp.Matrix(model.u)
    qdot = convert(model.D * u_vec, "D", q_map, u_map, p_map)
    qddot = convert(model.D * sp.Matrix(model.u_dot) + _D_dot(model) * u_vec, "D-dot",
                    q_map, u_map, p_map, {s: udb[j] for j, s in enumerate(model.u_dot)})
    M = convert(model.M, "M", q_map, p_map)
    h = convert(model.C * u_vec + model.F, "C u + F", q_map, u_map, p_map)
    smoothing = any(e.has(sp.sign) for e in h)
    if smoothing:       # one more runtime parameter: sign(x) -> tanh(x / p[last]) when > 0
        sign_speed = pb[len(params)]
        h = [e.replace(sp.sign, lambda x: SmoothSign(x, sign_speed)) for e in h]
    dry = coulomb_terms(model)
    h0 = model.C * u_vec + dry.F0
    friction = convert(sp.Matrix([*dry.slip, *dry.G, *dry.A, *dry.b, *h0,
                                  (u_vec.T * dry.F0)[0]]), "the dry-friction terms",
                       q_map, u_map, p_map)
    Q = convert(model.Q, "Q", q_map, t_map, p_map)
    Qm = sp.Matrix(Q)
    taus = [tb[i] for i in range(k)]
    Bm = Qm.jacobian(taus) if k else sp.zeros(m, 0)
    Q0m = Qm.xreplace({t: 0 for t in taus})
    affine = not any(e.has(tb) for e in Bm) and all(
        sp.expand(e) == 0 for e in (Qm - Bm * sp.Matrix(taus) - Q0m)) if k else True
    lay = Layout(
        name=model.name,
        coordinates=tuple(s.name for s in model.q),
        speeds=tuple(s.name for s in model.u),
        inputs=tuple(s.name for s in model.inputs),
        parameters=tuple(par.name for par in params) + ((SIGN_SMOOTHING,) if smoothing else ()),
        affine_inputs=bool(affine),
        square_inputs=bool(affine and k == m and k > 0),
        pose=tuple(getattr(model.system, "pose", ())),
        friction_slips=tuple(sp.sstr(e) for e in dry.slip))
    return Expressions(lay, tuple(qdot), tuple(M), tuple(h), tuple(Q),
                        tuple(Bm) if affine else (), tuple(Q0m) if affine else (),
                        tuple(udb[j] for j in range(m)), tuple(qddot), tuple(friction),
                        tuple(z_defs))


def _D_dot(model) -> sp.Matrix:
    """d D / dt along q-dot = D u: sum over j of (dD/dq_j) (D u)_j (and the intermediates')."""
    return model.rate(model.D)


class SmoothSign(sp.Function):
    """sign(x) where the speed scale s is 0, else tanh(x / s): the printed form of the
    dry-friction sign with its runtime smoothing parameter."""
    nargs = 2


# ----------------------------------------------------------------------------
# Printers


class _PythonPrinter(PythonCodePrinter):
    """math-module Python; sign(x) through the module's ``_sign`` (sign(0) = 0)."""

    def _print_sign(self, expr):
        return f"_sign({self._print(expr.args[0])}, 0.0)"

    def _print_SmoothSign(self, expr):
        return f"_sign({self._print(expr.args[0])}, {self._print(expr.args[1])})"


def _python_printer():
    return _PythonPrinter({"fully_qualified_modules": True, "strict": True})


def printed_block(printer, assignments, statement, temp, intermediates=(), declare=None
           ) -> list[str]:
    """cse over the expressions of ``assignments`` [(target, expr)], then print.

    ``temp`` formats a temporary's definition and ``statement`` an assignment,
    each from (name, printed expression).  The ``intermediates`` z[i] that the
    expressions need (directly or through other intermediates) are computed
    first, in order, into the array that ``declare(size)`` declares.
    """
    if not assignments:
        return []
    exprs = [sp.sympify(e, strict=True) for _, e in assignments]
    lines = []
    needed = _needed_intermediates(exprs, intermediates)
    if needed:
        lines.append(declare(len(intermediates)))
        lines += [statement(f"z[{i}]", printer.doprint(intermediates[i])) for i in needed]
    temps, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("t"))
    lines += [temp(printer.doprint(s), printer.doprint(e)) for s, e in temps]
    lines += [statement(target, printer.doprint(e))
              for (target, _), e in zip(assignments, reduced)]
    return lines


def _needed_intermediates(exprs, intermediates) -> list[int]:
    """Indices of the z[i] that ``exprs`` use, with those their definitions use."""
    if not intermediates:
        return []
    used = _intermediates_in
    need = set().union(*(used(e) for e in exprs))
    for i in reversed(range(len(intermediates))):
        if i in need:
            need |= used(intermediates[i])
    return sorted(need)


@lru_cache(maxsize=4096)
def _intermediates_in(e) -> frozenset:
    """The i of every z[i] in ``e`` (asked of the same definitions by every block)."""
    return frozenset(int(x.indices[0]) for x in e.atoms(sp.Indexed) if x.base.label.name == "z")


def element_assignments(target: str, values) -> list[tuple[str, sp.Expr]]:
    return [(f"{target}[{i}]", e) for i, e in enumerate(values)]


def _matvec(A, x, rows: int, cols: int) -> list[sp.Expr]:
    return [sp.Add(*(A[i * cols + j] * x[j] for j in range(cols))) for i in range(rows)]


def inverse_rhs(ex: Expressions) -> list[sp.Expr]:
    """M u-dot + h, the generalized forces an acceleration needs."""
    m = ex.layout.m
    return [a + b for a, b in zip(_matvec(ex.M, ex.udot, m, m), ex.h)]


def comment_text_lines(text: str) -> str:
    """Each line of ``text`` through :func:`appell.escaping.comment_text`."""
    return "\n".join(comment_text(line) for line in text.split("\n"))



# ----------------------------------------------------------------------------
# Python


_PY_HEADER = '''\
"""Generated by appell.numeric.codegen (version {version}) from the model of {name}.

Do not edit.  Array layout (see appell.numeric.codegen):
{layout}
"""
import math

N, M_SIZE, K, NP = {n}, {m}, {k}, {np}
SQUARE_INPUTS = {square}


def _sign(x, speed):
    if speed > 0:
        return math.tanh(x / speed)
    return 1.0 if x > 0 else (-1.0 if x < 0 else 0.0)


'''


def numpy_source(model) -> str:
    """Python source (``math`` module) of the functions in this module's docstring.

    The functions take any indexable sequences (lists are fastest, NumPy
    arrays work) and write into the output sequences they are given.
    """
    ex = expressions(model)
    lay = ex.layout
    n, m, k = lay.n, lay.m, lay.k
    pr = _python_printer()
    stmt = lambda target, e: f"    {target} = {e}"
    temp = stmt

    def function(signature, assignments, tail=(), doc=None, head=()):
        body = [f"    \"\"\"{doc}\"\"\""] if doc else []
        body += list(head) + printed_block(pr, assignments, stmt, temp, ex.intermediates,
                                    lambda size: f"    z = [0.0] * {size}") + list(tail)
        return [f"def {signature}:", *(body or ["    pass"]), "", ""]

    # The model's text reaches the source only through comment_text (no quote, backslash
    # or newline survives it), so no name can end the docstring.
    out = [_PY_HEADER.format(version=GENERATOR_VERSION, name=comment_text(repr(lay.name)),
                             layout=comment_text_lines(lay.describe()), n=n, m=m, k=k,
                             np=lay.n_parameters, square=lay.square_inputs)
           + python_solve(), ""]
    out += function("appell_qdot(q, u, p, qdot)", element_assignments("qdot", ex.qdot),
                    doc="qdot = D(q) u")
    out += function("appell_mass(q, p, M)", element_assignments("M", ex.M),
                    doc="M(q), row-major")
    out += function("appell_bias(q, u, p, h)", element_assignments("h", ex.h),
                    doc="h = C(q, u) u + F(q, u)")
    out += function("appell_inputs(q, tau, p, Q)", element_assignments("Q", ex.Q),
                    doc="Q(q, tau)")
    out += function("appell_friction(q, u, p, f)", element_assignments("f", ex.friction),
                    doc="dry friction: s, G, A, b, h0, w0 (appell.numeric.codegen)")
    if lay.affine_inputs:
        out += function("appell_input_map(q, p, B, Q0)",
                        element_assignments("B", ex.B) + element_assignments("Q0", ex.Q0),
                        doc="Q = B tau + Q0, B row-major m x k")
    else:
        out += ["def appell_input_map(q, p, B, Q0):",
                "    raise ValueError('Q is not affine in the inputs')", "", ""]
    scratch = [f"    A = [0.0] * {m * m}", f"    b = [0.0] * {m}"]
    rhs = [a - b for a, b in zip(ex.Q, ex.h)]
    out += function(
        "appell_forward(q, u, tau, p, qdot, udot)",
        element_assignments("qdot", ex.qdot) + element_assignments("A", ex.M) + element_assignments("b", rhs),
        doc="qdot = D u and udot solving M udot = Q - h; 1 when M is singular",
        head=scratch,
        tail=[f"    if _solve({m}, A, b):",
              f"        for i in range({m}):",
              "            udot[i] = math.nan",
              "        return 1",
              f"    for i in range({m}):",
              "        udot[i] = b[i]",
              "    return 0"])
    out += [
        "def appell_forward_batch(count, q, u, tau, p, qdot, udot):",
        "    \"\"\"appell_forward on count rows of flat row-major arrays; the number of",
        "    rows whose M was singular.\"\"\"",
        "    failed = 0",
        "    for i in range(count):",
        f"        row_qdot = [0.0] * {n}",
        f"        row_udot = [0.0] * {m}",
        f"        failed += appell_forward(q[i * {n}:(i + 1) * {n}], u[i * {m}:(i + 1) * {m}],",
        f"                                 tau[i * {k}:(i + 1) * {k}], p, row_qdot, row_udot)",
        f"        qdot[i * {n}:(i + 1) * {n}] = row_qdot",
        f"        udot[i * {m}:(i + 1) * {m}] = row_udot",
        "    return failed", "", ""]
    out += python_rk4(n, m, k).splitlines()
    out += ["", ""]
    out += function("appell_inverse(q, u, udot, p, Q)", element_assignments("Q", inverse_rhs(ex)),
                    doc="Q = M udot + C u + F, the generalized forces needed")
    out += function("appell_qddot(q, u, udot, p, qddot)", element_assignments("qddot", ex.qddot),
                    doc="q-ddot = D udot + D-dot u")
    if lay.square_inputs:
        rhs_tau = [a - b for a, b in zip(inverse_rhs(ex), ex.Q0)]
        out += function(
            "appell_inverse_inputs(q, u, udot, p, tau)",
            element_assignments("A", ex.B) + element_assignments("b", rhs_tau),
            doc="tau solving B tau = M udot + C u + F - Q0; 1 when B is singular",
            head=scratch,
            tail=[f"    if _solve({m}, A, b):",
                  "        return 1",
                  f"    for i in range({m}):",
                  "        tau[i] = b[i]",
                  "    return 0"])
    else:
        out += ["def appell_inverse_inputs(q, u, udot, p, tau):",
                "    return 2", "", ""]
    return "\n".join(out).rstrip() + "\n"
