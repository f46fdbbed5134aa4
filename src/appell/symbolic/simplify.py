"""One simplification strategy for every stage, so results are comparable.

The expressions of wheeled-robot mechanics are rational in the parameters and
speeds and polynomial in sin and cos of the angles.  Writing s = sin(a),
c = cos(a) and reducing modulo s^2 + c^2 - 1 (no power of s above one) gives a
*canonical* form: two expressions are equal exactly when their reduced forms
are, so zero tests are exact and fast, where ``trigsimp`` is slow and may miss.
Other functions (``sign``) are kept as opaque atoms with simplified arguments.

Implementation: the expression is converted once into SymPy's sparse
polynomial ring over ZZ (every symbol, every sin/cos and every opaque atom a
generator), brought over a common denominator and cancelled there, reduced
by replacing s^2 with 1 - c^2 term by term, and only then turned back into an
expression.  Powers of single symbols in denominators are carried as negative
exponents (Laurent monomials) until the end, so the usual denominators
(``2*l1*rc``) cost no gcd at all.  The readable form factors each coefficient
into irreducibles, splitting off at once the factors that are linear in some
symbol (the common case) and leaving only the rest to SymPy's factorizer; the
result is the same expression ``sp.factor`` gives.  Results are cached.
Anything outside this class (floats, radicals, half angles) takes the plain
SymPy route below, unchanged, each expression measured first against the derivation's
budget (:mod:`appell.symbolic.budget`): that route's cost can explode.
"""
from __future__ import annotations

import functools
from math import comb, gcd

import sympy as sp
from sympy.core.mul import _keep_coeff
from sympy.polys.domains import ZZ
from sympy.polys.orderings import lex
from sympy.polys.polyutils import _sort_gens
from sympy.polys.rings import PolyRing

from .budget import charge


def tidy(expr, readable: bool = True):
    """Canonical form; ``readable`` also factors each coefficient (slower).

    Elementwise on matrices.
    """
    if isinstance(expr, sp.MatrixBase):
        return expr.applyfunc(lambda e: tidy(e, readable))
    try:
        hash(expr)
    except TypeError:
        return _tidy(expr, bool(readable))
    return _tidy_cached(expr, bool(readable))


def canonical(expr):
    """The canonical form without factoring: for intermediate results and zero tests."""
    return tidy(expr, readable=False)


def is_zero(expr) -> bool:
    """True when the expression (or every matrix entry) is identically zero."""
    if isinstance(expr, sp.MatrixBase):
        return all(is_zero(e) for e in expr)
    return tidy(expr, readable=False) == 0


def _tidy(expr, readable):
    e = sp.sympify(expr, strict=True)   # never a string: nothing here parses text
    if e.is_Atom:
        return e
    symbols = e.free_symbols
    if not symbols:
        return sp.nsimplify(e) if e.has(sp.sin, sp.cos) else e
    functions = e.atoms(sp.Function)
    e, opaque = hide_opaque(e, functions)
    trig = functions if not opaque else e.atoms(sp.sin, sp.cos)
    e = atomic_angles(e, trig)
    if any(not t.args[0].is_Symbol for t in trig):
        trig = e.atoms(sp.sin, sp.cos)
    angles = sorted({t.args[0] for t in trig}, key=sp.default_sort_key)
    if not all(a.is_Symbol for a in angles):   # e.g. sin(q/2): not canonical, best effort
        charge(e)
        return sp.factor_terms(sp.trigsimp(sp.expand(e))).xreplace(opaque)
    try:
        if not all(x.is_commutative for x in symbols):
            raise NotPolynomial
        # symbols only inside opaque arguments become unused generators: harmless
        return _tidy_ring(e, symbols | set(opaque), angles, opaque, readable)
    except NotPolynomial:
        return _tidy_expr(e, angles, opaque, readable)


_tidy_cached = functools.lru_cache(maxsize=8192)(_tidy)


def clear_caches() -> None:
    """Forget cached results (benchmarks start each run cold), the kinematics' too."""
    from .kinematics import clear_pose_cache
    _tidy_cached.cache_clear()
    integer_ring.cache_clear()
    _factor_expr.cache_clear()
    clear_pose_cache()


@functools.lru_cache(maxsize=None)
def trig_dummies(a):
    """The placeholders for sin(a), cos(a): the same ones every time."""
    return sp.Dummy(f"s_{a}"), sp.Dummy(f"c_{a}")


_opaque_dummies: dict = {}


