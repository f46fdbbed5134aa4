"""The energy balance of a motion, checked as a power balance.

Along any motion of M u-dot + C u + F = Q (C with M-dot - 2C skew-symmetric),
u . Q = d/dt (1/2 u^T M u) + u . F: the drive power goes into kinetic energy and the
power of the applied loads.  Those split into the conservative ones, whose power is
dV/dt (gravity: :func:`appell.symbolic.forces.potential_energy`), and the rest (rolling
resistance), whose power u . F - dV/dt is what is dissipated.  Each term is integrated
from its own power; the residual of work = kinetic + potential + dissipated is the
integration's error, not a bookkeeping entry.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp
from scipy.integrate import simpson

from .formatting import number


@dataclass(frozen=True)
class EnergyBalance:
    """Joules over a motion: drive work = kinetic + potential + dissipated (+ residual)."""
    work: float
    kinetic: float              # change of 1/2 u^T M u
    potential: float            # change of V (gravity); 0 on level ground
    dissipated: float           # the integral of the non-conservative loads' power
    conservative: tuple[str, ...]   # the loads V is the potential of (with a slope in them)

    @property
    def residual(self) -> float:
        return self.work - self.kinetic - self.potential - self.dissipated

    @property
    def scale(self) -> float:
        return max(abs(self.work), abs(self.kinetic), abs(self.potential), abs(self.dissipated))


def _potential(model, compiled):
    """V(q) and its gradient as NumPy functions, or None where V does not change."""
    from .symbolic.forces import potential_energy
    V, names = potential_energy(model.system)
    values = compiled.parameters
    V = V.xreplace({s: values[s.name] for s in V.free_symbols if s.name in values})
    by_name = {s.name: s for s in model.q}
    q = [by_name[n] for n in compiled.coordinate_names]
    grad = [sp.diff(V, s) for s in q]
    if all(g == 0 for g in grad):
        return None, ()
    value = sp.lambdify([q], V, "numpy")
    gradient = sp.lambdify([q], grad, "numpy")
    return (value, gradient), names


def energy_balance(model, compiled, motion) -> EnergyBalance:
    """The balance of a sampled motion (``motion.t``, ``q``, ``u``, ``tau``)."""
    t, Q, U = motion.t, motion.q, motion.u
    integral = (lambda p: simpson(p, x=t)) if len(t) > 2 else (lambda p: 0.0)
    kinetic = [0.5 * u @ compiled.mass_matrix(q) @ u for q, u in zip(Q[[0, -1]], U[[0, -1]])]
    drive = [compiled.inputs(q, tau) @ u for q, u, tau in zip(Q, U, motion.tau)]
    loads = []                       # u . F: the dry-friction terms' sign() at its speeds
    for q, u in zip(Q, U):
        f = compiled.friction(q, u)
        loads.append(f.w0 + u @ (f.G @ np.sign(f.s)))
    V, names = _potential(model, compiled)
    if V is None:
        potential, rate = 0.0, np.zeros(len(t))
    else:
        value, gradient = V
        potential = float(value(Q[-1]) - value(Q[0]))
        rate = np.array([np.dot(gradient(q), compiled.qdot(q, u)) for q, u in zip(Q, U)])
    return EnergyBalance(float(integral(drive)), float(kinetic[1] - kinetic[0]), potential,
                         float(integral(np.array(loads) - rate)), names)


def energy_lines(model, compiled, motion) -> list[str]:
    """The report's line: drive work = kinetic + potential (gravity) + dissipated."""
    e = energy_balance(model, compiled, motion)
    n = lambda x: number(x, e.scale)
    gravity = (f" + potential energy change {n(e.potential)} J (gravity)"
               if e.conservative and e.potential != 0 else "")
    lines = [f"energy: drive work {n(e.work)} J = kinetic energy change {n(e.kinetic)} J"
             f"{gravity} + dissipated {n(e.dissipated)} J (rolling resistance)"]
    if abs(e.residual) > 1e-3 * max(e.scale, 1e-12):
        lines.append(f"  the balance closes to {e.residual:.3g} J (the samples are too coarse "
                     "for the motion's power: a smaller --dt integrates it better)")
    return lines
