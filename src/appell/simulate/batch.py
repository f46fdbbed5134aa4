"""Many robots at once: fixed-step RK4 over a batch, the loop in the generated C.

    >>> runs = simulate_batch(compiled, q0, u0, torques, duration=10.0, dt=1e-3,
    ...                       parameters=P)          # P: (count, n_parameters) or None
    >>> runs.q[:, -1]                                # every robot's final coordinates

Each robot is stepped as ``simulate(..., method="rk4")`` steps it alone: with the stick-slip
law, ``rk4_stick_slip_batch`` (to rounding: the C solves its systems by its own
elimination); with ``friction="sign"``, ``rk4_batch``, equal to the last bit.  The steps go
to :meth:`CompiledModel.rk4_batch` in chunks between recorded samples, and a
progress bar (tqdm) follows the chunks on long runs.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp

from ..errors import AppellError

PROGRESS_WORK = 2e7          # robot-steps above which the progress bar shows by default


@dataclass(frozen=True, eq=False)
class BatchResult:
    t: np.ndarray          # (S,) recorded times
    q: np.ndarray          # (count, S, n)
    u: np.ndarray          # (count, S, m)
    tau: np.ndarray        # (count, k) held torques
    failed: np.ndarray     # (count,) bool: stopped early (singular M or non-finite state)
    q_names: tuple[str, ...]
    u_names: tuple[str, ...]
    input_names: tuple[str, ...]
    switches: np.ndarray | None = None   # (count,) stick-slip switches per robot, if exact

    def final_table(self, extra=None) -> tuple[list[str], list[list]]:
        """(columns, rows): each robot's index, final state, torques, failed flag (0/1),
        then the columns of ``extra`` ({name: (count,) values}), for a CSV."""
        extra = extra or {}
        cols = ["robot", *self.q_names, *self.u_names, *self.input_names, "failed", *extra]
        values = np.column_stack([self.q[:, -1], self.u[:, -1], self.tau])
        rows = [[i, *v, int(f), *(float(e[i]) for e in extra.values())]
                for i, (v, f) in enumerate(zip(values.tolist(), self.failed))]
        return cols, rows


def _per_robot(x, count: int, size: int, what: str) -> np.ndarray:
    a = np.asarray(x, dtype=np.float64)
    if a.ndim == 1:
        a = np.broadcast_to(a, (count, a.shape[0]))
    if a.shape != (count, size):
        raise AppellError(f"{what}: expected {size} values or ({count}, {size}) rows, "
                          f"got shape {a.shape}")
    return a


def simulate_batch(compiled, q0, u0, torques, duration: float, dt: float = 1e-3, *,
                   parameters=None, samples: int = 101, progress: bool | None = None,
                   friction: str = "stick-slip") -> BatchResult:
    """RK4 of ``count`` robots for ``duration`` s in steps of ``dt``, torques held.

    ``q0`` (count, n), ``u0`` (count, m) and ``torques`` (count, k) (a single row
    is used for every robot; count is the largest number of rows given); ``parameters`` None or (count, n_parameters) (see
    ``compiled.parameter_names``); ``samples`` recorded times, evenly spread
    (they must fall on steps).  ``progress``: True, False, or None to show a bar
    when the run is long.  Rows that fail keep their last finite state and are
    flagged in ``failed``.  ``friction``: "stick-slip" (the default; rolling resistance
    by :meth:`CompiledModel.rk4_stick_slip_batch` where the model has it and its
    ``sign_smoothing_speed`` is 0) or "sign" (:meth:`CompiledModel.rk4_batch`: the plain
    sign, or its smoothing).
    """
    given = [np.asarray(a, dtype=np.float64) for a in (q0, u0, torques)
             + ((parameters,) if parameters is not None else ())]
    count = max(a.shape[0] if a.ndim == 2 else 1 for a in given)
    n, m, k = compiled.n, compiled.m, compiled.k
    x = np.ascontiguousarray(np.column_stack([_per_robot(q0, count, n, "q0"),
                                              _per_robot(u0, count, m, "u0")]))
    tau = np.ascontiguousarray(_per_robot(torques, count, k, "torques"))
    params = None
    if parameters is not None:
        params = np.ascontiguousarray(_per_robot(parameters, count, compiled.layout.n_parameters,
                                                 "parameters"))
    steps = int(round(duration / dt))
    if steps < 1 or not np.isclose(steps * dt, duration, rtol=0, atol=1e-9 * max(1, duration)):
        raise AppellError(f"the duration {duration} s is not a whole number of steps of {dt} s")
    samples = max(2, min(int(samples), steps + 1))
    marks = np.unique(np.round(np.linspace(0, steps, samples)).astype(int))
    Q = np.empty((count, len(marks), n))
    U = np.empty((count, len(marks), m))
    Q[:, 0], U[:, 0] = x[:, :n], x[:, n:]
    status = np.zeros(count, dtype=np.int32)
    exact = (compiled.layout.friction_terms > 0 and friction == "stick-slip"
             and compiled.parameters.get("sign_smoothing_speed", 0.0) == 0.0)
    modes = np.full((count, max(compiled.layout.friction_terms, 1)), 2, dtype=np.int32)
    switches = np.zeros(count, dtype=np.int64)
    show = progress if progress is not None else count * steps >= PROGRESS_WORK
    bar = _bar(count * steps, show)
    try:
        for i in range(1, len(marks)):
            chunk = int(marks[i] - marks[i - 1])
            if exact:
                compiled.rk4_stick_slip_batch(x, modes, tau, dt, chunk, params, status, switches)
            else:
                compiled.rk4_batch(x, tau, dt, chunk, params, status)
            Q[:, i], U[:, i] = x[:, :n], x[:, n:]
            bar.update(count * chunk)
    finally:
        bar.close()
    return BatchResult(marks * dt, Q, U, tau, status != 0, tuple(compiled.coordinate_names),
                       tuple(compiled.speed_names), tuple(compiled.input_names),
                       switches if exact else None)


def _bar(total: int, show: bool):
    from tqdm import tqdm
    return tqdm(total=total, unit=" robot-steps", unit_scale=True, desc="simulating",
                leave=False, disable=not show)


def kinematic_parameters(model) -> set:
    """The symbols of the robot's geometry: in the constraints (J, D), the contact points
    and directions, the supports and the hitches (wheel radii, track, castor offsets)."""
    system, symbols = model.system, set(model.J.free_symbols) | set(model.D.free_symbols)
    for c in system.contacts:
        symbols |= c.point.free_symbols.union(*(d.free_symbols for d in c.directions))
    for s in (*system.supports, *system.hitches):
        symbols |= s.point.free_symbols
    return symbols


def inertial_parameters(model) -> tuple[str, ...]:
    """Names of the inertial parameters: the bodies' masses, inertias and centre-of-mass
    offsets (m1, Iz3, l2, h3, ...), without any that is also kinematic
    (:func:`kinematic_parameters`: a wheel radius in ``mw*r**2/2`` stays) and without
    those at 0 (a factor does not move them).  What ``--vary`` and ``--mismatch`` draw."""
    from ..symbolic.kinematics import position
    symbols = set()
    for body in model.system.bodies:
        symbols |= sp.sympify(body.mass, strict=True).free_symbols | body.inertia.free_symbols
        symbols |= position(body.chain).free_symbols
    symbols -= kinematic_parameters(model)
    loads = {s.normal_load for s in model.system.supports}
    return tuple(p.name for p in model.parameters.values() if p.symbol in symbols
                 and p.symbol not in loads and p.value != 0)


def chosen_parameters(model, text, option: str = "--draw") -> tuple[str, ...]:
    """The parameters a draw perturbs: ``text`` (names, comma-separated as ``--draw``
    gives them, or a sequence of names) or, for None, the inertial ones.  A normal load cannot be chosen (it
    follows the draw through the statics), nor a name the model does not have."""
    if text is None:
        return inertial_parameters(model)
    loads = {s.normal_load.name for s in model.system.supports}
    return _named(text, model.name, list(model.parameters), loads, option)


def check_draw(spec, text, option: str = "--draw") -> None:
    """The refusals of :func:`chosen_parameters` for the names ``text`` gives, from the
    robot file (a RobotSpec) before it is derived: its parameters and its normal loads
    are the model's."""
    if text is None:
        return
    loads = {w.normal_load for w in spec.all_wheels} | {c.normal_load
                                                        for c in spec.passive_castors}
    _named(text, spec.name, [*spec.parameters, *sorted(loads - set(spec.parameters))],
           loads, option)


