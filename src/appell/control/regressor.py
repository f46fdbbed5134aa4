"""The linear-in-parameters (regressor) form of a derived model, for adaptive control.

With the geometry known, the left-hand side of M(q) u-dot + C(q, u) u + F(q, u) = Q
is linear in the remaining physical parameters.  Slotine and Li's adaptive
controller (Slotine & Li 1987, "On the adaptive control of robot manipulators",
Int. J. Robotics Research 6(3)) uses it with a reference speed u_r and
reference acceleration u_r-dot in place of u and u-dot in the inertial terms:

    M(q) u_r-dot + C(q, u) u_r + F(q, u) = Y(q, u, u_r, u_r-dot) theta (+ y0)

theta are *base parameters*: a minimal set of independent combinations of the
unknown parameters, each multiplied by whatever geometry comes with it; Y holds
only signals (coordinates, speeds, references, sign(...) atoms) and the known
parameters.  y0, the part free of unknown parameters, is zero unless some
inertial parameters are declared known.

Which parameters are known.  By default the geometry: the lengths (unit "m")
that place bodies, contact points and supports, and g.  The rolling-resistance
lever arms f1, f2, fc are lengths too, but they only scale a load and are as
uncertain as the normal loads they come with, so N1*f1 is one base parameter.
A centre-of-mass offset such as l2 counts as geometry: theta absorbs m3*l2.

Method.  Each entry of L = M u_r-dot + C u_r + F is brought to the canonical
form N_i / D_i of :mod:`appell.symbolic.simplify`; D_i must be free of unknown
parameters.  N_i is a polynomial in signal monomials s_k, and the coefficient of
each is c_k = sum over monomials mu of the unknown parameters of A_k,mu * mu,
with A_k,mu in the field K of rational functions of the known parameters: the
geometry stays symbolic, and the linear algebra over K is exact (SymPy's
DomainMatrix over a fraction field), so the result holds for generic geometry;
for the built-in robots Y divides only by lengths the model divides by.  theta is the first maximal set of c_k
that is independent over K (mass-matrix terms first, then Coriolis, then F),
each stripped of its number and of known factors Y would have to divide by
(l1 - l3, or a length Y divides by anyway); the echelon form of A^T gives every
other c_k as a K-combination B_k of theta, and Y_ij = sum_k s_k B_kj / D_i.
The columns of Y are then independent functions, so no smaller theta exists.

A structured model (trailers: ``appell.symbolic.structure``) keeps its intermediates
z, w in Y as signals: they are functions of q and of the geometry alone (the kinematics'
solution and its rates), so no unknown parameter hides in them.
"""
from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np
import sympy as sp
from sympy.polys.domains import QQ
from sympy.polys.matrices import DomainMatrix

from ..symbolic.kinematics import pose
from ..symbolic.simplify import canonical, tidy
from ..symbolic.structure import expand


@dataclass(frozen=True)
class Regressor:
    """M u_r-dot + C u_r + F = Y theta + y0 (Slotine & Li 1987), theta the base parameters.

    y0 collects the terms free of unknown parameters: zero unless ``known`` holds
    inertial parameters.
    """
    theta: tuple[sp.Expr, ...]          # base parameters, in physical parameter symbols
    names: tuple[str, ...]              # "theta1", "theta2", ...
    origins: tuple[str, ...]            # where each first appears: "alpha1_dot_r_dot in row 1"
    Y: sp.Matrix                        # m x p
    y0: sp.Matrix                       # m x 1
    speeds_r: tuple[sp.Symbol, ...]     # u_r
    accels_r: tuple[sp.Symbol, ...]     # u_r-dot
    known: tuple[str, ...]              # parameters treated as known (they may appear in Y)

    def theta_values(self, values: Mapping[str, float]) -> np.ndarray:
        """theta at the given parameter values (by name; known ones included)."""
        symbols = set().union(*(t.free_symbols for t in self.theta))
        if missing := sorted(s.name for s in symbols if s.name not in values):
            raise KeyError(f"no value for {', '.join(missing)}")
        point = {s: values[s.name] for s in symbols}
        return np.array([float(t.xreplace(point)) for t in self.theta])


def default_known(model) -> tuple[str, ...]:
    """The geometry: lengths that place bodies, contacts or supports, and g."""
    s = model.system
    placed = set().union(*(pose(b.chain).free_symbols for b in s.bodies),
                         *(c.point.free_symbols for c in s.contacts),
                         *(p.point.free_symbols for p in s.supports))
    return tuple(p.name for p in s.parameters
                 if (p.unit == "m" and p.symbol in placed) or p.name == "g")


