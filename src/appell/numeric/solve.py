"""The linear solves the generated code prints, in Python and in C: Gaussian elimination
with partial pivoting (M u-dot = Q - h, and B tau for the inverse), and for the C forward
dynamics an LDL^T of the symmetric positive definite mass matrix unrolled for its size,
which falls back to the pivoting solve where it refuses a pivot.  Texts only: the
emitters (:mod:`appell.numeric.codegen`, :mod:`appell.numeric.c_emitter`) place them.
"""
from __future__ import annotations

#: A pivot below this times the matrix's largest entry makes it singular.
SINGULAR_PIVOT = 1e-14
#: The largest m whose mass-matrix solve is generated as unrolled LDL^T.
MAX_UNROLLED = 24

_PY_SOLVE = '''\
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


def python_solve() -> str:
    """The generated Python's ``_solve(n, A, b)``."""
    return _PY_SOLVE.format(pivot=SINGULAR_PIVOT)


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


def c_solve() -> str:
    """The generated C's ``appell_solve_(n, A, b)``."""
    return _C_SOLVE % {"pivot": SINGULAR_PIVOT}


def c_spd_solve(m: int) -> str:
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
