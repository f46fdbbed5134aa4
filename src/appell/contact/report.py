"""Contact forces along a motion, the friction-cone check, and the slip report in words.

    >>> forces = contact_forces(model, compiled, run)          # run: a SimulationResult
    >>> print(slip_report(forces))

Per wheel: longitudinal force T (along its rolling direction), lateral force
T0 (along its axle), normal load N, and the friction use |T| / (mu N) with
|T| = sqrt(T^2 + T0^2).  Where it exceeds 1 the no-slip assumption of the model
breaks: the real wheel would slide there.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..errors import AppellError
from ..files import write_csv
from ..formatting import number
from .friction import FrictionEquations, determined, indeterminate_combinations
from .loads import NormalLoads


@dataclass(frozen=True, eq=False)
class ContactForces:
    t: np.ndarray                  # (N,)
    wheels: tuple[str, ...]        # wheels with rolling contacts
    longitudinal: np.ndarray       # (N, wheels) T, N
    lateral: np.ndarray            # (N, wheels) T0, N
    supports: tuple[str, ...]      # every support (wheels and passive castors)
    normal: np.ndarray             # (N, supports), N
    mu: np.ndarray                 # (wheels,) NaN where not given
    load_transfer: bool
    indeterminate: tuple[str, ...]   # undetermined combinations of friction forces
    determined: tuple[bool, ...]     # per friction force (T, T0 of each wheel, in order)
    friction_names: tuple[str, ...]
    residual: float                  # max relative residual of A lambda = b

    @property
    def wheel_normal(self) -> np.ndarray:
        """(N, wheels) normal loads of the wheels alone."""
        return self.normal[:, [self.supports.index(w) for w in self.wheels]]

    @property
    def friction_use(self) -> np.ndarray:
        """(N, wheels) |T| / (mu N): :func:`friction_use`."""
        return friction_use(self.longitudinal, self.lateral, self.wheel_normal, self.mu)

    def to_csv(self, path) -> None:
        cols = ["t"] + [f"{k}_{w}" for w in self.wheels for k in ("T", "T0")]
        cols += [f"N_{s}" for s in self.supports] + [f"use_{w}" for w in self.wheels]
        use = self.friction_use
        table = [self.t]
        for j in range(len(self.wheels)):
            table += [self.longitudinal[:, j], self.lateral[:, j]]
        table += list(self.normal.T) + list(use.T)
        write_csv(cols, np.column_stack(table), path)


@dataclass(frozen=True)
class SlipEvent:
    wheel: str
    start: float          # s
    end: float            # s
    peak: float           # largest |T| / (mu N) in the interval
    at: float             # when


def contact_forces(model, compiled, motion, load_transfer: bool = True) -> ContactForces:
    """Recover friction forces and normal loads along ``motion`` (t, q, u, tau).

    ``motion`` is a :class:`~appell.simulate.SimulationResult` (from ``simulate``
    or the inverse dynamics).  ``load_transfer=False`` uses the model's static
    normal loads; True computes them from Newton-Euler along the motion (the
    model's rolling resistance uses the static loads either way).
    """
    system = model.system
    values = np.array([compiled.parameters[name] for name in model.parameters])
    sign_speed = compiled.parameters.get("sign_smoothing_speed", 0.0)
    t, q, u, tau = motion.t, motion.q, motion.u, motion.tau
    count = len(t)
    qd = np.empty_like(q)
    qdd = np.empty_like(q)
    known = motion.udot                        # prescribed, or from the stick-slip law
    for i in range(count):
        if known is None:
            qd[i], udot = compiled.forward_dynamics(q[i], u[i], tau[i])
        else:
            qd[i], udot = compiled.qdot(q[i], u[i]), known[i]
        qdd[i] = compiled.qddot(q[i], u[i], udot)
    eqs, loads = contact_functions(model)
    normal = (loads(q, qd, qdd, values) if load_transfer
              else np.tile(loads.static(values), (count, 1)))
    wheels = tuple(c.name for c in system.contacts)
    support_of = {s.contact: i for i, s in enumerate(system.supports) if s.contact}
    per_force = [support_of[c.name] for c in system.contacts for _ in c.forces]
    weights = np.maximum(np.abs(normal[:, per_force]), 1e-9)
    lam, residual = eqs.solve(q, qd, qdd, tau.reshape(count, -1), weights, values, sign_speed,
                              motion.friction_signs)
    A0 = eqs.matrix(q[:1], values)[0]
    by_symbol = dict(zip((p.symbol for p in model.parameters.values()), values))
    mu = np.array([_value(s.friction_coefficient, by_symbol)
                   for s in system.supports if s.contact])
    # a Swedish wheel has one force, along its roller axis: reported as T, with T0 = 0
    first = np.cumsum([0] + [len(c.forces) for c in system.contacts])[:-1]
    odd = [c.name for c in system.contacts if len(c.forces) not in (1, 2)]
    if odd:
        raise AppellError(f"{model.name}: contact {odd[0]} has neither one nor two friction "
                          "forces")
    longitudinal = lam[:, first]
    lateral = np.column_stack([lam[:, i + 1] if len(c.forces) == 2 else np.zeros(count)
                               for i, c in zip(first, system.contacts)])
    return ContactForces(
        t=np.asarray(t), wheels=wheels, longitudinal=longitudinal, lateral=lateral,
        supports=loads.names, normal=normal, mu=mu, load_transfer=load_transfer,
        indeterminate=tuple(indeterminate_combinations(A0, eqs.names)),
        determined=tuple(bool(d) for d in determined(A0)), friction_names=eqs.names,
        residual=float(residual.max(initial=0.0)))


def friction_use(longitudinal, lateral, normal, mu) -> np.ndarray:
    """|T| / (mu N) of each wheel, T = (longitudinal, lateral): the share of its friction
    cone a wheel uses; NaN where mu is not given, inf where N <= 0."""
    mag = np.hypot(longitudinal, lateral)
    with np.errstate(divide="ignore", invalid="ignore"):
        use = mag / (mu * normal)
    return np.where(normal > 0, use, np.inf)


@lru_cache(maxsize=16)
def contact_functions(model) -> tuple[FrictionEquations, NormalLoads]:
    """The model's friction equations and normal loads, made once per model."""
    symbols = [p.symbol for p in model.parameters.values()]
    return FrictionEquations(model), NormalLoads(model.system, symbols)


def static_normal_loads(model, values) -> dict[str, float]:
    """The normal loads at rest (castors straight back) for other parameter ``values``
    ({name: value}, the rest at the model's): what the robot file's statics would give."""
    _, loads = contact_functions(model)
    vector = np.array([values.get(n, p.value) for n, p in model.parameters.items()])
    zero = np.zeros((1, len(model.q)))
    N = loads(zero, zero, zero, vector)[0]
    return {s.normal_load.name: float(v) for s, v in zip(model.system.supports, N)}


def _value(expr, values) -> float:
    if expr is None:
        return float("nan")
    return float(expr.xreplace(values)) if hasattr(expr, "xreplace") else float(expr)


def slip_events(forces: ContactForces) -> list[SlipEvent]:
    """Intervals where a wheel's friction use |T| / (mu N) exceeds 1 (or its load vanishes)."""
    use, t, events = forces.friction_use, forces.t, []
    for j, wheel in enumerate(forces.wheels):
        bad = np.nan_to_num(use[:, j], nan=0.0) > 1.0
        edges = np.flatnonzero(np.diff(np.r_[False, bad, False].astype(int)))
        for a, b in zip(edges[::2], edges[1::2]):
            k = a + int(np.argmax(use[a:b, j]))
            events.append(SlipEvent(wheel, float(t[a]), float(t[b - 1]), float(use[k, j]),
                                    float(t[k])))
    return sorted(events, key=lambda e: e.start)


def slip_report(forces: ContactForces) -> str:
    """The friction check in words: where and when the no-slip assumption breaks."""
    lines = []
    how = ("with load transfer (Newton-Euler along the motion)" if forces.load_transfer
           else "static normal loads")
    lines.append(f"Contact forces at {len(forces.t)} samples, {how}; the full Appell "
                 f"equations close to a relative residual of {forces.residual:.1e}.")
    for combo in forces.indeterminate:
        lines.append(f"Statically indeterminate: {combo} (the split of these forces is not "
                     "fixed by the rigid model; shown in proportion to the normal loads).")
    normal = forces.normal
    for s, name in enumerate(forces.supports):
        lo, hi = normal[:, s].min(), normal[:, s].max()
        lines.append(f"  normal load on {name}: {lo:.3f} to {hi:.3f} N")
        if lo <= 0:
            k = int(np.argmin(normal[:, s]))
            lines.append(f"  {name} lifts off (normal load {lo:.3f} N at t = {forces.t[k]:.3f} s)")
    if np.all(np.isnan(forces.mu)):
        lines.append("No friction coefficient in the robot file: the slip check is skipped "
                     "(add friction_coefficient to the wheels).")
        return "\n".join(lines) + "\n"
    use = forces.friction_use
    force = lambda x: number(x, np.nanmax(normal), 4)      # noise beside the loads: 0
    for j, wheel in enumerate(forces.wheels):
        if np.isnan(forces.mu[j]):
            lines.append(f"  {wheel}: no friction coefficient, not checked")
            continue
        k = int(np.nanargmax(use[:, j]))
        lines.append(f"  {wheel}: mu = {forces.mu[j]:g}, largest |T|/(mu N) = {use[k, j]:.3f} "
                     f"at t = {forces.t[k]:.3f} s (T = {force(forces.longitudinal[k, j])} N, "
                     f"T0 = {force(forces.lateral[k, j])} N)")
    events = slip_events(forces)
    if not events:
        lines.append("No slip: every wheel stays inside its friction cone; the model's "
                     "rolling-without-slipping assumption holds along this motion.")
    else:
        lines.append(f"SLIP: the no-slip assumption breaks in {len(events)} interval(s); "
                     "the real robot would slide there and the model is not valid:")
        for e in events:
            lines.append(f"  {e.wheel}: t = {e.start:.3f} to {e.end:.3f} s, |T|/(mu N) up to "
                         f"{e.peak:.3f} at t = {e.at:.3f} s")
    return "\n".join(lines) + "\n"