def regressor(model, known: Iterable[str] | None = None) -> Regressor:
    """The linear parameterisation of Slotine & Li (1987) of a derived model.

    ``known``: names of the parameters taken as known (default :func:`default_known`).
    """
    known = tuple(default_known(model) if known is None else known)
    if bad := set(known) - set(model.parameters):
        raise ValueError(f"unknown parameter names: {sorted(bad)}")
    unknown = {p.symbol for n, p in model.parameters.items() if n not in known}
    fixed = [model.parameters[n].symbol for n in known]
    ur = tuple(sp.Symbol(f"{s.name}_r") for s in model.u)
    urd = tuple(sp.Symbol(f"{s.name}_r_dot") for s in model.u)
    L = model.M * sp.Matrix(urd) + model.C * sp.Matrix(ur) + model.F
    cands, dens, y0 = _coefficients(L, unknown, set(fixed))
    kind = lambda s: 0 if s.has(*urd) else 1 if s.has(*ur) else 2      # M, C, F
    cands.sort(key=lambda c: (kind(c[1]), c[0], sp.default_sort_key(c[1])))

    # A^T: one column per candidate c_k, one row per monomial mu, entries in K
    K = QQ.frac_field(*fixed) if fixed else QQ
    monomials = {mu: n for n, mu in enumerate(dict.fromkeys(mu for *_, c in cands for mu in c))}
    AT = [[K.zero] * len(cands) for _ in monomials]
    for k, (_, _, c) in enumerate(cands):
        for mu, a in c.items():
            AT[monomials[mu]][k] = K.from_sympy(a)
    R, pivots = DomainMatrix(AT, (len(monomials), len(cands)), K).rref()
    R = R.to_Matrix()           # candidate k = sum_j R[j, k] * candidate pivots[j]

    value = [tidy(sum(a * mu for mu, a in cands[k][2].items())) for k in pivots]
    theta = [_base(c, unknown) for c in value]
    Y = sp.zeros(len(L), len(pivots))
    for k, (i, s, _) in enumerate(cands):
        for j, (c, t) in enumerate(zip(value, theta)):
            Y[i, j] += s * R[j, k] * c / t
    Y = tidy(sp.Matrix(len(L), len(pivots), lambda i, j: Y[i, j] / dens[i]))
    for j, t in enumerate(theta):           # a length theta_j carries but Y divides by
        move = sp.Mul(*(x**min(k, max(sp.degree(sp.fraction(y)[1], x) for y in Y[:, j]))
                        for x, k in t.as_powers_dict().items() if x in fixed and k > 0))
        theta[j], Y[:, j] = t / move, tidy(Y[:, j] * move)
    return Regressor(theta=tuple(theta), names=tuple(f"theta{j + 1}" for j in range(len(theta))),
                     origins=tuple(f"{cands[k][1]} in row {cands[k][0] + 1}" for k in pivots),
                     Y=Y, y0=tidy(y0), speeds_r=ur, accels_r=urd, known=known)


def _coefficients(L, unknown, fixed):
    """Split each L_i = N_i / (const_i * den_i) (const_i free of signals) into candidates
    (i, signal monomial s, {mu: coefficient in K}), den_i, and the part free of unknowns."""
    cands, dens, y0 = [], [], sp.zeros(len(L), 1)
    for i, e in enumerate(L):
        num, den = sp.fraction(canonical(e))
        inside = set().union(*(f.free_symbols for f in num.atoms(sp.Function)))
        if bad := (den.free_symbols | inside) & unknown:
            raise ValueError(f"row {i + 1} is not linear in {sorted(map(str, bad))}: "
                             "declare them known")
        const, den = den.as_independent(*(den.free_symbols - fixed), as_Add=False)
        dens.append(den)
        atoms = {f: sp.Dummy() for f in num.atoms(sp.Function)}
        back = {d: f for f, d in atoms.items()}
        gens = sorted(num.free_symbols & unknown, key=sp.default_sort_key)
        signals = [*sorted(num.free_symbols - unknown - fixed, key=sp.default_sort_key),
                   *atoms.values()]
        terms = {}
        for monom, a in sp.Poly(num.xreplace(atoms), *gens, *signals).terms():
            mu = sp.Mul(*(g**k for g, k in zip(gens, monom)))
            s = sp.Mul(*(g**k for g, k in zip(signals, monom[len(gens):]))).xreplace(back)
            if mu == 1:
                y0[i] += s * a / (const * den)
            else:
                terms.setdefault(s, {})[mu] = a / const
        cands += [(i, s, c) for s, c in terms.items()]
    return cands, dens, y0