def _named(text, robot: str, parameters: list, loads: set, option: str) -> tuple[str, ...]:
    """The names of ``text`` among ``parameters`` (the normal ``loads`` refused), in the
    same words for a model and for its robot file."""
    items = text.split(",") if isinstance(text, str) else text
    names = tuple(dict.fromkeys(n.strip() for n in items if n.strip()))
    unknown = [n for n in names if n not in parameters]
    if unknown or not names:
        raise AppellError(f"{option}: {', '.join(n[:40] for n in unknown) or '(none)'} is not a "
                          f"parameter of {robot} (its parameters: "
                          f"{', '.join(n for n in parameters if n not in loads)})")
    fixed = [n for n in names if n in loads]
    if fixed:
        raise AppellError(f"{option}: {', '.join(fixed)} is a normal load, which follows the "
                          "drawn parameters through the statics")
    return names


#: Rounds of redrawing the rows whose bodies came out unphysical, before giving up.
REDRAW_ROUNDS = 100


def draw_parameters(compiled, names, spread: float, count: int, seed: int = 0,
                    model=None) -> np.ndarray:
    """(count, n_parameters) rows: each named parameter scaled by a factor drawn uniformly
    in [1 - spread, 1 + spread] (seeded, reproducible); the others at their values.

    With the DynamicModel ``model``, every row is a physical robot: a row in which a
    body's inertia tensor breaks a triangle inequality that it obeys at the nominal
    values (for a wheel: spin inertia <= 2 x diametral inertia) is drawn again, from the
    same random stream, until it does (:func:`unphysical_rows`); and the normal loads
    (parameters of their own) follow the drawn masses through the robot's statics.
    Without ``model`` the rows are not checked and the loads stay nominal.
    """
    if not 0 <= spread < 1:
        raise AppellError(f"the spread must be in [0, 1), got {spread:g}")
    unknown = sorted(set(names) - set(compiled.parameter_names))
    if unknown:
        raise AppellError(f"{compiled.name}: no parameter {', '.join(unknown)}")
    rng = np.random.default_rng(seed)
    columns = [compiled.parameter_names.index(name) for name in names]
    nominal = compiled.parameter_vector
    rows = np.tile(nominal, (count, 1))
    redraw = np.arange(count)
    for _ in range(REDRAW_ROUNDS):
        for j in columns:
            rows[redraw, j] = nominal[j] * rng.uniform(1 - spread, 1 + spread, len(redraw))
        if model is None or not names:
            break
        redraw = redraw[unphysical_rows(model, compiled, rows[redraw])]
        if not redraw.size:
            break
    else:
        raise AppellError(f"{compiled.name}: {len(redraw)} draw(s) within +-{spread:g} break "
                          f"an inertia tensor's triangle inequality {REDRAW_ROUNDS} times in a "
                          "row; lower the spread")
    if model is not None and names:
        from ..contact import static_normal_loads
        index = {n: i for i, n in enumerate(compiled.parameter_names)}
        for row in rows:
            loads = static_normal_loads(model, {n: row[i] for n, i in index.items()
                                                if n in model.parameters})
            for name, value in loads.items():
                row[index[name]] = value
    return rows