def hide_opaque(e, functions=None):
    """Replace sign(...) and other non-trig functions by placeholders."""
    opaque = {}
    if functions is None:
        functions = e.atoms(sp.Function)
    if all(isinstance(f, (sp.sin, sp.cos)) for f in functions):
        return e, opaque
    for f in sorted(e.atoms(sp.Function), key=sp.count_ops, reverse=True):
        if isinstance(f, (sp.sin, sp.cos)) or f not in e.atoms(sp.Function):
            continue
        g = f.func(*(tidy(a, readable=False) for a in f.args))
        d = _opaque_dummies.get(g)          # one placeholder per distinct atom
        if d is None:
            d = _opaque_dummies[g] = sp.Dummy(str(f.func))
        opaque[d] = g
        e = e.xreplace({f: d})
    return e, opaque


def atomic_angles(e, trig=None):
    """sin(a + b), sin(2a) -> products of sin and cos of single angles."""
    if trig is None:
        trig = e.atoms(sp.sin, sp.cos)
    compound = [t for t in trig if not t.args[0].is_Symbol]
    if not compound:
        return e
    return e.xreplace({t: sp.expand_trig(t) for t in compound})


# --- the polynomial-ring route ---------------------------------------------------------

class NotPolynomial(Exception):
    """The expression is not rational over ZZ in its symbols, sines and cosines."""


@functools.lru_cache(maxsize=1024)
def integer_ring(gens):
    """The polynomial ring over ZZ in ``gens``, lexicographic: one object per generators,
    so that its elements from different expressions combine."""
    return PolyRing(gens, ZZ, lex)


def _tidy_ring(e, symbols, angles, opaque, readable):
    sc = [trig_dummies(a) for a in angles]
    trig_gens = [s for s, _ in sc] + [c for _, c in sc]
    R = integer_ring(_sort_gens(sorted(symbols | set(trig_gens), key=sp.default_sort_key)))
    index = {g: i for i, g in enumerate(R.symbols)}
    atoms = {g: R.gens[i] for g, i in index.items()}
    for a, (s, c) in zip(angles, sc):
        atoms[sp.sin(a)] = atoms[s]
        atoms[sp.cos(a)] = atoms[c]
    n, d = RingConverter(R, atoms).frac(e)
    return from_ring(n, d, angles, readable).xreplace(opaque)


def from_ring(n, d, angles, readable: bool = True):
    """The canonical expression of n / d, elements of a ring over ZZ (n Laurent, d an
    ordinary polynomial) whose generators include the trigonometric placeholders of
    ``angles`` (:func:`trig_dummies`), ordered as :func:`_tidy_ring` orders them."""
    R = n.ring
    index = {g: i for i, g in enumerate(R.symbols)}
    sc = [trig_dummies(a) for a in angles]
    trig_gens = [s for s, _ in sc] + [c for _, c in sc]
    if not n:
        return sp.Integer(0)
    num, den = _lowest_terms(n, d)
    pairs = [(index[s], index[c]) for s, c in sc]
    reduced = _reduce_ring(num, pairs), _reduce_ring(den, pairs)
    changed = reduced[0] is not num or reduced[1] is not den
    num, den = reduced
    if not num:
        return sp.Integer(0)
    if not den:                 # the denominator vanishes identically
        raise NotPolynomial
    back = {**{s: sp.sin(a) for a, (s, _) in zip(angles, sc)},
            **{c: sp.cos(a) for a, (_, c) in zip(angles, sc)}}
    trig_idx = [index[g] for g in trig_gens]
    if _involves(den, trig_idx):
        num, den = num.cancel(den)
        out = num.as_expr() / den.as_expr()
    else:
        if changed:             # the reduction may leave a common factor: cancel it too
            num, den = _lowest_terms(num, den)
        k = 1
        if readable and den.is_ground and len(num) > 1:
            # a sum over an integer is a sum with fractions: each coefficient keeps its own
            k, den = int(den.LC), R.one
        if not readable:
            out = num.as_expr() / den.as_expr()
        elif not trig_gens:
            out = _factor_expr(num, k) / _factor_expr(den)
        else:
            out = _collect_ring(num, trig_gens, trig_idx, k) / _factor_expr(den)
    return out.xreplace(back)