def _base(c, unknown):
    """c without its number and its factors of known parameters other than powers of
    one symbol (a factor like l1 - l3 could vanish, and Y would divide by it)."""
    keep = lambda f: f.free_symbols & unknown or f.as_base_exp()[0].is_Symbol
    return sp.Mul(*(f for f in sp.Mul.make_args(c) if not f.is_Number and keep(f)))


def _sign(x):
    return (x > 0) - (x < 0)


def regressor_function(reg: Regressor, model, values: Mapping[str, float] | None = None,
                       known_part: bool = False):
    """f(q, u, u_r, u_r_dot) -> Y as an (m, p) array (with ``known_part``: (Y, y0)).

    The known parameters take the model's values, or ``values`` (by name); q has every
    coordinate of ``model.q``.  Plain ``math`` code with common subexpressions shared:
    a few microseconds a call.
    """
    vals = {n: p.value for n, p in model.parameters.items()} | dict(values or {})
    point = {model.parameters[n].symbol: vals[n] for n in reg.known}
    # a structured model's intermediates are signals of Y (functions of q and the known
    # geometry): written out here, so that the numeric function needs only q and u
    Y, y0 = (expand(e, model.intermediates).xreplace(point) for e in (reg.Y, reg.y0))
    out = [Y.tolist(), list(y0)] if known_part else Y.tolist()
    args = [*model.q, *model.u, *reg.speeds_r, *reg.accels_r]
    raw = sp.lambdify(args, out, modules=[{"sign": _sign}, "math"], cse=True)
    if known_part:
        def f(q, u, ur, ur_dot):
            Y, y0 = raw(*q, *u, *ur, *ur_dot)
            return np.array(Y, dtype=float).reshape(len(y0), -1), np.array(y0, dtype=float)
    else:
        def f(q, u, ur, ur_dot):
            return np.array(raw(*q, *u, *ur, *ur_dot), dtype=float).reshape(reg.Y.shape)
    return f


@dataclass(frozen=True)
class CurrentRegressor:
    """The model driven by armature currents, linear in its parameters:

        Y theta + y0 = Q(K i)   ->   [Y, -B diag(i)] [theta; K] + y0 = 0,

    K_k = eta n k_t the torque per ampere of motor k (one more unknown each), B = dQ/dtau.
    With y0 = 0 (no inertial parameter known) the stacked equations fix [theta; K] up to
    a common scale: one figure from a datasheet (a K_k, a mass) fixes it."""
    mechanical: Regressor
    K: tuple[sp.Expr, ...]              # eta n k_t of each motor, in the model's symbols
    currents: tuple[sp.Symbol, ...]     # i_<input>
    Y: sp.Matrix                        # m x (p + k): [Y, -B diag(i)]


def current_regressor(reg: Regressor, model, spec) -> CurrentRegressor:
    """:class:`CurrentRegressor` of a robot whose driven wheels have motors."""
    motors = [w.motor for w in spec.wheels if w.driven]
    if any(m is None for m in motors):
        raise ValueError(f"{spec.name}: every driven wheel needs a [wheel.motor]")
    K = tuple(m.gear_efficiency * m.gear_ratio * m.torque_constant for m in motors)
    currents = tuple(sp.Symbol(f"i_{tau.name}", real=True) for tau in model.inputs)
    B = model.Q.jacobian(model.inputs)
    Y = reg.Y.row_join(-B * sp.diag(*currents))
    return CurrentRegressor(reg, K, currents, Y)


@dataclass(frozen=True)
class ElectricalRegressor:
    """The armature circuits, linear in their parameters: V_k = Y_k theta_k with
    Y_k = [i_k, di_k/dt, w_k] and theta_k = (R, L, n k_e) (appell.actuators.dc_motor)."""
    theta: tuple[tuple[sp.Expr, sp.Expr, sp.Expr], ...]     # per motor
    names: tuple[str, ...]                                  # the inputs they drive


def electrical_regressor(spec) -> ElectricalRegressor:
    motors = [(w.torque, w.motor) for w in spec.wheels if w.driven]
    if any(m is None for _, m in motors):
        raise ValueError(f"{spec.name}: every driven wheel needs a [wheel.motor]")
    return ElectricalRegressor(tuple((m.resistance, m.inductance,
                                      m.gear_ratio * m.back_emf_constant) for _, m in motors),
                               tuple(name for name, _ in motors))


def electrical_rows(current, current_rate, wheel_speed) -> np.ndarray:
    """(N, 3) rows [i, di/dt, w] of one motor's V = R i + L di/dt + n k_e w."""
    return np.column_stack([current, current_rate, wheel_speed])