def unphysical_rows(model, compiled, rows) -> np.ndarray:
    """Indices of the parameter ``rows`` in which some body's central inertia tensor, with
    principal moments a <= b <= c, has a + b < c where its nominal tensor has a + b >= c
    (a planar body given only its yaw inertia is not held to it)."""
    tensors = _inertia_function(model, tuple(compiled.parameter_names))
    nominal = _triangle_slack(tensors(compiled.parameter_vector))
    binding = nominal >= -1e-12 * np.abs(nominal).max(initial=1.0)
    slack = np.array([_triangle_slack(tensors(row)) for row in rows]).reshape(len(rows), -1)
    return np.flatnonzero(np.any(binding & (slack < 0), axis=1))


def _triangle_slack(tensors) -> np.ndarray:
    """a + b - c of each body's principal moments a <= b <= c."""
    out = []
    for tensor in tensors:
        a, b, c = np.linalg.eigvalsh(np.asarray(tensor, dtype=float))
        out.append(a + b - c)
    return np.array(out)


def _inertia_function(model, names):
    """f(parameter vector) -> the bodies' central inertia tensors (3 x 3 arrays)."""
    key = (id(model), names)
    if key not in _INERTIA_FUNCTIONS:
        symbols = [model.parameters[n].symbol if n in model.parameters else sp.Dummy(n)
                   for n in names]
        tensors = [sp.Matrix(body.inertia) for body in model.system.bodies]
        f = sp.lambdify(symbols, tensors, modules="numpy")
        _INERTIA_FUNCTIONS[key] = (model, lambda p: f(*p))
    return _INERTIA_FUNCTIONS[key][1]


_INERTIA_FUNCTIONS: dict = {}
