"""An independent derivation by Kane's method (``sympy.physics.mechanics.KanesMethod``).

The kinematics are built here from a :class:`~appell.robots.spec.RobotSpec`
with SymPy's own vector machinery (reference frames, points, ``v2pt_theory``),
not with :mod:`appell.symbolic.kinematics` or :mod:`appell.robots.build`, so an
agreement with the Appell-Maggi model checks both derivations.  The conventions
are those of ``appell.robots.build``:

* chassis frame at the reference point A on the ground, (x_A, y_A, 0), yawed by
  beta about the world z; x forward, y left, z up;
* a fixed wheel: centre at (px, py, r) in the chassis frame, mounting frame
  yawed by ``orientation``, the wheel spinning about the mounting y (axle);
* a castor: pivot at (px, py, r), fork yawed by the swivel angle, wheel centre
  at (-trail, 0, 0) in the fork frame, spinning about the fork y;
* a trailer: frame at its hitch, a point of the body in front, yawed by its
  heading about the vertical; its wheels placed in it like the chassis's;
* the contact point is directly below the wheel centre; the wheel's material
  velocity there vanishes along the mounting x (rolling) and y (lateral), or, for a
  Swedish wheel whose rollers are at angle g to the axle, along sin(g) x + cos(g) y
  alone.

Generalized speeds are u_i = q-dot_i.  KanesMethod returns the equations for
all speeds, the dynamic rows stacked on the differentiated velocity
constraints; :func:`kane_model` eliminates the dependent accelerations and
speeds, giving ``mass_matrix * u-dot_ind = forcing`` in appell's plain symbols
(``beta``, ``beta_dot``, ``beta_ddot``).
"""
from __future__ import annotations

import random
from dataclasses import dataclass
from functools import lru_cache

import mpmath
import numpy as np
import sympy as sp
from sympy.physics.mechanics import (KanesMethod, Point, ReferenceFrame, RigidBody,
                                     dynamicsymbols, inertia)

from ..robots.parts import RobotSpec, Wheel
from ..symbolic.simplify import canonical, tidy as _tidy  # simplification only
from .compare import model_points, numerically_equal, symbolically_equal

_t = dynamicsymbols._t


@dataclass(frozen=True, eq=False)
class KaneResult:
    """``mass_matrix * u_dot = forcing`` for the independent speeds ``u``."""
    name: str
    u: tuple[sp.Symbol, ...]          # independent speeds, e.g. alpha1_dot
    u_dot: tuple[sp.Symbol, ...]      # their derivatives, e.g. alpha1_ddot
    mass_matrix: sp.Matrix
    forcing: sp.Matrix


