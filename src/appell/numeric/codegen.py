"""Source code from a derived model: Python (math) and C99, same functions, same layout.

Pure functions of a :class:`~appell.symbolic.model.DynamicModel`; nothing here
compiles or loads anything (that is :mod:`appell.numeric.compiled`).  Every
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
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from functools import lru_cache

import sympy as sp
from sympy.printing.c import C99CodePrinter
from sympy.printing.pycode import PythonCodePrinter

from ..errors import AppellError
from ..escaping import comment_text
from ..symbolic.coulomb import coulomb_terms

__all__ = ["Layout", "c_declarations", "c_expression", "c_source", "layout", "numpy_source"]

GENERATOR_VERSION = 7
SINGULAR_PIVOT = 1e-14
#: The largest m whose mass-matrix solve is generated as unrolled LDL^T.
MAX_UNROLLED = 24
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
class _Expressions:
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
    return _expressions(model).layout


def _expressions(model) -> _Expressions:
    # DynamicModel is a frozen dataclass with eq=False: hashable by identity.
    return _expressions_cached(model)


@lru_cache(maxsize=32)
def _expressions_cached(model) -> _Expressions:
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
        h = [e.replace(sp.sign, lambda x: _SmoothSign(x, sign_speed)) for e in h]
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
    return _Expressions(lay, tuple(qdot), tuple(M), tuple(h), tuple(Q),
                        tuple(Bm) if affine else (), tuple(Q0m) if affine else (),
                        tuple(udb[j] for j in range(m)), tuple(qddot), tuple(friction),
                        tuple(z_defs))


def _D_dot(model) -> sp.Matrix:
    """d D / dt along q-dot = D u: sum over j of (dD/dq_j) (D u)_j (and the intermediates')."""
    return model.rate(model.D)


class _SmoothSign(sp.Function):
    """sign(x) where the speed scale s is 0, else tanh(x / s): the printed form of the
    dry-friction sign with its runtime smoothing parameter."""
    nargs = 2


# ----------------------------------------------------------------------------
# Printers


class _PythonPrinter(PythonCodePrinter):
    """math-module Python; sign(x) through the module's ``_sign`` (sign(0) = 0)."""

    def _print_sign(self, expr):
        return f"_sign({self._print(expr.args[0])}, 0.0)"

    def _print__SmoothSign(self, expr):
        return f"_sign({self._print(expr.args[0])}, {self._print(expr.args[1])})"


class _CPrinter(C99CodePrinter):
    """C99; small integer powers as products (pow() costs a libm call each time).

    Constants (pi, E, ...) print as the double nearest their value: strict C99 has no
    M_PI, and with ``math_macros`` off no pi/4 or sqrt(2) becomes M_PI_4 or M_SQRT2.
    Python's ``repr`` of a float reads back as the same double, in C as in Python.
    """

    def __init__(self, settings=None):
        super().__init__({**(settings or {}), "math_macros": {}})

    def _print_NumberSymbol(self, expr):
        return repr(float(expr))

    def _print_Pow(self, expr):
        base, exp = expr.args
        if exp.is_Integer and 2 <= abs(int(exp)) <= 6:
            b = self.parenthesize(base, 1000)          # atoms bare, sums in parentheses
            product = "*".join([b] * abs(int(exp)))
            return f"({product})" if exp > 0 else f"(1.0/({product}))"
        return super()._print_Pow(expr)

    def _print_sign(self, expr):
        return f"appell_sign_({self._print(expr.args[0])}, 0.0)"

    def _print__SmoothSign(self, expr):
        return f"appell_sign_({self._print(expr.args[0])}, {self._print(expr.args[1])})"


def _python_printer():
    return _PythonPrinter({"fully_qualified_modules": True, "strict": True})


def _c_printer():
    return _CPrinter({"strict": True})


def c_expression(expr) -> str:
    """One expression as the generated C prints it (the robot-file grammar's constants
    and functions included)."""
    return _c_printer().doprint(sp.sympify(expr, strict=True))


def _block(printer, assignments, statement, temp, intermediates=(), declare=None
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
    used = lambda e: {int(x.indices[0]) for x in e.atoms(sp.Indexed) if x.base.label.name == "z"}
    need = set().union(*(used(e) for e in exprs))
    for i in reversed(range(len(intermediates))):
        if i in need:
            need |= used(intermediates[i])
    return sorted(need)


def _assign(target: str, values) -> list[tuple[str, sp.Expr]]:
    return [(f"{target}[{i}]", e) for i, e in enumerate(values)]


def _matvec(A, x, rows: int, cols: int) -> list[sp.Expr]:
    return [sp.Add(*(A[i * cols + j] * x[j] for j in range(cols))) for i in range(rows)]


def _inverse_rhs(ex: _Expressions) -> list[sp.Expr]:
    """M u-dot + h, the generalized forces an acceleration needs."""
    m = ex.layout.m
    return [a + b for a, b in zip(_matvec(ex.M, ex.udot, m, m), ex.h)]


def _hoist_constants(exprs, p_base: sp.IndexedBase, k_base: sp.IndexedBase):
    """Pull the parameter-only parts out of ``exprs``: (constants, exprs in k[j]).

    A maximal subexpression of parameters alone (a node, or the parameter-only
    factors of a product / terms of a sum) becomes k[j]; the constants are then
    computed once per parameter set instead of at every evaluation (M of
    AmigoBot entirely, r^3 l2 m3 / l1^2 in its C).
    """
    table: dict[sp.Expr, sp.Indexed] = {}

    def const(e):
        if e.is_Atom or (isinstance(e, sp.Indexed) and e.base.label == p_base.label):
            return e
        if e not in table:
            table[e] = k_base[len(table)]
        return table[e]

    def fixed(e) -> bool:
        return all(i.base.label == p_base.label for i in e.atoms(sp.Indexed))

    def hoist(e):
        if e.is_Atom or isinstance(e, sp.Indexed):
            return e
        if fixed(e):
            return const(e)
        if isinstance(e, (sp.Mul, sp.Add)):
            same = [a for a in e.args if fixed(a)]
            other = [hoist(a) for a in e.args if not fixed(a)]
            if len(same) > 1 or (same and not same[0].is_Number):
                same = [const(e.func(*same))]
            return e.func(*same, *other)
        return e.func(*(hoist(a) for a in e.args))

    out = [hoist(sp.sympify(e, strict=True)) for e in exprs]
    return list(table), out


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


def _solve(n, A, b):
    """Solve A x = b in place (A row-major list, n x n; x in b): partial pivoting.

    Returns 1 when A is singular (pivot below {pivot:g} times its largest entry).
    """
    scale = 0.0
    for a in A:
        a = abs(a)
        if a > scale:
            scale = a
    if not (0.0 < scale < math.inf):
        return 1
    for c in range(n):
        piv, best = c, abs(A[c * n + c])
        for r in range(c + 1, n):
            a = abs(A[r * n + c])
            if a > best:
                piv, best = r, a
        if not (best > {pivot!r} * scale):
            return 1
        if piv != c:
            for j in range(n):
                A[c * n + j], A[piv * n + j] = A[piv * n + j], A[c * n + j]
            b[c], b[piv] = b[piv], b[c]
        for r in range(c + 1, n):
            f = A[r * n + c] / A[c * n + c]
            if f != 0.0:
                for j in range(c + 1, n):
                    A[r * n + j] -= f * A[c * n + j]
                b[r] -= f * b[c]
    for r in range(n - 1, -1, -1):
        s = b[r]
        for j in range(r + 1, n):
            s -= A[r * n + j] * b[j]
        b[r] = s / A[r * n + r]
    return 0
'''


_PY_RK4 = '''\
def _rk4(steps, dt, x, tau, p):
    """RK4 of x = (q, u) in place, tau held; 1 when M is singular or x not finite."""
    half, sixth, S = dt / 2, dt / 6, {n} + {m}
    k = [[0.0] * S for _ in range(4)]
    for _ in range(steps):
        y = x
        for stage, c in enumerate((half, half, dt, None)):
            ks = k[stage]
            qd, ud = [0.0] * {n}, [0.0] * {m}
            if appell_forward(y[:{n}], y[{n}:], tau, p, qd, ud):
                return 1
            ks[:{n}], ks[{n}:] = qd, ud
            if c is not None:
                y = [x[j] + c * ks[j] for j in range(S)]
        nxt = [x[j] + sixth * (k[0][j] + 2 * k[1][j] + 2 * k[2][j] + k[3][j]) for j in range(S)]
        if not all(math.isfinite(v) for v in nxt):
            return 1
        x[:] = nxt
    return 0


def appell_rk4_batch(count, steps, dt, x, tau, p, p_stride, status):
    """RK4 of count states (rows of x, n + m each) in place, skipping rows whose status is
    set; sets it for rows that fail; the number of failed rows."""
    S = {n} + {m}
    for i in range(count):
        if status[i]:
            continue
        row = x[i * S:(i + 1) * S]
        status[i] = _rk4(steps, dt, row, tau[i * {k}:(i + 1) * {k}],
                         p[i * p_stride:i * p_stride + NP] if p_stride else p)
        x[i * S:(i + 1) * S] = row
    return sum(1 for v in status if v)
'''


def numpy_source(model) -> str:
    """Python source (``math`` module) of the functions in this module's docstring.

    The functions take any indexable sequences (lists are fastest, NumPy
    arrays work) and write into the output sequences they are given.
    """
    ex = _expressions(model)
    lay = ex.layout
    n, m, k = lay.n, lay.m, lay.k
    pr = _python_printer()
    stmt = lambda target, e: f"    {target} = {e}"
    temp = stmt

    def function(signature, assignments, tail=(), doc=None, head=()):
        body = [f"    \"\"\"{doc}\"\"\""] if doc else []
        body += list(head) + _block(pr, assignments, stmt, temp, ex.intermediates,
                                    lambda size: f"    z = [0.0] * {size}") + list(tail)
        return [f"def {signature}:", *(body or ["    pass"]), "", ""]

    # The model's text reaches the source only through comment_text (no quote, backslash
    # or newline survives it), so no name can end the docstring.
    out = [_PY_HEADER.format(version=GENERATOR_VERSION, name=comment_text(repr(lay.name)),
                             layout=comment_text_lines(lay.describe()), n=n, m=m, k=k,
                             np=lay.n_parameters, square=lay.square_inputs,
                             pivot=SINGULAR_PIVOT), ""]
    out += function("appell_qdot(q, u, p, qdot)", _assign("qdot", ex.qdot),
                    doc="qdot = D(q) u")
    out += function("appell_mass(q, p, M)", _assign("M", ex.M),
                    doc="M(q), row-major")
    out += function("appell_bias(q, u, p, h)", _assign("h", ex.h),
                    doc="h = C(q, u) u + F(q, u)")
    out += function("appell_inputs(q, tau, p, Q)", _assign("Q", ex.Q),
                    doc="Q(q, tau)")
    out += function("appell_friction(q, u, p, f)", _assign("f", ex.friction),
                    doc="dry friction: s, G, A, b, h0, w0 (appell.numeric.codegen)")
    if lay.affine_inputs:
        out += function("appell_input_map(q, p, B, Q0)",
                        _assign("B", ex.B) + _assign("Q0", ex.Q0),
                        doc="Q = B tau + Q0, B row-major m x k")
    else:
        out += ["def appell_input_map(q, p, B, Q0):",
                "    raise ValueError('Q is not affine in the inputs')", "", ""]
    scratch = [f"    A = [0.0] * {m * m}", f"    b = [0.0] * {m}"]
    rhs = [a - b for a, b in zip(ex.Q, ex.h)]
    out += function(
        "appell_forward(q, u, tau, p, qdot, udot)",
        _assign("qdot", ex.qdot) + _assign("A", ex.M) + _assign("b", rhs),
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
    out += _PY_RK4.format(n=n, m=m, k=k).splitlines()
    out += ["", ""]
    out += function("appell_inverse(q, u, udot, p, Q)", _assign("Q", _inverse_rhs(ex)),
                    doc="Q = M udot + C u + F, the generalized forces needed")
    out += function("appell_qddot(q, u, udot, p, qddot)", _assign("qddot", ex.qddot),
                    doc="q-ddot = D udot + D-dot u")
    if lay.square_inputs:
        rhs_tau = [a - b for a, b in zip(_inverse_rhs(ex), ex.Q0)]
        out += function(
            "appell_inverse_inputs(q, u, udot, p, tau)",
            _assign("A", ex.B) + _assign("b", rhs_tau),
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


# ----------------------------------------------------------------------------
# C


_C_SOLVE = r'''
/* Solve A x = b in place (A row-major n x n, x in b), partial pivoting.
   Returns 1 when A is singular (pivot below %(pivot)r times its largest entry). */
static int appell_solve_(int n, double *A, double *b)
{
    double scale = 0.0;
    for (int i = 0; i < n * n; ++i) {
        double a = fabs(A[i]);
        if (a > scale) scale = a;
    }
    if (!(scale > 0.0 && scale < HUGE_VAL)) return 1;
    for (int c = 0; c < n; ++c) {
        int piv = c;
        double best = fabs(A[c * n + c]);
        for (int r = c + 1; r < n; ++r) {
            double a = fabs(A[r * n + c]);
            if (a > best) { piv = r; best = a; }
        }
        if (!(best > %(pivot)r * scale)) return 1;
        if (piv != c) {
            for (int j = 0; j < n; ++j) {
                double t = A[c * n + j]; A[c * n + j] = A[piv * n + j]; A[piv * n + j] = t;
            }
            double t = b[c]; b[c] = b[piv]; b[piv] = t;
        }
        for (int r = c + 1; r < n; ++r) {
            double f = A[r * n + c] / A[c * n + c];
            if (f != 0.0) {
                for (int j = c + 1; j < n; ++j) A[r * n + j] -= f * A[c * n + j];
                b[r] -= f * b[c];
            }
        }
    }
    for (int r = n - 1; r >= 0; --r) {
        double s = b[r];
        for (int j = r + 1; j < n; ++j) s -= A[r * n + j] * b[j];
        b[r] = s / A[r * n + r];
    }
    return 0;
}
'''

def _c_spd_solve(m: int) -> str:
    """C of ``appell_solve_spd_(A, b)``: A x = b for the model's m x m mass matrix, which is
    symmetric positive definite, by an LDL^T factorization unrolled for this m (no
    pivoting, no square root, straight-line code the compiler schedules; only A's lower
    triangle is read).  Returns 1, leaving b as it was, where a pivot d_j is not above
    SINGULAR_PIVOT times the largest diagonal entry; the caller then falls back to the
    pivoting solve, so which matrices are refused as singular does not change."""
    lines = [
        "/* A x = b for the symmetric positive definite m x m mass matrix: LDL^T unrolled",
        "   for this m (generated).  1 (b untouched) when a pivot is not above",
        f"   {SINGULAR_PIVOT!r} times the largest diagonal entry. */",
        "static int appell_solve_spd_(const double *A, double *b)",
        "{",
        "    double scale = 0.0;",
    ]
    if m > MAX_UNROLLED:        # m^3 / 6 lines: past this, the pivoting solve alone
        return "\n".join(lines[:5] + ["    (void)A; (void)b;", "    return 1;", "}", ""])
    for j in range(m):
        lines.append(f"    if (fabs(A[{j * m + j}]) > scale) scale = fabs(A[{j * m + j}]);")
    lines.append("    if (!(scale > 0.0 && scale < HUGE_VAL)) return 1;")
    lines.append(f"    const double tiny = {SINGULAR_PIVOT!r} * scale;")
    for j in range(m):
        d = f"A[{j * m + j}]" + "".join(f" - l{j}_{k} * e{j}_{k}" for k in range(j))
        lines.append(f"    const double d{j} = {d};")
        lines.append(f"    if (!(d{j} > tiny)) return 1;")
        for i in range(j + 1, m):
            # e_i_j = L[i][j] d_j, then L[i][j] = e / d_j
            e = f"A[{i * m + j}]" + "".join(f" - l{i}_{k} * e{j}_{k}" for k in range(j))
            lines.append(f"    const double e{i}_{j} = {e};")
            lines.append(f"    const double l{i}_{j} = e{i}_{j} / d{j};")
    for i in range(m):
        y = f"b[{i}]" + "".join(f" - l{i}_{k} * y{k}" for k in range(i))
        lines.append(f"    const double y{i} = {y};")
    for i in reversed(range(m)):
        x = f"y{i} / d{i}" + "".join(f" - l{k}_{i} * x{k}" for k in range(i + 1, m))
        lines.append(f"    const double x{i} = {x};")
    lines += [f"    b[{i}] = x{i};" for i in range(m)]
    lines += ["    return 0;", "}", ""]
    return "\n".join(lines)


_C_SIGN = r'''
/* sign(x), or tanh(x / speed) when the smoothing speed is positive. */
static double appell_sign_(double x, double speed)
{
    if (speed > 0.0) return tanh(x / speed);
    return (double)((x > 0.0) - (x < 0.0));
}
'''

_C_RK4 = r'''
/* Classical RK4 of x = (q, u) with tau held, the same operations in the same order as
   appell.simulate.integrators.rk4_step. 1 (x left at the last finite state) when M is
   singular or the state stops being finite. */
static int appell_rk4_(int steps, double dt, double *x, const double *tau, const double *p)
{
    enum { S = APPELL_N + APPELL_M };
    double k1[S], k2[S], k3[S], k4[S], y[S], next[S], k[APPELL_NK];
    const double half = dt / 2, sixth = dt / 6;
    appell_constants_(p, k);
    for (int step = 0; step < steps; ++step) {
        int bad = appell_forward_k_(x, x + APPELL_N, tau, p, k, k1, k1 + APPELL_N);
        for (int j = 0; j < S; ++j) y[j] = x[j] + half * k1[j];
        bad |= appell_forward_k_(y, y + APPELL_N, tau, p, k, k2, k2 + APPELL_N);
        for (int j = 0; j < S; ++j) y[j] = x[j] + half * k2[j];
        bad |= appell_forward_k_(y, y + APPELL_N, tau, p, k, k3, k3 + APPELL_N);
        for (int j = 0; j < S; ++j) y[j] = x[j] + dt * k3[j];
        bad |= appell_forward_k_(y, y + APPELL_N, tau, p, k, k4, k4 + APPELL_N);
        for (int j = 0; j < S; ++j) {
            next[j] = x[j] + sixth * (k1[j] + 2 * k2[j] + 2 * k3[j] + k4[j]);
            if (!isfinite(next[j])) bad = 1;
        }
        if (bad) return 1;
        for (int j = 0; j < S; ++j) x[j] = next[j];
    }
    return 0;
}

/* Threads for appell_rk4_batch: set to n when n > 0; returns the number in use
   (1 without OpenMP). */
int appell_threads(int n)
{
#ifdef _OPENMP
    if (n > 0) omp_set_num_threads(n);
    return omp_get_max_threads();
#else
    (void)n;
    return 1;
#endif
}

int appell_rk4_batch(int count, int steps, double dt, double *x, const double *tau,
                     const double *p, int p_stride, int *status)
{
    int failed = 0;
#ifdef _OPENMP
    /* rows are independent: each is stepped alone, so results do not depend on threads */
#pragma omp parallel for schedule(static) reduction(+:failed) if(count >= 64)
#endif
    for (int i = 0; i < count; ++i) {
        if (!status[i])
            status[i] = appell_rk4_(steps, dt, x + (long)i * (APPELL_N + APPELL_M),
                                    tau + (long)i * APPELL_K, p + (long)i * p_stride);
        failed += status[i] != 0;
    }
    return failed;
}
'''

_C_MODES = r'''
/* ---- Dry friction by modes (appell.simulate.stick_slip in C): +1 / -1 sliding, 0 stuck.
   APPELL_NC terms; appell_friction's output f holds s, G (m x nc), A (nc x m), b, h0, w0. */
#define APPELL_FS (APPELL_NC + 2 * APPELL_M * APPELL_NC + APPELL_NC + APPELL_M + 1)
#define APPELL_NC1 (APPELL_NC > 0 ? APPELL_NC : 1)
#define APPELL_KKT (APPELL_M + APPELL_NC)

/* Solve A x = b (n x n, in place); when A is singular, again with reg times 1e-13 of
   its largest entry added to the diagonal from row first on.  Stuck terms that say the
   same (a castor's spin when both drive wheels are held) leave their sigma split
   indeterminate: this gives the least-norm split, as numpy's lstsq does. */
static int appell_solve_reg_(int n, int first, double reg, double *A, double *b)
{
    double A0[APPELL_KKT * APPELL_KKT], b0[APPELL_KKT], scale = 0.0;
    for (int i = 0; i < n * n; ++i) {
        A0[i] = A[i];
        if (fabs(A[i]) > scale) scale = fabs(A[i]);
    }
    for (int i = 0; i < n; ++i) b0[i] = b[i];
    if (!appell_solve_(n, A, b)) return 0;
    for (int i = first; i < n; ++i) A0[i * n + i] += reg * 1e-13 * scale;
    if (appell_solve_(n, A0, b0)) return 1;
    for (int i = 0; i < n; ++i) b[i] = b0[i];
    return 0;
}

/* the speed a term's slip speed is (its row of A a unit vector), or -1 */
static int appell_unit_row_(const double *A, int j)
{
    int at = -1;
    for (int c = 0; c < APPELL_M; ++c) {
        double a = A[j * APPELL_M + c];
        if (a != 0.0) {
            if (at >= 0 || a != 1.0) return -1;
            at = c;
        }
    }
    return at;
}

/* q-dot, u-dot and sigma (stuck terms' holding fraction) with the terms in mode[] */
static int appell_accel_modes_(const double *q, const double *u, const double *tau,
                               const double *p, const int *mode, double *qdot, double *udot,
                               double *sigma)
{
    double f[APPELL_FS], K[APPELL_KKT * APPELL_KKT], r[APPELL_KKT], Q[APPELL_M], M[APPELL_M * APPELL_M];
    int stuck[APPELL_NC1], ns = 0;
    const double *G = f + APPELL_NC, *A = G + APPELL_M * APPELL_NC, *b = A + APPELL_NC * APPELL_M;
    const double *h0 = b + APPELL_NC;
    appell_qdot(q, u, p, qdot);
    appell_mass(q, p, M);
    appell_inputs(q, tau, p, Q);
    appell_friction(q, u, p, f);
    for (int j = 0; j < APPELL_NC; ++j) {
        sigma[j] = 0.0;
        if (mode[j] == 0) stuck[ns++] = j;
    }
    int n = APPELL_M + ns;
    for (int i = 0; i < APPELL_M; ++i) {
        double v = Q[i] - h0[i];
        for (int j = 0; j < APPELL_NC; ++j)
            if (mode[j] != 0) v -= G[i * APPELL_NC + j] * mode[j];
        r[i] = v;
        for (int c = 0; c < APPELL_M; ++c) K[i * n + c] = M[i * APPELL_M + c];
        for (int s = 0; s < ns; ++s) K[i * n + APPELL_M + s] = G[i * APPELL_NC + stuck[s]];
    }
    for (int s = 0; s < ns; ++s) {
        int j = stuck[s], row = APPELL_M + s;
        for (int c = 0; c < APPELL_M; ++c) K[row * n + c] = A[j * APPELL_M + c];
        for (int c = 0; c < ns; ++c) K[row * n + APPELL_M + c] = 0.0;
        r[row] = -b[j];
    }
    if (appell_solve_reg_(n, APPELL_M, -1.0, K, r)) return 1;
    for (int i = 0; i < n; ++i) if (!isfinite(r[i])) return 1;   /* a torque that is not */
    for (int i = 0; i < APPELL_M; ++i) udot[i] = r[i];
    for (int s = 0; s < ns; ++s) {
        sigma[stuck[s]] = r[APPELL_M + s];
        int k = appell_unit_row_(A, stuck[s]);
        if (k >= 0) udot[k] = 0.0;
    }
    return 0;
}

/* u moved, in M's metric, onto s_j = 0 for the stuck terms (exactly 0.0 for a unit row) */
static int appell_project_(const double *q, double *u, const double *p, const int *mode)
{
    double f[APPELL_FS], M[APPELL_M * APPELL_M], Y[APPELL_NC1 * APPELL_M];
    double S[APPELL_NC1 * APPELL_NC1], lam[APPELL_NC1], col[APPELL_M], Mc[APPELL_M * APPELL_M];
    int stuck[APPELL_NC1], ns = 0;
    const double *A = f + APPELL_NC + APPELL_M * APPELL_NC;
    appell_friction(q, u, p, f);
    for (int j = 0; j < APPELL_NC; ++j)
        if (mode[j] == 0) stuck[ns++] = j;
    if (!ns) return 0;
    appell_mass(q, p, M);
    for (int s = 0; s < ns; ++s) {              /* Y_s = M^-1 A_s^T */
        for (int i = 0; i < APPELL_M * APPELL_M; ++i) Mc[i] = M[i];
        for (int c = 0; c < APPELL_M; ++c) col[c] = A[stuck[s] * APPELL_M + c];
        if (appell_solve_(APPELL_M, Mc, col)) return 1;
        for (int c = 0; c < APPELL_M; ++c) Y[s * APPELL_M + c] = col[c];
    }
    for (int a = 0; a < ns; ++a) {              /* (A Y) lambda = A u */
        double au = 0.0;
        for (int c = 0; c < APPELL_M; ++c) au += A[stuck[a] * APPELL_M + c] * u[c];
        lam[a] = au;
        for (int s = 0; s < ns; ++s) {
            double v = 0.0;
            for (int c = 0; c < APPELL_M; ++c) v += A[stuck[a] * APPELL_M + c] * Y[s * APPELL_M + c];
            S[a * ns + s] = v;
        }
    }
    if (appell_solve_reg_(ns, 0, 1.0, S, lam)) return 1;
    for (int s = 0; s < ns; ++s)
        for (int c = 0; c < APPELL_M; ++c) u[c] -= Y[s * APPELL_M + c] * lam[s];
    for (int s = 0; s < ns; ++s) {
        int k = appell_unit_row_(A, stuck[s]);
        if (k >= 0) u[k] = 0.0;
    }
    return 0;
}

/* the modes after a switch: hold[j] terms tried stuck, then the stuck ones that cannot be
   held released one at a time, the one needing most first (as stick_slip.decide) */
static int appell_decide_(const double *x, const double *tau, const double *p, int *mode,
                          const int *hold)
{
    double f[APPELL_FS], qd[APPELL_N], ud[APPELL_M], sigma[APPELL_NC1];
    const double *G = f + APPELL_NC;
    appell_friction(x, x + APPELL_N, p, f);
    for (int j = 0; j < APPELL_NC; ++j) {
        int idle = 1;
        for (int i = 0; i < APPELL_M; ++i) if (G[i * APPELL_NC + j] != 0.0) idle = 0;
        if (hold[j] && !idle) mode[j] = 0;
        if (idle && mode[j] == 0) mode[j] = 1;
    }
    for (int round = 0; round < APPELL_NC; ++round) {
        if (appell_accel_modes_(x, x + APPELL_N, tau, p, mode, qd, ud, sigma)) return 1;
        int worst = -1;
        double most = 1.0;
        for (int j = 0; j < APPELL_NC; ++j)
            if (mode[j] == 0 && fabs(sigma[j]) > most) { most = fabs(sigma[j]); worst = j; }
        if (worst < 0) break;
        mode[worst] = sigma[worst] > 0 ? 1 : -1;
    }
    return 0;
}

int appell_forward_modes(const double *q, const double *u, const double *tau,
                         const double *p, const int *mode, double *qdot, double *udot,
                         double *sigma)
{
    return appell_accel_modes_(q, u, tau, p, mode, qdot, udot, sigma);
}

static int appell_stage_modes_(const double *y, const double *tau, const double *p,
                               const int *mode, double *k)
{
    double sigma[APPELL_NC1];
    return appell_accel_modes_(y, y + APPELL_N, tau, p, mode, k, k + APPELL_N, sigma);
}

static int appell_rk4_modes_step_(double h, const double *x, const double *tau,
                                  const double *p, const int *mode, double *out)
{
    enum { S = APPELL_N + APPELL_M };
    double k1[S], k2[S], k3[S], k4[S], y[S];
    int bad = appell_stage_modes_(x, tau, p, mode, k1);
    for (int j = 0; j < S; ++j) y[j] = x[j] + h / 2 * k1[j];
    bad |= appell_stage_modes_(y, tau, p, mode, k2);
    for (int j = 0; j < S; ++j) y[j] = x[j] + h / 2 * k2[j];
    bad |= appell_stage_modes_(y, tau, p, mode, k3);
    for (int j = 0; j < S; ++j) y[j] = x[j] + h * k3[j];
    bad |= appell_stage_modes_(y, tau, p, mode, k4);
    for (int j = 0; j < S; ++j) {
        out[j] = x[j] + h / 6 * (k1[j] + 2 * k2[j] + 2 * k3[j] + k4[j]);
        if (!isfinite(out[j])) bad = 1;
    }
    return bad;
}

static void appell_slips_(const double *x, const double *p, double *s)
{
    double f[APPELL_FS];
    appell_friction(x, x + APPELL_N, p, f);
    for (int j = 0; j < APPELL_NC; ++j) s[j] = f[j];
}

/* decide and project, again while holding moved a sliding term to rest or against its
   mode (M couples the wheels), never holding again a term released here; as
   stick_slip.ModeMachine.start */
static int appell_switch_(double *x, const double *tau, const double *p, int *mode, int *hold)
{
    double s[APPELL_NC1];
    int fresh[APPELL_NC1], before[APPELL_NC1];
    for (int j = 0; j < APPELL_NC; ++j) fresh[j] = 0;
    for (int round = 0; round <= APPELL_NC; ++round) {
        for (int j = 0; j < APPELL_NC; ++j) before[j] = mode[j];
        if (appell_decide_(x, tau, p, mode, hold)) return 1;
        for (int j = 0; j < APPELL_NC; ++j)
            if ((before[j] == 0 || hold[j]) && mode[j] != 0) fresh[j] = 1;
        if (appell_project_(x, x + APPELL_N, p, mode)) return 1;
        appell_slips_(x, p, s);
        int again = 0;
        for (int j = 0; j < APPELL_NC; ++j) {
            hold[j] = mode[j] != 0 && mode[j] * s[j] <= %(rest)r && !fresh[j];
            again |= hold[j];
        }
        if (!again) break;
    }
    return 0;
}

/* steps of dt with the stick-slip law (as stick_slip.integrate_rk4); mode: the terms'
   modes, in and out (2 on entry: decide from the state, as at a run's start);
   switches counts the switches. 1 on a singular system or a non-finite state. */
static int appell_rk4_modes_(int steps, double dt, double *x, int *mode, const double *tau,
                             const double *p, long long *switches)
{
    enum { S = APPELL_N + APPELL_M };
    double next[S], s0[APPELL_NC1], s1[APPELL_NC1];
    int hold[APPELL_NC1];
    int start = 0;
    for (int j = 0; j < APPELL_NC; ++j) if (mode[j] == 2) start = 1;
    if (start) {                       /* at rest: tried stuck; moving: slides its way */
        appell_slips_(x, p, s0);
        for (int j = 0; j < APPELL_NC; ++j) {
            hold[j] = s0[j] == 0.0;
            mode[j] = s0[j] > 0 ? 1 : (s0[j] < 0 ? -1 : 0);
        }
        if (appell_switch_(x, tau, p, mode, hold)) return 1;
    }
    for (int step = 0; step < steps; ++step) {
        double left = dt;
        for (int split = 0; split < 8; ++split) {
            if (appell_rk4_modes_step_(left, x, tau, p, mode, next)) return 1;
            appell_slips_(x, p, s0);
            appell_slips_(next, p, s1);
            int first = -1;
            double theta = 2.0;
            for (int j = 0; j < APPELL_NC; ++j)
                if (mode[j] != 0 && mode[j] * s1[j] < 0) {
                    double th = s0[j] / (s0[j] - s1[j]);
                    if (th < theta) { theta = th; first = j; }
                }
            if (first < 0) break;
            double part = (theta < 0 ? 0 : (theta > 1 ? 1 : theta)) * left;
            if (part > 0) {
                if (appell_rk4_modes_step_(part, x, tau, p, mode, next)) return 1;
                for (int j = 0; j < S; ++j) x[j] = next[j];
            }
            left -= part;
            for (int j = 0; j < APPELL_NC; ++j) hold[j] = j == first;
            ++*switches;
            if (appell_switch_(x, tau, p, mode, hold)) return 1;
            if (left <= 0) {
                for (int j = 0; j < S; ++j) next[j] = x[j];
                break;
            }
        }
        for (int j = 0; j < S; ++j) x[j] = next[j];
        appell_slips_(x, p, s1);       /* a term as slow as REST_SPEED comes to rest */
        int resting = 0;
        for (int j = 0; j < APPELL_NC; ++j) {
            hold[j] = mode[j] != 0 && fabs(s1[j]) < %(rest)r;
            resting |= hold[j];
        }
        if (resting) {
            ++*switches;
            if (appell_switch_(x, tau, p, mode, hold)) return 1;
        }
        int any = 0;                   /* stuck terms break away at the step's end */
        for (int j = 0; j < APPELL_NC; ++j) if (mode[j] == 0) any = 1;
        if (any) {
            double qd[APPELL_N], ud[APPELL_M], sigma[APPELL_NC1];
            if (appell_accel_modes_(x, x + APPELL_N, tau, p, mode, qd, ud, sigma)) return 1;
            int over = 0;
            for (int j = 0; j < APPELL_NC; ++j) if (mode[j] == 0 && fabs(sigma[j]) > 1.0) over = 1;
            if (over) {
                for (int j = 0; j < APPELL_NC; ++j) hold[j] = 0;
                ++*switches;
                if (appell_switch_(x, tau, p, mode, hold)) return 1;
            }
        }
    }
    return 0;
}

int appell_rk4_modes_batch(int count, int steps, double dt, double *x, int *mode,
                           const double *tau, const double *p, int p_stride, int *status,
                           long long *switches)
{
    int failed = 0;
#ifdef _OPENMP
#pragma omp parallel for schedule(static) reduction(+:failed) if(count >= 64)
#endif
    for (int i = 0; i < count; ++i) {
        if (!status[i])
            status[i] = appell_rk4_modes_(steps, dt, x + (long)i * (APPELL_N + APPELL_M),
                                          mode + (long)i * APPELL_NC1,
                                          tau + (long)i * APPELL_K, p + (long)i * p_stride,
                                          switches + i);
        failed += status[i] != 0;
    }
    return failed;
}
'''

_C_DECLARATIONS = """\
void appell_dims(int *dims);
void appell_qdot(const double *q, const double *u, const double *p, double *qdot);
void appell_mass(const double *q, const double *p, double *M);
void appell_bias(const double *q, const double *u, const double *p, double *h);
void appell_inputs(const double *q, const double *tau, const double *p, double *Q);
void appell_friction(const double *q, const double *u, const double *p, double *f);
void appell_input_map(const double *q, const double *p, double *B, double *Q0);
int appell_forward(const double *q, const double *u, const double *tau, const double *p,
                   double *qdot, double *udot);
int appell_forward_batch(int count, const double *q, const double *u, const double *tau,
                         const double *p, double *qdot, double *udot);
void appell_inverse(const double *q, const double *u, const double *udot, const double *p,
                    double *Q);
int appell_inverse_inputs(const double *q, const double *u, const double *udot,
                          const double *p, double *tau);
void appell_qddot(const double *q, const double *u, const double *udot, const double *p,
                  double *qddot);
int appell_rk4_batch(int count, int steps, double dt, double *x, const double *tau,
                     const double *p, int p_stride, int *status);
int appell_threads(int n);
int appell_rk4_modes_batch(int count, int steps, double dt, double *x, int *mode,
                           const double *tau, const double *p, int p_stride, int *status,
                           long long *switches);
int appell_forward_modes(const double *q, const double *u, const double *tau,
                         const double *p, const int *mode, double *qdot, double *udot,
                         double *sigma);
"""


def comment_text_lines(text: str) -> str:
    """Each line of ``text`` through :func:`appell.escaping.comment_text`."""
    return "\n".join(comment_text(line) for line in text.split("\n"))


def c_declarations() -> str:
    """The prototypes of every function in :func:`c_source` (what ``ffi.cdef`` takes)."""
    return _C_DECLARATIONS


def c_source(model) -> str:
    """C99 source of the functions in this module's docstring (needs only libm)."""
    ex = _expressions(model)
    lay = ex.layout
    n, m, k = lay.n, lay.m, lay.k
    pr = _c_printer()
    stmt = lambda target, e: f"    {target} = {e};"
    temp = lambda name, e: f"    const double {name} = {e};"

    def function(signature, assignments, head=(), tail=()):
        body = list(head) + _block(pr, assignments, stmt, temp, ex.intermediates,
                                   lambda size: f"    double z[{size}];") + list(tail)
        text = "\n".join(body)
        args = re.findall(r"\*\s*(\w+)\s*[,)]", signature)
        unused = [f"    (void){a};" for a in args if not re.search(rf"\b{a}\[", text)]
        return [signature, "{", *unused, *body, "}", ""]

    # The model's text reaches the source only through comment_text (no * / \\ ? or
    # newline survives it), so no name can close the comment or continue a line.
    layout_comment = "\n".join(" * " + l
                               for l in comment_text_lines(lay.describe()).splitlines())
    out = [
        (f"/* Generated by appell.numeric.codegen (version {GENERATOR_VERSION}) "
         f"from the model of {comment_text(repr(lay.name))}. Do not edit."),
        " * Arrays (see appell.numeric.codegen):",
        layout_comment,
        " */",
        "#include <math.h>",
        "#ifdef _OPENMP",
        "#include <omp.h>",
        "#endif",
        "",
        f"#define APPELL_N {n}",
        f"#define APPELL_M {m}",
        f"#define APPELL_K {k}",
        f"#define APPELL_NP {lay.n_parameters}",
        f"#define APPELL_NC {lay.friction_terms}",
        _C_SOLVE % {"pivot": SINGULAR_PIVOT},
        _c_spd_solve(m),
        _C_SIGN,
        "void appell_dims(int *dims)",
        "{",
        "    dims[0] = APPELL_N; dims[1] = APPELL_M; dims[2] = APPELL_K; dims[3] = APPELL_NP;",
        "}",
        "",
    ]
    out += function("void appell_qdot(const double *q, const double *u, const double *p, "
                    "double *qdot)", _assign("qdot", ex.qdot))
    out += function("void appell_mass(const double *q, const double *p, double *M)",
                    _assign("M", ex.M))
    out += function("void appell_bias(const double *q, const double *u, const double *p, "
                    "double *h)", _assign("h", ex.h))
    out += function("void appell_inputs(const double *q, const double *tau, const double *p, "
                    "double *Q)", _assign("Q", ex.Q))
    out += function("void appell_friction(const double *q, const double *u, const double *p, "
                    "double *f)", _assign("f", ex.friction))
    out += function("void appell_input_map(const double *q, const double *p, double *B, "
                    "double *Q0)", _assign("B", ex.B) + _assign("Q0", ex.Q0))
    rhs = [a - b for a, b in zip(ex.Q, ex.h)]
    forward = [*ex.qdot, *ex.M, *rhs]
    kb = sp.IndexedBase("k", shape=(len(forward) + 1,))
    constants, forward = _hoist_constants(forward, sp.IndexedBase("p"), kb)
    nk = max(len(constants), 1)
    out += [f"#define APPELL_NK {nk}", ""]
    out += function("static void appell_constants_(const double *p, double *k)",
                    _assign("k", constants))
    out += function(
        "static int appell_forward_k_(const double *q, const double *u, const double *tau, "
        "const double *p, const double *k, double *qdot, double *udot)",
        _assign("qdot", forward[:n]) + _assign("A", forward[n:n + m * m])
        + _assign("b", forward[n + m * m:]),
        head=[f"    double A[{m * m}], b[{m}];"],
        tail=["    if (appell_solve_spd_(A, b) && appell_solve_(APPELL_M, A, b)) {",
              "        for (int i = 0; i < APPELL_M; ++i) udot[i] = NAN;",
              "        return 1;",
              "    }",
              "    for (int i = 0; i < APPELL_M; ++i) udot[i] = b[i];",
              "    return 0;"])
    out += [
        ("int appell_forward(const double *q, const double *u, const double *tau, "
         "const double *p, double *qdot, double *udot)"),
        "{",
        "    double k[APPELL_NK];",
        "    appell_constants_(p, k);",
        "    return appell_forward_k_(q, u, tau, p, k, qdot, udot);",
        "}",
        "",
        ("int appell_forward_batch(int count, const double *q, const double *u, "
         "const double *tau, const double *p, double *qdot, double *udot)"),
        "{",
        "    int failed = 0;",
        "    double k[APPELL_NK];",
        "    appell_constants_(p, k);",
        "    for (int i = 0; i < count; ++i)",
        "        failed += appell_forward_k_(q + (long)i * APPELL_N, u + (long)i * APPELL_M,",
        "                                    tau + (long)i * APPELL_K, p, k,",
        "                                    qdot + (long)i * APPELL_N,",
        "                                    udot + (long)i * APPELL_M);",
        "    return failed;",
        "}",
        "",
    ]
    from ..simulate.stick_slip import REST_SPEED
    out += [_C_RK4, _C_MODES.replace("%(rest)r", repr(REST_SPEED))]
    out += function("void appell_inverse(const double *q, const double *u, const double *udot, "
                    "const double *p, double *Q)", _assign("Q", _inverse_rhs(ex)))
    out += function("void appell_qddot(const double *q, const double *u, const double *udot, "
                    "const double *p, double *qddot)", _assign("qddot", ex.qddot))
    signature = ("int appell_inverse_inputs(const double *q, const double *u, "
                 "const double *udot, const double *p, double *tau)")
    if lay.square_inputs:
        rhs_tau = [a - b for a, b in zip(_inverse_rhs(ex), ex.Q0)]
        out += function(
            signature, _assign("A", ex.B) + _assign("b", rhs_tau),
            head=[f"    double A[{m * m}], b[{m}];"],
            tail=["    if (appell_solve_(APPELL_M, A, b)) return 1;",
                  "    for (int i = 0; i < APPELL_M; ++i) tau[i] = b[i];",
                  "    return 0;"])
    else:
        out += function(signature, [], tail=["    return 2;"])
    return "\n".join(out)
