"""The final model M q-ddot_M + C q-dot_M + F = Q (eq. 17), and ``derive`` that makes it.

``derive`` runs the stages in the paper's order:

    kinematics -> constraints (J, gamma*, D) -> Maggi's projection of the
    Appell equations, body by body (M, h_M) -> C, F, Q

The Appell function S, the Appell equations M_q q-ddot + h_q = Pi in all
coordinates and the generalized forces Pi with the friction unknowns (eqs. 8-14)
are attributes of the model too, computed when first asked for.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np
import sympy as sp

from ..errors import ModelError
from ..progress import stage
from .appell import appell_equations
from .budget import DerivationTooLarge, budget, what_swelled
from .constraints import constraint_bias, constraint_jacobian, structured_speed_transform
from .forces import friction_generalized_forces, generalized_forces, reduced_generalized_forces
from .gibbs import gibbs_function
from .maggi import coriolis_by_body, mass_matrix_by_body, on_constraints, project_bodies
from .model_cache import kept_matrices, model_entry
from .ring_route import jacobian_and_bias, mass_and_coriolis, reduced_forces
from .simplify import tidy
from .structure import NONE, Intermediates, expand, rate, values, with_rates
from .system import APPLIED, INPUT, MechanicalSystem, Parameter


@dataclass(frozen=True, eq=False)
class DynamicModel:
    """An immutable derived model; every matrix is a SymPy matrix.

    Coordinates ``q`` and speeds are plain symbols (``beta``, ``beta_dot``);
    ``u`` are the independent speeds q-dot_M and ``u_dot`` their derivatives.
    """
    name: str
    system: MechanicalSystem
    q: tuple[sp.Symbol, ...]
    qd: tuple[sp.Symbol, ...]
    u: tuple[sp.Symbol, ...]
    u_dot: tuple[sp.Symbol, ...]
    inputs: tuple[sp.Symbol, ...]
    friction: tuple[sp.Symbol, ...]
    parameters: dict[str, Parameter]
    J: sp.Matrix          # constraint Jacobian, J q-dot = 0            (eqs. 2-3)
    gamma: sp.Matrix      # J q-ddot + gamma = 0                         (eqs. 4-5)
    D: sp.Matrix          # q-dot = D q-dot_M                            (eq. 13)
    M: sp.Matrix          # final form M u-dot + C u + F = Q             (eq. 17)
    C: sp.Matrix
    F: sp.Matrix
    Q: sp.Matrix
    timings: dict = field(default_factory=dict)
    # Named subexpressions of a chain's D (appell.symbolic.structure); empty for most robots.
    intermediates: Intermediates = NONE

    def rate(self, expr):
        """d/dt of a function of q (and the intermediates) along the motion q-dot = D u."""
        return rate(sp.sympify(expr), self.system.coords, self.D, self.u, self.intermediates)

    def intermediate_values(self, point: dict, digits: int = 30) -> dict:
        """The intermediates at a point that gives every coordinate and parameter."""
        return values(self.intermediates, point, digits)

    def expanded(self) -> "DynamicModel":
        """The same model with its intermediates written out (the canonical form)."""
        if not self.intermediates:
            return self
        x = lambda A: expand(A, self.intermediates)
        return replace(self, D=x(self.D), M=x(self.M), C=x(self.C), F=x(self.F), Q=x(self.Q),
                       timings=dict(self.timings), intermediates=NONE)

    # The Appell stage in all coordinates (eqs. 8-14), on demand.
    @cached_property
    def S(self) -> sp.Expr:
        """Appell function S = sum of S_i (eqs. 9-10, full 3D)."""
        return gibbs_function(self.system)

    @cached_property
    def _appell(self) -> tuple[sp.Matrix, sp.Matrix]:
        # kept with a cached model: the contact forces of every run need them
        return kept_matrices(self, "appell", lambda: appell_equations(self.S, self.system.coords))

    @property
    def M_q(self) -> sp.Matrix:
        """M_q = d^2 S / d q-ddot^2 (eq. 14)."""
        return self._appell[0]

    @property
    def h_q(self) -> sp.Matrix:
        """h_q = d S / d q-ddot at q-ddot = 0 (eq. 14)."""
        return self._appell[1]

    @cached_property
    def Pi_friction(self) -> sp.Matrix:
        """The friction part of Pi (eq. 11), unknowns T and T0 kept."""
        return kept_matrices(self, "pi_friction",
                             lambda: (friction_generalized_forces(self.system),))[0]

    @cached_property
    def Pi(self) -> sp.Matrix:
        """All generalized forces, M_q q-ddot + h_q = Pi (eq. 11)."""
        s = self.system
        return kept_matrices(self, "pi", lambda: (tidy(
            generalized_forces(s, INPUT) + generalized_forces(s, APPLIED)
            + self.Pi_friction),))[0]

    @property
    def h_M(self) -> sp.Matrix:
        return self.C * sp.Matrix(self.u)

    def lhs(self) -> sp.Matrix:
        """M u-dot + C u + F."""
        return self.M * sp.Matrix(self.u_dot) + self.C * sp.Matrix(self.u) + self.F

    def residual(self) -> sp.Matrix:
        """M u-dot + C u + F - Q, zero along every motion."""
        return self.lhs() - self.Q

    @property
    def symbols(self) -> dict[str, sp.Symbol]:
        """Every name in the model (coordinates, speeds, inputs, parameters)."""
        names = [*self.q, *self.qd, *self.u_dot, *self.inputs, *self.friction]
        out = {s.name: s for s in names}
        out.update({p.name: p.symbol for p in self.parameters.values()})
        return out


def derive(robot, structured: bool = True) -> DynamicModel:
    """Derive the dynamic model of a robot (a RobotSpec, a file/name, or a MechanicalSystem).

    A chain of bodies whose speeds follow one from the next (a tractor's
    trailers) keeps the middle of the chain as named intermediates
    (``model.intermediates``, see ``appell.symbolic.structure``), which keeps the
    derivation polynomial in the chain's length; ``structured=False`` writes
    everything out (the canonical form; exponential in the chain's length).

    >>> import appell
    >>> model = appell.derive(appell.load_robot("amigobot"))
    >>> model.M.shape
    (2, 2)

    A derivation whose expressions outgrow the bounds of :mod:`appell.symbolic.budget`
    (or memory) stops with one :class:`~appell.errors.RobotFileError` naming the robot
    file's key whose expression brings the constants that swell (a ModelError for a
    MechanicalSystem).
    """
    from ..robots import RobotSpec, build_system, load_robot  # robots depend on symbolic

    if isinstance(robot, str) or hasattr(robot, "__fspath__"):
        robot = load_robot(robot)
    system = build_system(robot) if isinstance(robot, RobotSpec) else robot
    # a robot file's model is kept between runs (appell.symbolic.model_cache); a system
    # built by hand has no canonical form to key it by
    entry = model_entry(robot, structured=structured) if isinstance(robot, RobotSpec) else None
    with stage(f"deriving {system.name}") as shown:
        fields = entry.load(lambda: _symbols(system)) if entry is not None else None
        if fields is not None:
            shown.outcome = "cached"
            model = DynamicModel(name=system.name, system=system,
                                 parameters={p.name: p for p in system.parameters}, **fields)
        else:
            model = _derive_within_budget(robot, system, structured)
            if entry is not None:
                entry.store(model)
    if entry is not None:
        entry.remember(model)
    return model


def _derive_within_budget(robot, system: MechanicalSystem, structured: bool) -> DynamicModel:
    from ..robots import RobotSpec
    try:
        with budget():
            return _derive(system, structured)
    except (DerivationTooLarge, MemoryError, RecursionError) as exc:
        if isinstance(robot, RobotSpec):
            from ..robots.build import swelling_error
            raise swelling_error(robot, exc) from None
        raise ModelError(f"{system.name}: the derivation outgrew its bounds: "
                         f"{what_swelled(exc)}") from None


def _symbols(system: MechanicalSystem) -> dict:
    """The model's symbol tuples, as the system names them."""
    coords = system.coords
    return {"q": coords.q, "qd": coords.qd,
            "u": tuple(coords.qd[coords.index(n)] for n in system.independent),
            "u_dot": tuple(coords.qdd[coords.index(n)] for n in system.independent),
            "inputs": system.inputs,
            "friction": tuple(T for c in system.contacts for T in c.forces)}