class _Model:
    """The SymPy-mechanics objects of one robot."""

    def __init__(self, spec: RobotSpec):
        self.spec = spec
        self.names = spec.coordinate_names
        self.q = {n: dynamicsymbols(n, real=True) for n in self.names}
        self.u = {n: dynamicsymbols(f"u_{n}", real=True) for n in self.names}
        self.qdot_to_u = {self.q[n].diff(_t): self.u[n] for n in self.names}
        self.bodies: list[RigidBody] = []
        self.loads: list[tuple] = []
        self.constraints: list[sp.Expr] = []
        self.N = ReferenceFrame("N")
        self.O = Point("O")
        self.O.set_vel(self.N, 0)
        self._chassis()
        for wheel in spec.wheels:
            self._wheel(wheel, self.A, self.B)
        self._trailers()
        g, slope = spec.gravity, spec.slope
        down = -self.N.z if slope is None else -sp.sin(slope) * self.N.x - sp.cos(slope) * self.N.z
        for body in self.bodies:
            if body.mass != 0:
                self.loads.append((body.masscenter, body.mass * g * down))

    def _chassis(self):
        spec, N = self.spec, self.N
        x, y, beta = (self.q[n] for n in spec.pose)
        self.B = B = ReferenceFrame("B")
        B.orient_axis(N, N.z, beta)
        self.A = A = self.O.locatenew("A", x * N.x + y * N.y)
        A.set_vel(N, A.pos_from(self.O).dt(N))
        ch = spec.chassis
        cx, cy = ch.center_of_mass
        S = A.locatenew("S", cx * B.x + cy * B.y + ch.center_of_mass_height * B.z)
        S.v2pt_theory(A, N, B)
        self.bodies.append(RigidBody("chassis", S, B, ch.mass,
                                     (inertia(B, 0, 0, ch.yaw_inertia), S)))
        for load in spec.payloads:         # fixed to the chassis
            px, py, pz = load.center_of_mass
            P = A.locatenew(f"P_{load.name}", px * B.x + py * B.y + pz * B.z)
            P.v2pt_theory(A, N, B)
            self.bodies.append(RigidBody(f"payload_{load.name}", P, B, load.mass,
                                         (inertia(B, *load.inertia), P)))

    def _trailers(self):
        """Each trailer: a frame at its hitch (a point of the body in front), yawed by its
        heading about N.z (or about the front body's z if the angle is relative)."""
        N, point, front = self.N, self.A, self.B
        for t in self.spec.trailers:
            F = ReferenceFrame(f"T_{t.name}")
            F.orient_axis(front if t.relative else N, N.z, self.q[t.heading])
            hx, hy = t.hitch
            H = point.locatenew(f"H_{t.name}", hx * front.x + hy * front.y)
            H.v2pt_theory(point, N, front)
            cx, cy = t.center_of_mass
            G = H.locatenew(f"G_{t.name}", cx * F.x + cy * F.y + t.center_of_mass_height * F.z)
            G.v2pt_theory(H, N, F)
            self.bodies.append(RigidBody(f"trailer_{t.name}", G, F, t.mass,
                                         (inertia(F, 0, 0, t.yaw_inertia), G)))
            for wheel in t.wheels:
                self._wheel(wheel, H, F)
            point, front = H, F

    def _wheel(self, w: Wheel, A: Point, B: ReferenceFrame):
        """A wheel on the body whose frame is B, placed from its point A."""
        N = self.N
        px, py = w.position
        r = w.radius
        mount_point = A.locatenew(f"P_{w.name}", px * B.x + py * B.y + r * B.z)
        mount_point.v2pt_theory(A, N, B)
        F = ReferenceFrame(f"F_{w.name}")          # mounting frame (fork of a castor)
        if w.kind in ("fixed", "swedish"):
            F.orient_axis(B, B.z, w.orientation)
            centre = mount_point
        else:
            F.orient_axis(B, B.z, self.q[w.swivel])
            centre = mount_point.locatenew(f"C_{w.name}", -w.trail * F.x)
            centre.v2pt_theory(mount_point, N, F)
            if w.fork_mass != 0 or w.fork_yaw_inertia != 0:   # as build.has_fork
                G = mount_point.locatenew(f"G_{w.name}", -w.trail / 2 * F.x)
                G.v2pt_theory(mount_point, N, F)
                self.bodies.append(RigidBody(f"fork_{w.name}", G, F, w.fork_mass,
                                             (inertia(F, 0, 0, w.fork_yaw_inertia), G)))
        W = ReferenceFrame(f"W_{w.name}")
        W.orient_axis(F, F.y, self.q[w.angle])
        Id, Is = w.diametral_inertia, w.spin_inertia
        self.bodies.append(RigidBody(f"wheel_{w.name}", centre, W, w.mass,
                                     (inertia(W, Id, Is, Id), centre)))
        if w.motor is not None:        # the rotor: n times the wheel's turn, on its axle
            R = ReferenceFrame(f"R_{w.name}")
            R.orient_axis(F, F.y, w.motor.gear_ratio * self.q[w.angle])
            Jd, Js = w.motor.rotor_diametral_inertia, w.motor.rotor_inertia
            self.bodies.append(RigidBody(f"rotor_{w.name}", centre, R, sp.Integer(0),
                                         (inertia(R, Jd, Js, Jd), centre)))
        contact = centre.locatenew(f"K_{w.name}", -r * N.z)
        v = contact.v2pt_theory(centre, N, W)     # material point of the wheel
        held = ((sp.sin(w.roller_angle) * F.x + sp.cos(w.roller_angle) * F.y,)
                if w.kind == "swedish" else (F.x, F.y))   # free rollers: one direction
        for e in held:
            self.constraints.append(sp.expand(v.dot(e).xreplace(self.qdot_to_u)))
        spin = self.u[w.angle]
        N_load = sp.Symbol(w.normal_load, positive=True)
        if w.rolling_resistance != 0:
            self.loads.append((W, -N_load * w.rolling_resistance * sp.sign(spin) * F.y))
        if w.driven:
            T = sp.Symbol(w.torque, real=True)
            self.loads.append((W, T * F.y))
            self.loads.append((B, -T * F.y))
        if w.steering_torque:                  # a steered wheel's steering, about the vertical
            T = sp.Symbol(w.steering_torque, real=True)
            self.loads.append((W, T * F.z))
            self.loads.append((B, -T * F.z))


