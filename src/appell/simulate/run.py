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
from .errors import DIVERGED, SimulationError, StallError
from .integrators import rk4

Controller = Callable[[float, np.ndarray, np.ndarray], np.ndarray]
#: How the dry-friction terms sign(w) of F are handled (see simulate).
FRICTION = ("stick-slip", "smooth", "sign")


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
    current: np.ndarray | None = None   # (N, k) armature currents, A (driven through motors)
    voltage: np.ndarray | None = None   # (N, k) terminal voltages, V
    energy: dict | None = None          # name -> (N,) energy integrated from 0, J (drive.ENERGIES)
    friction_modes: np.ndarray | None = None   # (N, nc) stick-slip modes: +1, -1 sliding, 0 stuck
    friction_signs: np.ndarray | None = None   # (N, nc) sign(s_j), sigma_j where stuck
    friction_slips: tuple[str, ...] = ()       # the dry-friction terms' slip speeds
    stick_intervals: tuple = ()                # (term, mode, t_start, t_end) of each mode held

    @property
    def columns(self) -> list[str]:
        electric = ([f"i_{n}" for n in self.input_names] + [f"V_{n}" for n in self.input_names]
                    if self.current is not None else [])
        return ["t", *self.q_names, *self.u_names, *self.input_names, *electric]

    def table(self) -> np.ndarray:
        electric = [self.current, self.voltage] if self.current is not None else []
        return np.column_stack([self.t, self.q, self.u, self.tau, *electric])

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
    if isinstance(torques, CommandTable):      # read already (command_table)
        return torques
    if isinstance(torques, (str, Path)):
        return command_table(Path(torques), input_names)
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


class CommandTable:
    """A table of commands (torques, voltages or currents) sampled at times ``t``,
    interpolated linearly and held at the ends: ``table(t, q, u)``.

    One lookup costs a binary search and one row's arithmetic, whatever the length of
    the table (np.interp per column would copy each strided column at every call).
    ``lookups`` counts the calls.
    """

    def __init__(self, t, values):
        self.t = np.ascontiguousarray(t, dtype=float)
        self.values = np.ascontiguousarray(values, dtype=float).reshape(len(self.t), -1)
        self.lookups = 0

    def __call__(self, t, q=None, u=None) -> np.ndarray:
        self.lookups += 1
        tt = self.t
        i = int(np.searchsorted(tt, t, side="right"))
        if i == 0:
            return self.values[0].copy()
        if i == len(tt):
            return self.values[-1].copy()
        w = (t - tt[i - 1]) / (tt[i] - tt[i - 1])
        return self.values[i - 1] + w * (self.values[i] - self.values[i - 1])


def command_table(path: Path, names) -> CommandTable:
    """The CSV table at ``path`` (a column ``t``, increasing, and one per name) as a
    CommandTable: what :func:`torque_input` makes of a path, read once and early."""
    from ..tables import check_increasing, read_table
    table = read_table(path, ["t", *names], "torque table")
    check_increasing(table, "t")
    return CommandTable(table.column("t"), np.column_stack([table.column(c) for c in names]))


def simulate(compiled, q0, u0, torques, duration: float, *, method: str = "DOP853",
             dt: float = 0.01, rtol: float = 1e-10, atol: float = 1e-12,
             max_evaluations: int = 2_000_000, drive: str = "torque", motors=(),
             current0=None, friction: str | None = None,
             progress: Callable[[float], None] | None = None) -> SimulationResult:
    """Simulate a compiled model from (q0, u0) for ``duration`` seconds.

    ``torques`` are the commands: wheel torques (``drive="torque"``, the model's inputs),
    or, through the robot's ``motors`` (:func:`appell.actuators.motors_of`), armature
    currents (``drive="current"``) or terminal voltages (``drive="voltage"``; a motor
    with inductance then has its current, from ``current0`` (default 0), as a state).
    With motors the result has the currents, voltages and the energies of the power
    balance (:mod:`appell.simulate.drive`).

    ``friction``: how the dry-friction terms N f sign(w) of F are handled.
    ``"stick-slip"`` (the default where the model has them and its
    ``sign_smoothing_speed`` is 0): exactly, by events (:mod:`appell.simulate.stick_slip`):
    a wheel below break-away stays at rest with its speed exactly 0.0.  ``"smooth"``:
    tanh(w / s) with the model's ``sign_smoothing_speed`` s > 0.  ``"sign"``: the plain
    sign, no events (an adaptive integrator chatters where a wheel stops).

    ``progress``, when given, is told the time t of every evaluation (a progress bar).

    ``method``: a ``solve_ivp`` method ("DOP853", the default, "RK45", "Radau", ...) sampled
    every ``dt``, or "rk4" for fixed steps of ``dt``.  An adaptive run that
    needs more than ``max_evaluations`` right-hand sides stops with a
    SimulationError instead of stalling: rolling resistance N f sign(w) jumps where
    a wheel speed w crosses zero and chatters where a torque below N f holds it
    near rest.  ``compiled.with_parameters(sign_smoothing_speed=s)`` replaces
    sign(w) by tanh(w / s) (s = 1e-4 rad/s changes the AmigoBot run of 10 s at
    torques (0.05, 0.02) N m by 0.2 mm and lets DOP853 finish it in 0.1 s).
    """
    from .drive import motor_drive
    n, m = len(compiled.coordinate_names), len(compiled.speed_names)
    x0 = np.concatenate([np.asarray(q0, float).reshape(n), np.asarray(u0, float).reshape(m)])
    tau_of = torque_input(torques, compiled.input_names)
    data = compiled.create_data()
    motor = motor_drive(compiled, drive, motors)
    if motor is not None:
        i0 = np.zeros(len(motor.motors)) if current0 is None else \
            np.asarray(current0, float).reshape(len(motor.motors))
        x0 = np.concatenate([x0, i0[motor.stateful], np.zeros(motor.states
                                                              - motor.stateful.sum())])

    friction = _friction_mode(compiled, friction)

    @_last_evaluation
    def electrical(t, x):
        q, u = x[:n], x[n:n + m]
        return motor.derivatives(tau_of(t, q, u), compiled.qdot(q, u), x[n + m:])

    def rhs(t, x):
        q, u = x[:n], x[n:n + m]
        if motor is None:
            qdot, udot = compiled.forward_dynamics(q, u, tau_of(t, q, u), data)
            return np.concatenate([qdot, udot])
        tau, _, _, extra = electrical(t, x)
        qdot, udot = compiled.forward_dynamics(q, u, tau, data)
        return np.concatenate([qdot, udot, extra])

    def check(t, x):
        if progress is not None:
            progress(t)
        if not np.all(np.isfinite(x)) or np.max(np.abs(x)) > DIVERGED:
            worst = np.argmax(np.where(np.isfinite(x), np.abs(x), np.inf))
            name = (list(compiled.coordinate_names) + list(compiled.speed_names)
                    + [f"state {j}" for j in range(len(x))])[worst]
            raise SimulationError(f"the state diverged at t = {t:.6g} s ({name} = {x[worst]:.3g});"
                                  " check the torques, the time step and the parameters")

    check(0.0, x0)
    if friction == "stick-slip":
        return _simulate_stick_slip(compiled, x0, tau_of, motor, electrical, duration,
                                    method, dt, rtol, atol, check)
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
    return _result(compiled, t, X, tau_of, motor, electrical)