class RingConverter:
    """Expression -> (n, d) with value n/d: n a Laurent polynomial (negative exponents
    allowed), d an ordinary polynomial without monomial factors (often just 1)."""

    def __init__(self, R, atoms):
        self.R, self.atoms, self.memo = R, atoms, {}
        self.one = R.one

    def frac(self, e):
        r = self.memo.get(e)
        if r is None:
            r = self.memo[e] = self._frac(e)
        return r

    def _frac(self, e):
        R, one = self.R, self.one
        if e.is_Add:
            return self._add([self.frac(a) for a in e.args])
        if e.is_Mul:
            n, d = one, one
            for a in e.args:
                an, ad = self.frac(a)
                n = an if n is one else n * an
                if ad is not one:
                    d = ad if d is one else d * ad
            return n, d
        g = self.atoms.get(e)
        if g is not None:
            return g, one
        if e.is_Pow:
            b, k = e.args
            if not k.is_Integer:
                raise NotPolynomial
            n, d = self.frac(b)
            k = int(k)
            if k < 0:
                n, d, k = *self._inverse(n, d), -k
            return n**k, (d if d is one else d**k)
        if e.is_Integer:
            return R.ground_new(int(e)), one
        if e.is_Rational:
            return R.ground_new(int(e.p)), R.ground_new(int(e.q))
        raise NotPolynomial

    def _inverse(self, n, d):
        if not n:               # 1/0: leave it to the expression route
            raise NotPolynomial
        if len(n) == 1:
            (m, c), = n.items()
            num = d.mul_monom(tuple(-k for k in m))
            if c < 0:
                num, c = -num, -c
            return num, (self.one if c == 1 else self.R.ground_new(c))
        t = tuple(-k for k in map(min, zip(*n.keys())))
        return d.mul_monom(t), n.mul_monom(t)

    def _add(self, terms):
        groups = {}
        for n, d in terms:
            groups.setdefault(d, []).append(n)
        sums = [(d, _sum(self.R, ns)) for d, ns in groups.items()]
        if len(sums) == 1:
            d, n = sums[0]
            return n, d
        lcm = functools.reduce(_lcm, (d for d, _ in sums))
        return _sum(self.R, [n if d == lcm else n * _exquo(lcm, d) for d, n in sums]), lcm


def _sum(R, polys):
    if len(polys) == 1:
        return polys[0]
    acc = {}
    get = acc.get
    for p in polys:
        for m, c in p.items():
            acc[m] = get(m, 0) + c
    return R.dtype([(m, c) for m, c in acc.items() if c])


def _exquo(f, g):
    if g.is_ground:
        return f.quo_ground(g.LC)
    return f.exquo(g)