def _independent_rows(rows: sp.Matrix, dep_cols: list[int], values: dict, coords,
                      name: str, seed: int = 1) -> list[int]:
    """A maximal independent set of constraint rows, chosen at a random configuration."""
    rng = random.Random(seed)
    point = {c: rng.uniform(-3, 3) for c in coords}
    point.update(values)
    A = np.array(rows.xreplace(point).evalf(), dtype=float)
    chosen: list[int] = []
    for i in range(A.shape[0]):
        if np.linalg.matrix_rank(A[chosen + [i]], tol=1e-9) == len(chosen) + 1:
            chosen.append(i)
    if len(chosen) != len(dep_cols) or (
            dep_cols and np.linalg.matrix_rank(A[np.ix_(chosen, dep_cols)], tol=1e-9)
            < len(dep_cols)):
        raise ValueError(f"{name}: {len(chosen)} independent velocity constraint(s) "
                         f"do not determine the {len(dep_cols)} dependent speed(s)")
    return chosen


@dataclass(frozen=True, eq=False)
class _Stacked:
    """KanesMethod's equations in appell's plain symbols, dependent speeds still in:
    [K_i K_d; C_i C_d] [u-dot_i; u-dot_d] = [f; f_c], and B the velocity constraints'
    Jacobian (B_i u_i + B_d u_d = 0)."""
    name: str
    p: int                              # number of independent speeds
    u: tuple[sp.Symbol, ...]            # independent speeds
    u_dep: tuple[sp.Symbol, ...]
    mass_matrix: sp.Matrix
    forcing: sp.Matrix
    B: sp.Matrix

    @property
    def size(self) -> int:
        return sp.count_ops(self.mass_matrix) + sp.count_ops(self.forcing)


def _kane_stacked(spec: RobotSpec) -> _Stacked:
    m = _Model(spec)
    return stack_equations(spec.name, m.N, m.q, m.u, m.constraints, m.bodies, m.loads,
                           spec.independent_speeds, spec.values())


def canonical_zero(e) -> bool:
    """A pivot test for symbolic LU: zero when its canonical form is (SymPy's own test
    misses sin^2 + cos^2 - 1, takes it as a pivot and returns nan)."""
    return canonical(e) == 0


def stack_equations(name: str, N, q: dict, u: dict, constraints, bodies, loads,
                    independent, values: dict, constraint_solver="LU") -> _Stacked:
    """KanesMethod on bodies and loads with velocity constraints, in appell's plain
    symbols.  ``q``, ``u``: coordinate name -> its dynamic symbol and its speed's, in the
    coordinates' order; the constraints may use q-dot or u."""
    names = list(q)
    ind = list(independent)
    dep = [n for n in names if n not in ind]
    u_ind, u_dep = [u[n] for n in ind], [u[n] for n in dep]
    u_all = u_ind + u_dep
    qd_to_u = {q[n].diff(_t): u[n] for n in names}
    constraints = [sp.sympify(e).xreplace(qd_to_u) for e in constraints]
    rows = _independent_rows(sp.Matrix(constraints).jacobian(u_all),
                             list(range(len(ind), len(names))), values, list(q.values()), name)
    vel_constraints = [constraints[i] for i in rows]

    km = KanesMethod(N, q_ind=[q[n] for n in names], u_ind=u_ind,
                     kd_eqs=[q[n].diff(_t) - u[n] for n in names], u_dependent=u_dep,
                     velocity_constraints=vel_constraints, constraint_solver=constraint_solver)
    km.kanes_equations(bodies, loads)

    # Everything to appell's plain symbols (dependent speeds still present).
    plain_q = {q[n]: sp.Symbol(n, real=True) for n in names}
    plain_u = {u[n]: sp.Symbol(n + "_dot", real=True) for n in names}
    plain_ud = {u[n].diff(_t): sp.Symbol(n + "_ddot", real=True) for n in names}
    plain_qd = {q[n].diff(_t): sp.Symbol(n + "_dot", real=True) for n in names}

    def plain(e):
        return e.xreplace(plain_ud).xreplace(plain_qd).xreplace(plain_u).xreplace(plain_q)

    B = sp.Matrix(vel_constraints).jacobian(u_all).applyfunc(plain)
    return _Stacked(name, len(ind), tuple(plain_u[s] for s in u_ind),
                    tuple(plain_u[s] for s in u_dep), km.mass_matrix.applyfunc(plain),
                    km.forcing.applyfunc(plain), B)