def _last_evaluation(f):
    """f(t, x), computed once for the same (t, x) in a row: the stick-slip machine asks for
    the torques and then for the extra states of one evaluation, and both come from one
    command lookup and one pass through the motor law."""
    last: list = [None, None, None]

    def remembered(t, x):
        key = np.asarray(x, dtype=float).tobytes()
        if last[0] != t or last[1] != key:
            last[:] = t, key, f(t, x)
        return last[2]
    return remembered


def _friction_mode(compiled, friction):
    smoothing = compiled.parameters.get("sign_smoothing_speed", 0.0)
    has_terms = compiled.layout.friction_terms > 0
    if friction is None:
        return "stick-slip" if has_terms and smoothing == 0 else "sign"
    if friction not in FRICTION:
        raise AppellError(f"friction must be one of {', '.join(FRICTION)}, got {friction!r}")
    if friction == "stick-slip" and smoothing > 0:
        raise AppellError("friction='stick-slip' is exact: the model's sign_smoothing_speed "
                          f"must be 0 (it is {smoothing:g}; friction='smooth' uses it)")
    if friction == "smooth" and has_terms and smoothing <= 0:
        raise AppellError("friction='smooth' needs the model's sign_smoothing_speed > 0 "
                          "(compiled.with_parameters(sign_smoothing_speed=1e-4))")
    return friction if has_terms else "sign"


def _simulate_stick_slip(compiled, x0, tau_of, motor, electrical, duration, method, dt,
                         rtol, atol, check):
    from .stick_slip import ModeMachine, integrate_adaptive, integrate_rk4
    n, m = compiled.n, compiled.m
    if motor is None:
        inputs = lambda t, x: tau_of(t, x[:n], x[n:n + m])
        extra = None
    else:
        inputs = lambda t, x: electrical(t, x)[0]
        extra = lambda t, x, qdot, tau: electrical(t, x)[3]
    machine = ModeMachine(compiled, inputs, extra)
    if method.lower() == "rk4":
        t, X, modes = integrate_rk4(machine, x0, duration, dt, check=check)
    else:
        steps = int(round(duration / dt))
        t_eval = np.linspace(0.0, steps * dt, steps + 1)
        t, X, modes = integrate_adaptive(machine, x0, t_eval, method=method, rtol=rtol,
                                         atol=atol, check=check)
    result = _result(compiled, t, X, tau_of, motor, electrical)
    udot, signs = machine.along(t, X, modes)
    from dataclasses import replace
    return replace(result, udot=udot, friction_modes=modes, friction_signs=signs,
                   friction_slips=compiled.layout.friction_slips,
                   stick_intervals=tuple(machine.intervals))


def _result(compiled, t, X, tau_of, motor, electrical) -> SimulationResult:
    n, m = compiled.n, compiled.m
    names = (tuple(compiled.coordinate_names), tuple(compiled.speed_names),
             tuple(compiled.input_names))
    if motor is None:
        tau = np.array([tau_of(ti, x[:n], x[n:]) for ti, x in zip(t, X)]).reshape(len(t), -1)
        return SimulationResult(t, X[:, :n], X[:, n:], tau, *names)
    from .drive import ENERGIES
    samples = [electrical(ti, x) for ti, x in zip(t, X)]
    tau, cur, volt = (np.array([s[j] for s in samples]) for j in range(3))
    energy = dict(zip(ENERGIES, X[:, n + m + int(motor.stateful.sum()):].T))
    if motor.drive == "current":        # the voltage's L di/dt is not known
        energy["electrical"] = np.full(len(t), np.nan)
    return SimulationResult(t, X[:, :n], X[:, n:n + m], tau, *names, current=cur,
                            voltage=volt, energy=energy)
