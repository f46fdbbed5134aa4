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

import numpy as np
import sympy as sp
from sympy.physics.mechanics import (KanesMethod, Point, ReferenceFrame, RigidBody,
                                     dynamicsymbols, inertia)

from ..robots.spec import RobotSpec, Wheel
from ..symbolic.simplify import canonical, tidy as _tidy  # simplification only
from .compare import numerically_equal, symbolically_equal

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
            self._wheel(wheel)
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

    def _wheel(self, w: Wheel):
        N, B, A = self.N, self.B, self.A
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
            if _value(w.fork_mass, self.spec) > 0:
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


def _value(expr, spec: RobotSpec) -> float:
    return float(sp.sympify(expr, strict=True).subs(spec.values()))


def _independent_rows(rows: sp.Matrix, dep_cols: list[int], spec: RobotSpec, coords,
                      seed: int = 1) -> list[int]:
    """A maximal independent set of constraint rows, chosen at a random configuration."""
    rng = random.Random(seed)
    point = {c: rng.uniform(-3, 3) for c in coords}
    point.update(spec.values())
    A = np.array(rows.xreplace(point).evalf(), dtype=float)
    chosen: list[int] = []
    for i in range(A.shape[0]):
        if np.linalg.matrix_rank(A[chosen + [i]], tol=1e-9) == len(chosen) + 1:
            chosen.append(i)
    if len(chosen) != len(dep_cols) or (
            dep_cols and np.linalg.matrix_rank(A[np.ix_(chosen, dep_cols)], tol=1e-9)
            < len(dep_cols)):
        raise ValueError(f"{spec.name}: {len(chosen)} independent velocity constraint(s) "
                         f"do not determine the {len(dep_cols)} dependent speed(s)")
    return chosen


def kane_model(spec: RobotSpec, simplify=None) -> KaneResult:
    """Equations of motion of a robot by Kane's method: M u-dot_ind = forcing.

    ``simplify`` (elementwise on matrices) replaces appell's canonical
    simplification, e.g. ``sympy.trigsimp`` to time what a SymPy user would do.
    """
    canonical_ = simplify or canonical
    final = simplify or _tidy
    m = _Model(spec)
    names = m.names
    ind = list(spec.independent_speeds)
    dep = [n for n in names if n not in ind]
    u_ind = [m.u[n] for n in ind]
    u_dep = [m.u[n] for n in dep]
    u_all = u_ind + u_dep

    B_all = sp.Matrix(m.constraints).jacobian(u_all)
    rows = _independent_rows(B_all, list(range(len(ind), len(names))), spec,
                             list(m.q.values()))
    vel_constraints = [m.constraints[i] for i in rows]

    kd = [m.q[n].diff(_t) - m.u[n] for n in names]
    km = KanesMethod(m.N, q_ind=[m.q[n] for n in names], u_ind=u_ind, kd_eqs=kd,
                     u_dependent=u_dep, velocity_constraints=vel_constraints)
    km.kanes_equations(m.bodies, m.loads)

    # Everything to appell's plain symbols (dependent speeds still present).
    plain_q = {m.q[n]: sp.Symbol(n, real=True) for n in names}
    plain_u = {m.u[n]: sp.Symbol(n + "_dot", real=True) for n in names}
    plain_ud = {m.u[n].diff(_t): sp.Symbol(n + "_ddot", real=True) for n in names}
    plain_qd = {m.q[n].diff(_t): sp.Symbol(n + "_dot", real=True) for n in names}

    def plain(e):
        return e.xreplace(plain_ud).xreplace(plain_qd).xreplace(plain_u).xreplace(plain_q)

    MM = canonical_(km.mass_matrix.applyfunc(plain))
    FF = canonical_(km.forcing.applyfunc(plain))
    # Stacked: [K_i K_d; C_i C_d] [u-dot_i; u-dot_d] = [f; f_c] (dynamic rows, then
    # differentiated constraints).  Eliminate u-dot_d = C_d^-1 (f_c - C_i u-dot_i).
    p = len(ind)
    K_i, K_d, f = MM[:p, :p], MM[:p, p:], FF[:p, :]
    u = [plain_u[s] for s in u_ind]
    if dep:
        C_i, C_d, f_c = MM[p:, :p], MM[p:, p:], FF[p:, :]
        X = canonical_(C_d.LUsolve(C_i.row_join(f_c)))
        M_red = K_i - K_d * X[:, :p]
        forcing = f - K_d * X[:, p:]
        # Dependent speeds from the velocity constraints: B_i u_i + B_d u_d = 0.
        B = canonical_(sp.Matrix(vel_constraints).jacobian(u_all).applyfunc(plain))
        solved = canonical_(B[:, p:].LUsolve(-B[:, :p] * sp.Matrix(u)))
        u_dep_map = {plain_u[s]: solved[i] for i, s in enumerate(u_dep)}
        forcing = forcing.xreplace(u_dep_map)
    else:
        M_red, forcing = K_i, f
    u_dot = tuple(sp.Symbol(n + "_ddot", real=True) for n in ind)
    return KaneResult(spec.name, tuple(u), u_dot, final(M_red), final(forcing))


def kane_equations_agree(model, spec: RobotSpec, method: str = "symbolic", *,
                         kane: KaneResult | None = None, points: int = 20,
                         digits: int = 50) -> bool:
    """True when an Appell-Maggi model equals Kane's: M and Q - C u - F.

    ``method`` is "symbolic" (differences simplify to zero) or "numeric"
    (differences vanish at ``points`` random points, ``digits`` digits).
    """
    kane = kane or kane_model(spec)
    if tuple(model.u) != kane.u:
        return False
    forcing = model.Q - model.C * sp.Matrix(model.u) - model.F
    pairs = [(model.M, kane.mass_matrix), (forcing, kane.forcing)]
    if method == "symbolic":
        return all(symbolically_equal(a, b) for a, b in pairs)
    if method == "numeric":
        values = model.system.values
        return all(numerically_equal(a, b, values=values, points=points, digits=digits)
                   for a, b in pairs)
    raise ValueError(f"method must be 'symbolic' or 'numeric', got {method!r}")