def kane_model(spec: RobotSpec, simplify=None, stacked: _Stacked | None = None) -> KaneResult:
    """Equations of motion of a robot by Kane's method: M u-dot_ind = forcing.

    ``simplify`` (elementwise on matrices) replaces appell's canonical
    simplification, e.g. ``sympy.trigsimp`` to time what a SymPy user would do.
    """
    return eliminate(stacked or _kane_stacked(spec), simplify)


def eliminate(k: _Stacked, simplify=None) -> KaneResult:
    """Kane's reduced equations from the stacked ones, simplified by ``simplify``
    (default appell's canonical form, then its readable form)."""
    canonical_ = simplify or canonical
    final = simplify or _tidy
    MM, FF = canonical_(k.mass_matrix), canonical_(k.forcing)
    # Eliminate u-dot_d = C_d^-1 (f_c - C_i u-dot_i), then the dependent speeds.
    p, u = k.p, list(k.u)
    K_i, K_d, f = MM[:p, :p], MM[:p, p:], FF[:p, :]
    if k.u_dep:
        C_i, C_d, f_c = MM[p:, :p], MM[p:, p:], FF[p:, :]
        X = canonical_(C_d.LUsolve(C_i.row_join(f_c), iszerofunc=canonical_zero))
        M_red = K_i - K_d * X[:, :p]
        forcing = f - K_d * X[:, p:]
        B = canonical_(k.B)
        solved = canonical_(B[:, p:].LUsolve(-B[:, :p] * sp.Matrix(u),
                                             iszerofunc=canonical_zero))
        forcing = forcing.xreplace({s: solved[i] for i, s in enumerate(k.u_dep)})
    else:
        M_red, forcing = K_i, f
    u_dot = tuple(sp.Symbol(s.name[:-len("_dot")] + "_ddot", real=True) for s in k.u)
    return KaneResult(k.name, tuple(u), u_dot, final(M_red), final(forcing))


def _reduced_at(k: _Stacked, point: dict, digits: int):
    """Kane's reduced M and forcing at a point, the elimination done in numbers."""
    B_f, MM_f, FF_f, args, dep = _numeric_functions(k)
    with mpmath.workdps(digits):
        at = [mpmath.mpf(sp.Float(point[a], digits)) if a in point else None for a in args]
        value = lambda f: mpmath.matrix(f(*at))
        p = k.p
        B = value(B_f)
        ud = mpmath.lu_solve(B[:, p:], -(B[:, :p] * mpmath.matrix([point[s] for s in k.u])))
        for i, j in enumerate(dep):           # the dependent speeds, from the constraints
            at[j] = ud[i]
        MM, FF = value(MM_f), value(FF_f)
        n = MM.rows
        M_red, forcing = MM[0:p, 0:p], FF[0:p, 0]
        if n > p:
            C_d_inv = mpmath.inverse(MM[p:n, p:n])
            M_red = M_red - MM[0:p, p:n] * (C_d_inv * MM[p:n, 0:p])
            forcing = forcing - MM[0:p, p:n] * (C_d_inv * FF[p:n, 0])
        return M_red, forcing


