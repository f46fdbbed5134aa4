"""The C emitter: C99 source of the functions :mod:`appell.numeric.codegen` lists, from
the same layout and expressions as the Python, needing only libm (and OpenMP where the
compiler has it).  SymPy's ``C99CodePrinter`` prints the expressions; the forward
dynamics get the parameter-only constants hoisted out, computed once per parameter set.
"""
from __future__ import annotations

import re

import sympy as sp
from sympy.printing.c import C99CodePrinter

from ..escaping import comment_text
from .batch_loops import c_modes, c_rk4
from .codegen import (GENERATOR_VERSION, comment_text_lines, element_assignments,
                      expressions, inverse_rhs, printed_block)
from .solve import c_solve, c_spd_solve

__all__ = ["c_declarations", "c_expression", "c_source"]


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

    def _print_SmoothSign(self, expr):
        return f"appell_sign_({self._print(expr.args[0])}, {self._print(expr.args[1])})"


def _c_printer():
    return _CPrinter({"strict": True})


def c_expression(expr) -> str:
    """One expression as the generated C prints it (the robot-file grammar's constants
    and functions included)."""
    return _c_printer().doprint(sp.sympify(expr, strict=True))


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

    known: dict[sp.Basic, bool] = {}

    def fixed(e) -> bool:
        # bottom up, each node once: asked of every node on the way down, e.atoms()
        # would walk each subtree again at every level above it (quadratic; 25 s of
        # the three-trailer model's C)
        if isinstance(e, sp.Indexed):       # an Atom to SymPy: asked first
            return e.base.label == p_base.label
        if e.is_Atom:
            return True
        if e not in known:
            known[e] = all([fixed(a) for a in e.args])
        return known[e]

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


_C_SIGN = r'''
/* sign(x), or tanh(x / speed) when the smoothing speed is positive. */
static double appell_sign_(double x, double speed)
{
    if (speed > 0.0) return tanh(x / speed);
    return (double)((x > 0.0) - (x < 0.0));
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


def c_declarations() -> str:
    """The prototypes of every function in :func:`c_source` (what ``ffi.cdef`` takes)."""
    return _C_DECLARATIONS


def c_source(model) -> str:
    """C99 source of the functions in this module's docstring (needs only libm)."""
    ex = expressions(model)
    lay = ex.layout
    n, m, k = lay.n, lay.m, lay.k
    pr = _c_printer()
    stmt = lambda target, e: f"    {target} = {e};"
    temp = lambda name, e: f"    const double {name} = {e};"

    def function(signature, assignments, head=(), tail=()):
        body = list(head) + printed_block(pr, assignments, stmt, temp, ex.intermediates,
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
        c_solve(),
        c_spd_solve(m),
        _C_SIGN,
        "void appell_dims(int *dims)",
        "{",
        "    dims[0] = APPELL_N; dims[1] = APPELL_M; dims[2] = APPELL_K; dims[3] = APPELL_NP;",
        "}",
        "",
    ]
    out += function("void appell_qdot(const double *q, const double *u, const double *p, "
                    "double *qdot)", element_assignments("qdot", ex.qdot))
    out += function("void appell_mass(const double *q, const double *p, double *M)",
                    element_assignments("M", ex.M))
    out += function("void appell_bias(const double *q, const double *u, const double *p, "
                    "double *h)", element_assignments("h", ex.h))
    out += function("void appell_inputs(const double *q, const double *tau, const double *p, "
                    "double *Q)", element_assignments("Q", ex.Q))
    out += function("void appell_friction(const double *q, const double *u, const double *p, "
                    "double *f)", element_assignments("f", ex.friction))
    out += function("void appell_input_map(const double *q, const double *p, double *B, "
                    "double *Q0)", element_assignments("B", ex.B) + element_assignments("Q0", ex.Q0))
    rhs = [a - b for a, b in zip(ex.Q, ex.h)]
    forward = [*ex.qdot, *ex.M, *rhs]
    kb = sp.IndexedBase("k", shape=(len(forward) + 1,))
    constants, forward = _hoist_constants(forward, sp.IndexedBase("p"), kb)
    nk = max(len(constants), 1)
    out += [f"#define APPELL_NK {nk}", ""]
    out += function("static void appell_constants_(const double *p, double *k)",
                    element_assignments("k", constants))
    out += function(
        "static int appell_forward_k_(const double *q, const double *u, const double *tau, "
        "const double *p, const double *k, double *qdot, double *udot)",
        element_assignments("qdot", forward[:n]) + element_assignments("A", forward[n:n + m * m])
        + element_assignments("b", forward[n + m * m:]),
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
    out += [c_rk4(), c_modes()]
    out += function("void appell_inverse(const double *q, const double *u, const double *udot, "
                    "const double *p, double *Q)", element_assignments("Q", inverse_rhs(ex)))
    out += function("void appell_qddot(const double *q, const double *u, const double *udot, "
                    "const double *p, double *qddot)", element_assignments("qddot", ex.qddot))
    signature = ("int appell_inverse_inputs(const double *q, const double *u, "
                 "const double *udot, const double *p, double *tau)")
    if lay.square_inputs:
        rhs_tau = [a - b for a, b in zip(inverse_rhs(ex), ex.Q0)]
        out += function(
            signature, element_assignments("A", ex.B) + element_assignments("b", rhs_tau),
            head=[f"    double A[{m * m}], b[{m}];"],
            tail=["    if (appell_solve_(APPELL_M, A, b)) return 1;",
                  "    for (int i = 0; i < APPELL_M; ++i) tau[i] = b[i];",
                  "    return 0;"])
    else:
        out += function(signature, [], tail=["    return 2;"])
    return "\n".join(out)