def _derive(system: MechanicalSystem, structured: bool) -> DynamicModel:
    """The stages of :func:`derive`, within the budget of appell.symbolic.budget."""
    timings = {}
    clock = time.perf_counter()

    def lap(stage):
        nonlocal clock
        now = time.perf_counter()
        timings[stage] = now - clock
        clock = now

    coords = system.coords
    # each stage in the polynomial ring where it applies (ring_route), else as expressions
    ring = jacobian_and_bias(system)
    if ring is not None:
        J, gamma = ring
    else:
        J = constraint_jacobian(system)
        gamma = constraint_bias(J, coords)
    D, inter = structured_speed_transform(J, system, structured)
    inter = with_rates(inter, coords, D)
    lap("constraints")
    names = _symbols(system)
    u = names["u"]
    ring = mass_and_coriolis(system, D, u, inter)
    if ring is not None:
        M, C = ring
    else:
        bodies = project_bodies(system, D, u, inter)
        M = mass_matrix_by_body(bodies)
        C = coriolis_by_body(bodies, u)
    lap("maggi")
    F = reduced_forces(system, APPLIED, D, u, inter, sign=-1)
    Q = reduced_forces(system, INPUT, D, u, inter)
    if F is None or Q is None:
        reduced = lambda role: tidy(on_constraints(
            reduced_generalized_forces(system, role, D), coords, D, u))
        F, Q = tidy(-reduced(APPLIED)), reduced(INPUT)
    lap("forces")
    _check_numerically(system, J, D, M, inter)
    return DynamicModel(
        name=system.name, system=system, **names,
        parameters={p.name: p for p in system.parameters}, J=J, gamma=gamma, D=D,
        M=M, C=C, F=F, Q=Q, timings=timings, intermediates=inter)


def _check_numerically(system: MechanicalSystem, J, D, M, inter=NONE, seed: int = 7) -> None:
    """Cheap guards at a random configuration; the symbolic proofs are in appell.verify.

    J D = 0 is also D^T Pi_T = 0, since each friction force's generalized force
    is its constraint row times the force.
    """
    rng = np.random.default_rng(seed)
    point = {q: float(rng.uniform(-np.pi, np.pi)) for q in system.coords.q}
    point.update(system.values)
    point.update(values(inter, point, 20))
    JD = np.array(sp.N((J * D).xreplace(point)).tolist(), dtype=float)
    if JD.size and np.max(np.abs(JD)) > 1e-9:
        raise ModelError(f"{system.name}: J D does not vanish; the friction forces would "
                         "do work along the allowed motions")
    Mn = np.array(sp.N(M.xreplace(point)).tolist(), dtype=float)
    if np.linalg.eigvalsh((Mn + Mn.T) / 2).min() <= 0:
        raise ModelError(f"{system.name}: the mass matrix is not positive definite")