@lru_cache(maxsize=1)      # _Stacked hashes by identity: the result of one comparison
def _numeric_functions(k: _Stacked):
    """Kane's matrices as mpmath functions of one argument list."""
    args = sorted(k.mass_matrix.free_symbols | k.forcing.free_symbols | k.B.free_symbols,
                  key=str)
    dep = [args.index(s) for s in k.u_dep if s in args]
    f = lambda A: sp.lambdify(args, A, "mpmath")
    return f(k.B), f(k.mass_matrix), f(k.forcing), args, dep


def kane_numeric_difference(model, spec: RobotSpec, *, stacked: _Stacked | None = None,
                            points: int = 20, digits: int = 50, seed: int = 0) -> float:
    """Largest difference of M and Q - C u - F from Kane's at random states, Kane's
    elimination of the dependent speeds and accelerations done numerically (for robots
    whose KanesMethod output is too large to simplify)."""
    from .compare import mpmath_number
    k = stacked or _kane_stacked(spec)
    forcing = model.Q - model.C * sp.Matrix(model.u) - model.F
    worst, functions = 0.0, None
    for point in model_points(model, points, digits, seed):
        M_k, f_k = _reduced_at(k, point, digits)
        if functions is None:          # appell's side as mpmath functions, made once
            args = sorted(point, key=str)
            functions = [sp.lambdify(args, A, "mpmath", cse=True) for A in (model.M, forcing)]
        with mpmath.workdps(digits):
            at = [mpmath_number(point[a]) for a in args]
            M_a, f_a = (mpmath.matrix(fn(*at)) for fn in functions)
            worst = max(worst, float(mpmath.mnorm(M_a - M_k, 1)),
                        float(mpmath.mnorm(f_a - f_k, 1)))
    return worst


# KanesMethod's raw output above this many operations is compared in numbers, not
# simplified (a steered wheel's: its canonical form takes minutes of gcds).
SYMBOLIC_KANE_LIMIT = 10_000


def kane_comparison(model, spec: RobotSpec, method: str = "symbolic", *,
                    kane: KaneResult | None = None, points: int = 20,
                    digits: int = 50) -> tuple[bool, str]:
    """Whether an Appell-Maggi model equals Kane's (M and Q - C u - F), and how it was told.

    ``method`` is "symbolic" (differences simplify to zero) or "numeric"
    (differences vanish at ``points`` random points, ``digits`` digits).  Where
    KanesMethod's raw output is larger than ``SYMBOLIC_KANE_LIMIT`` operations,
    "symbolic" compares in numbers too, with Kane's eliminations done numerically.
    """
    if method not in ("symbolic", "numeric"):
        raise ValueError(f"method must be 'symbolic' or 'numeric', got {method!r}")
    numeric_how = f"{points} points x {digits} digits"
    if kane is None:
        stacked = _kane_stacked(spec)
        if method == "numeric" or stacked.size > SYMBOLIC_KANE_LIMIT:
            how = numeric_how + ("" if method == "numeric" else
                                 f" (Kane's output has {stacked.size} operations: "
                                 "eliminated in numbers)")
            if tuple(model.u) != stacked.u:
                return False, how
            return kane_numeric_difference(model, spec, stacked=stacked, points=points,
                                           digits=digits) < 10.0 ** (10 - digits), how
        kane = kane_model(spec, stacked=stacked)
    how = numeric_how if method == "numeric" else "simplified to zero"
    if tuple(model.u) != kane.u:
        return False, how
    forcing = model.Q - model.C * sp.Matrix(model.u) - model.F
    pairs = [(model.M, kane.mass_matrix), (forcing, kane.forcing)]
    if method == "symbolic":
        return all(symbolically_equal(a, b) for a, b in pairs), how
    values = model.system.values
    return all(numerically_equal(a, b, values=values, points=points, digits=digits,
                                 intermediates=model.intermediates) for a, b in pairs), how


def kane_equations_agree(model, spec: RobotSpec, method: str = "symbolic", *,
                         kane: KaneResult | None = None, points: int = 20,
                         digits: int = 50) -> bool:
    """True when an Appell-Maggi model equals Kane's (:func:`kane_comparison`)."""
    return kane_comparison(model, spec, method, kane=kane, points=points, digits=digits)[0]