def _lcm(f, g):
    if f == g:
        return f
    if f.is_ground and g.is_ground:
        a, b = int(f.LC), int(g.LC)
        return f.ring.ground_new(abs(a * b) // gcd(a, b))
    return f.lcm(g)


def _lowest_terms(n, d):
    """n/d (n Laurent) -> coprime polynomials num, den with the leading coefficient
    of den positive: what ``cancel`` gives."""
    R = n.ring
    shift = tuple(-min(k, 0) for k in map(min, zip(*n.keys())))
    num = n.mul_monom(shift) if any(shift) else n
    if not d.is_ground:
        return num.cancel(d.mul_monom(shift) if any(shift) else d)
    # num has no monomial factor in common with x**shift: only integers can cancel.
    c = int(d.LC)
    g = gcd(int(num.content()), c)
    if c < 0:
        g = -g
    if g != 1:
        num, c = num.quo_ground(g), c // g
    return num, R({shift: c})


def _involves(p, idx):
    return any(m[i] for m in p.keys() for i in idx)


def _reduce_ring(p, pairs):
    """Reduce modulo s^2 + c^2 - 1 for each (s, c) pair of generator indices."""
    if not any(m[s] >= 2 for m in p.keys() for s, _ in pairs):
        return p
    acc = {}
    for m, coeff in p.items():
        parts = [(m, coeff)]
        for s, c in pairs:
            k = m[s] // 2
            if not k:
                continue
            new = []
            for mm, cc in parts:
                for j in range(k + 1):       # (1 - c^2)^k
                    e = list(mm)
                    e[s] -= 2 * k
                    e[c] += 2 * j
                    new.append((tuple(e), cc * comb(k, j) * (-1) ** j))
            parts = new
        for mm, cc in parts:
            acc[mm] = acc.get(mm, 0) + cc
    return p.ring.dtype([(m, c) for m, c in acc.items() if c])


def _collect_ring(num, trig_gens, trig_idx, k=1):
    """Group a reduced numerator by trigonometric monomials, each coefficient factored."""
    groups = {}
    for m, coeff in num.items():
        key = tuple(m[i] for i in trig_idx)
        rest = list(m)
        for i in trig_idx:
            rest[i] = 0
        groups.setdefault(key, []).append((tuple(rest), coeff))
    R = num.ring
    return sp.Add(*(_factor_expr(R.dtype(terms), k) * sp.Mul(*(g**k for g, k in zip(trig_gens, key)))
                    for key, terms in groups.items()))


@functools.lru_cache(maxsize=4096)
def _factor_expr(p, k=1):
    """``sp.factor(p.as_expr() / k)``, computed in the ring (k an integer)."""
    c, factors = _factor_list(p)
    return _keep_coeff(sp.Rational(c, k), sp.Mul(*(f.as_expr()**e for f, e in factors)))


def _factor_list(p):
    """Irreducible factors over ZZ, each primitive with positive leading coefficient,
    and the integer left over: as ``factor_list``."""
    R = p.ring
    c, q = p.primitive()
    c = int(c)
    if q.LC < 0:
        c, q = -c, -q
    if q.is_ground:
        return c, []
    out = {}
    tail = tuple(map(min, zip(*q.keys())))
    if any(tail):
        q = q.mul_monom(tuple(-k for k in tail))
        for i, k in enumerate(tail):
            if k:
                out[R.gens[i]] = k
    for f, k in _irreducible_factors(q):
        out[f] = out.get(f, 0) + k
    return c, list(out.items())


def _irreducible_factors(q):
    """q primitive, leading coefficient positive, no monomial factor, not constant.

    If q = a*x + b is linear in some x, then q = g * (q/g) with g = gcd(a, b) free of
    x and q/g irreducible; when a or b is a single term, g = 1 at once."""
    if q.is_ground:
        return []
    best = None
    for i, deg in enumerate(q.degrees()):
        if deg == 1:
            na = sum(1 for m in q.keys() if m[i])
            cost = min(na, len(q) - na)
            if best is None or cost < best[0]:
                best = (cost, i)
                if cost == 1:
                    break
    if best is None:
        return list(q.factor_list()[1])
    cost, i = best
    if cost == 1:
        return [(q, 1)]
    R = q.ring
    a = R.dtype([(m[:i] + (0,) + m[i + 1:], v) for m, v in q.items() if m[i]])
    b = R.dtype([(m, v) for m, v in q.items() if not m[i]])
    g = a.gcd(b)
    if g.is_ground:
        return [(q, 1)]
    if g.LC < 0:
        g = -g
    return _irreducible_factors(g) + [(q.exquo(g), 1)]


# --- the expression route, for what the ring cannot hold -----------------------------

def _tidy_expr(e, angles, opaque, readable):
    sc = [trig_dummies(a) for a in angles]
    s = {a: si for a, (si, _) in zip(angles, sc)}
    c = {a: ci for a, (_, ci) in zip(angles, sc)}
    e = e.xreplace({**{sp.sin(a): s[a] for a in angles}, **{sp.cos(a): c[a] for a in angles}})
    charge(e)
    num, den = sp.fraction(sp.cancel(sp.together(e)))
    gens = [s[a] for a in angles] + [c[a] for a in angles]
    num, den = _reduce(num, gens, s.values()), _reduce(den, gens, s.values())
    back = {**{s[a]: sp.sin(a) for a in angles}, **{c[a]: sp.cos(a) for a in angles}}
    if num == 0:
        return sp.Integer(0)
    if den.free_symbols & set(gens):
        out = sp.cancel(num / den)
    elif not readable:
        out = num / den
    elif not gens:
        out = sp.factor(num) / sp.factor(den)
    else:
        out = _collect(num, gens) / sp.factor(den)
    return out.xreplace(back).xreplace(opaque)


def _reduce(poly, gens, sines):
    """Reduce a polynomial modulo s^2 + c^2 - 1 for each angle."""
    if not gens:
        return sp.expand(poly)
    P = sp.Poly(poly, *gens)
    sines = set(sines)
    out = []
    for monom, coeff in P.terms():
        term = P.domain.to_sympy(coeff)
        for g, k in zip(gens, monom):
            if g in sines and k >= 2:
                c = gens[len(gens) // 2 + gens.index(g)]
                term *= g ** (k % 2) * (1 - c**2) ** (k // 2)
            else:
                term *= g**k
        out.append(term)
    return sp.expand(sp.Add(*out))


def _collect(num, gens):
    """Group a reduced numerator by trigonometric monomials, each coefficient factored."""
    P = sp.Poly(num, *gens)
    return sp.Add(*(sp.factor(P.domain.to_sympy(coeff)) * sp.Mul(*(g**k for g, k in
                                                                    zip(gens, monom)))
                    for monom, coeff in P.terms()))
