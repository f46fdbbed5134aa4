"""Simulation: x = (q, u), q-dot = D u, u-dot = M^-1 (Q - C u - F).

Torques may be constants, functions of time, a sampled table (CSV) or a
controller callback ``tau(t, q, u)``.  Adaptive integration with SciPy's
``solve_ivp`` or fixed-step RK4 for real-time use; a diverging or non-finite
state stops the run with a clear message.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
from scipy.integrate import solve_ivp

from ..errors import AppellError
from .integrators import rk4

Controller = Callable[[float, np.ndarray, np.ndarray], np.ndarray]
DIVERGED = 1e9


class SimulationError(AppellError):
    """The state became non-finite or diverged."""


class StallError(SimulationError):
    """The adaptive integrator stalled at time ``t`` (after ``evaluations`` right-hand sides)."""

    def __init__(self, t: float, evaluations: int, advice: str):
        self.t, self.evaluations = t, evaluations
        super().__init__(f"the integrator stalled at t = {t:.6g} s after {evaluations} "
                         "evaluations (a wheel speed crossing zero or held near rest makes "
                         f"the rolling resistance's sign(speed) chatter); {advice}")


@dataclass(frozen=True, eq=False)
class SimulationResult:
    t: np.ndarray          # (N,)
    q: np.ndarray          # (N, n) all coordinates
    u: np.ndarray          # (N, m) independent speeds
    tau: np.ndarray        # (N, k) drive inputs
    q_names: tuple[str, ...]
    u_names: tuple[str, ...]
    input_names: tuple[str, ...]
    udot: np.ndarray | None = None   # (N, m), when the motion was prescribed (inverse dynamics)

    @property
    def columns(self) -> list[str]:
        return ["t", *self.q_names, *self.u_names, *self.input_names]

    def table(self) -> np.ndarray:
        return np.column_stack([self.t, self.q, self.u, self.tau])

    def to_csv(self, path: str | Path) -> None:
        """Columns :attr:`columns` (SI units, radians); written atomically."""
        from ..files import write_csv
        write_csv(self.columns, self.table(), path)


def torque_input(torques, input_names) -> Controller:
    """Normalize a torque specification to a callback tau(t, q, u).

    ``torques``: a sequence of constants; a function of t; a function of
    (t, q, u) (a controller); or the path of a CSV table with a column ``t``
    and one column per input, interpolated linearly (held at the ends).
    """
    k = len(input_names)
    if isinstance(torques, (str, Path)):
        return _table(Path(torques), input_names)
    if callable(torques):
        import inspect
        try:
            arity = len(inspect.signature(torques).parameters)
        except (TypeError, ValueError):
            arity = 3
        if arity == 1:
            return lambda t, q, u: np.asarray(torques(t), dtype=float)
        return lambda t, q, u: np.asarray(torques(t, q, u), dtype=float)
    const = np.asarray(torques, dtype=float).reshape(-1)
    if const.shape != (k,):
        raise AppellError(f"torques: expected {k} values ({', '.join(input_names)}), "
                          f"got {const.size}")
    return lambda t, q, u: const


def _table(path: Path, names) -> Controller:
    from ..tables import check_increasing, read_table
    table = read_table(path, ["t", *names], "torque table")
    check_increasing(table, "t")
    t_tab = table.column("t")
    values = np.column_stack([table.column(c) for c in names])
    return lambda t, q, u: np.array([np.interp(t, t_tab, values[:, j])
                                     for j in range(values.shape[1])])


def simulate(compiled, q0, u0, torques, duration: float, *, method: str = "DOP853",
             dt: float = 0.01, rtol: float = 1e-10, atol: float = 1e-12,
             max_evaluations: int = 2_000_000) -> SimulationResult:
    """Simulate a compiled model from (q0, u0) for ``duration`` seconds.

    ``method``: a ``solve_ivp`` method ("DOP853", the default, "RK45", "Radau", ...) sampled
    every ``dt``, or "rk4" for fixed steps of ``dt``.  An adaptive run that
    needs more than ``max_evaluations`` right-hand sides stops with a
    SimulationError instead of stalling: rolling resistance N f sign(w) jumps where
    a wheel speed w crosses zero and chatters where a torque below N f holds it
    near rest.  ``compiled.with_parameters(sign_smoothing_speed=s)`` replaces
    sign(w) by tanh(w / s) (s = 1e-4 rad/s changes the AmigoBot run of 10 s at
    torques (0.05, 0.02) N m by 0.2 mm and lets DOP853 finish it in 0.1 s).
    """
    n, m = len(compiled.coordinate_names), len(compiled.speed_names)
    x0 = np.concatenate([np.asarray(q0, float).reshape(n), np.asarray(u0, float).reshape(m)])
    tau_of = torque_input(torques, compiled.input_names)
    data = compiled.create_data()

    def rhs(t, x):
        q, u = x[:n], x[n:]
        qdot, udot = compiled.forward_dynamics(q, u, tau_of(t, q, u), data)
        return np.concatenate([qdot, udot])

    def check(t, x):
        if not np.all(np.isfinite(x)) or np.max(np.abs(x)) > DIVERGED:
            worst = np.argmax(np.where(np.isfinite(x), np.abs(x), np.inf))
            name = (list(compiled.coordinate_names) + list(compiled.speed_names))[worst]
            raise SimulationError(f"the state diverged at t = {t:.6g} s ({name} = {x[worst]:.3g});"
                                  " check the torques, the time step and the parameters")

    check(0.0, x0)
    if method.lower() == "rk4":
        t, X = rk4(rhs, x0, duration, dt, check=check)
    else:
        steps = int(round(duration / dt))
        t_eval = np.linspace(0.0, steps * dt, steps + 1)

        evaluations = 0

        def guarded(t, x):
            nonlocal evaluations
            evaluations += 1
            if evaluations > max_evaluations:
                raise StallError(t, max_evaluations, "smooth it with compiled.with_parameters("
                                 "sign_smoothing_speed=1e-4) or use method='rk4'")
            check(t, x)
            return rhs(t, x)

        sol = solve_ivp(guarded, (0.0, t_eval[-1]), x0, method=method, t_eval=t_eval,
                        rtol=rtol, atol=atol)
        if not sol.success:
            raise SimulationError(f"the integrator stopped at t = {sol.t[-1]:.6g} s: "
                              f"{sol.message}")
        t, X = sol.t, sol.y.T
    tau = np.array([tau_of(ti, x[:n], x[n:]) for ti, x in zip(t, X)]).reshape(len(t), -1)
    return SimulationResult(t, X[:, :n], X[:, n:], tau, tuple(compiled.coordinate_names),
                            tuple(compiled.speed_names), tuple(compiled.input_names))
