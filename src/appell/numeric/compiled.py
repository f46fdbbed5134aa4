"""Compiled models: the generated C loaded with cffi (or the generated Python), on NumPy arrays.

    >>> robot = compile_model(appell.derive("amigobot"))   # backend "auto": C when it can
    >>> data = robot.create_data()
    >>> qdot, udot = robot.forward_dynamics(q, u, tau, data)   # written into data

Pinocchio's split: a :class:`CompiledModel` is constant (names, parameter
vector, the loaded functions) and may be shared; a :class:`Data` holds
preallocated output buffers (NumPy arrays, and for C the cffi pointers to
them), so that repeated calls with the same ``data`` allocate no output
arrays.  Results returned with a ``data`` are its buffers, overwritten by the
next call; without one, fresh arrays are returned.

The C library is built once per distinct C source and cached
(:mod:`appell.numeric.cache`: a private directory, ``cache_dir``, else
``$APPELL_CACHE_DIR``, else ``~/.cache/appell``; every entry checked against the
checksums written with it before it is loaded); later calls (and later processes) load
the cached file without running the compiler.  It is loaded with cffi in ABI mode
(``ffi.dlopen``): no Python headers needed.  With no working compiler (or a cache it
refuses), ``backend="auto"`` warns once (:class:`CompilerWarning`) and uses the generated
Python; ``backend="c"`` raises :class:`~appell.AppellError`.
"""
from __future__ import annotations

import warnings
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..errors import AppellError
from . import codegen
from .backends import float_vector, load_c, load_python
from .cache import CacheWarning, NoCompiler, cache_directory

__all__ = ["CacheWarning", "CompiledModel", "CompilerWarning", "Data", "cache_directory",
           "compile_model"]

BACKENDS = ("auto", "c", "numpy")
_warned: set[str] = set()       # fallback warnings already given


class CompilerWarning(RuntimeWarning):
    """No usable C compiler: the (much slower) generated Python is used instead."""


def _warn_once(message: str) -> None:
    if message not in _warned:
        _warned.add(message)
        warnings.warn(f"appell.numeric: {message}; falling back to the NumPy backend "
                      "(generated Python, much slower than C)", CompilerWarning, stacklevel=3)


# ----------------------------------------------------------------------------
# Data and CompiledModel


class Data:
    """Preallocated output buffers for one :class:`CompiledModel` layout.

    ``qdot`` (n), ``udot`` (m), ``M`` (m x m), ``h`` (m), ``Q`` (m),
    ``Q_needed`` (m, generalized inverse dynamics), ``tau`` (k), ``B`` (m x k)
    and ``Q0`` (m): float64 arrays the calls taking this ``data`` write into
    and return.  Make one with :meth:`CompiledModel.create_data`; it works with
    every model of the same layout and backend (e.g. from ``with_parameters``).

    With the C backend a Data also remembers, per argument, the last input
    array it was given and the pointer made to it: a simulation that updates
    the same ``q``, ``u``, ``tau`` arrays in place pays for no conversion.
    (Such an array stays referenced, and cannot be resized, while the Data lives.)
    """
    __slots__ = ("qdot", "udot", "M", "h", "Q", "Q_needed", "tau", "B", "Q0", "friction",
                 "_layout", "_functions", "_ptr", "_args")

    def __init__(self, layout: codegen.Layout, functions):
        n, m, k = layout.n, layout.m, layout.k
        self.qdot, self.udot = np.zeros(n), np.zeros(m)
        self.M, self.h, self.Q = np.zeros((m, m)), np.zeros(m), np.zeros(m)
        self.Q_needed, self.tau = np.zeros(m), np.zeros(k)
        self.B, self.Q0 = np.zeros((m, k)), np.zeros(m)
        self.friction = np.zeros(codegen.friction_size(layout))
        self._layout = layout
        self._functions = functions
        self._args = [None] * 8        # last input array and pointer, per argument slot
        self._ptr = {name: functions.handle(getattr(self, name))
                     for name in ("qdot", "udot", "M", "h", "Q", "Q_needed", "tau", "B", "Q0",
                                  "friction")}

    def __repr__(self):
        lay = self._layout
        return f"Data(n={lay.n}, m={lay.m}, k={lay.k}, backend={self._functions.backend!r})"


def _check_out(a, dtype, shape, what: str) -> None:
    """An array a C loop writes into: exactly this dtype and shape, C-contiguous."""
    if not (isinstance(a, np.ndarray) and a.dtype == dtype and a.shape == shape
            and a.flags.c_contiguous):
        raise ValueError(f"{what}: expected a C-contiguous {np.dtype(dtype).name} array "
                         f"{shape}")


def _rows(x, size: int, what: str) -> np.ndarray:
    a = np.ascontiguousarray(x, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != size:
        raise ValueError(f"{what}: expected shape (count, {size}), got {a.shape}")
    return a


class DryFriction(NamedTuple):
    """F = F0 + G sign(s), s = A u, at one state (:meth:`CompiledModel.friction`)."""
    s: np.ndarray      # (nc,) slip speeds (wheel spins)
    G: np.ndarray      # (m, nc)
    A: np.ndarray      # (nc, m)
    b: np.ndarray      # (nc,) ds/dt = A u-dot + b
    h0: np.ndarray     # (m,) C u + F0
    w0: float          # u . F0, the power of F's smooth part


class CompiledModel:
    """A derived model as fast numeric functions; immutable.

    Arrays follow :mod:`appell.numeric.codegen`: ``q`` in the order of
    :attr:`coordinate_names`, ``u`` and ``udot`` of :attr:`speed_names`, ``tau``
    of :attr:`input_names`, parameters of :attr:`parameter_names`.  Every
    method takes and returns float64 NumPy arrays.
    """
    __slots__ = ("_layout", "_values", "_functions", "_p", "_frozen")

    def __init__(self, layout: codegen.Layout, values, functions):
        values = np.array(values, dtype=np.float64)
        if values.shape != (layout.n_parameters,):
            raise ValueError(f"expected {layout.n_parameters} parameter values, got {values.shape}")
        values.setflags(write=False)
        object.__setattr__(self, "_layout", layout)
        object.__setattr__(self, "_values", values)
        object.__setattr__(self, "_functions", functions)
        p = functions.arg(values) if functions.backend == "numpy" else functions.handle(values)
        object.__setattr__(self, "_p", p)
        object.__setattr__(self, "_frozen", True)

    def __setattr__(self, name, value):
        raise AttributeError(f"CompiledModel is immutable (cannot set {name!r}); "
                             "use with_parameters()")

    __delattr__ = __setattr__

    def __repr__(self):
        lay = self._layout
        return (f"CompiledModel({lay.name!r}, backend={self.backend!r}, n={lay.n}, "
                f"m={lay.m}, k={lay.k})")

    # -- description ----------------------------------------------------------
    @property
    def name(self) -> str:
        return self._layout.name

    @property
    def layout(self) -> codegen.Layout:
        return self._layout

    @property
    def coordinate_names(self) -> tuple[str, ...]:
        """Names of q, in order."""
        return self._layout.coordinates

    @property
    def speed_names(self) -> tuple[str, ...]:
        """Names of u (the independent speeds), in order."""
        return self._layout.speeds

    @property
    def input_names(self) -> tuple[str, ...]:
        """Names of tau, in order."""
        return self._layout.inputs

    @property
    def pose_names(self) -> tuple[str, ...]:
        """The planar pose (x, y, heading) among the coordinates; () if the robot has none."""
        return self._layout.pose

    @property
    def parameter_names(self) -> tuple[str, ...]:
        return self._layout.parameters

    @property
    def parameter_vector(self) -> np.ndarray:
        """The values ``p`` (read-only), in the order of :attr:`parameter_names`."""
        return self._values

    @property
    def parameters(self) -> dict[str, float]:
        return dict(zip(self._layout.parameters, self._values.tolist()))

    @property
    def backend(self) -> str:
        """``"c"`` or ``"numpy"``."""
        return self._functions.backend

    @property
    def source(self) -> str:
        """The generated source this model runs (C or Python)."""
        return self._functions.source

    @property
    def library_path(self) -> Path | None:
        """The cached shared library (C backend), else None."""
        return self._functions.library_path

    @property
    def n(self) -> int:
        return self._layout.n

    @property
    def m(self) -> int:
        return self._layout.m

    @property
    def k(self) -> int:
        return self._layout.k

    # -- construction -----------------------------------------------------------
    def create_data(self) -> Data:
        """Scratch buffers for repeated calls (see :class:`Data`)."""
        return Data(self._layout, self._functions)

    def with_parameters(self, **values: float) -> CompiledModel:
        """A copy with some parameter values changed (same functions, no recompilation).

        Normal loads (``N1``, ...) are parameters of their own: they do not
        follow a changed mass unless given too.
        """
        names = self._layout.parameters
        unknown = sorted(set(values) - set(names))
        if unknown:
            raise AppellError(f"{self.name}: no parameter {', '.join(unknown)}; "
                              f"the parameters are {', '.join(names)}")
        new = self._values.copy()
        for name, value in values.items():
            value = float(value)
            if not np.isfinite(value):
                raise AppellError(f"{self.name}: parameter {name} must be finite, got {value}")
            new[names.index(name)] = value
        return CompiledModel(self._layout, new, self._functions)

    def _check(self, data: Data) -> dict:
        if data._functions is not self._functions and (
                data._functions.backend != self._functions.backend or
                (data._layout.n, data._layout.m, data._layout.k) != (self.n, self.m, self.k)):
            raise ValueError(f"{data!r} does not belong to {self!r}")
        return data._ptr

    def _outputs(self, data, *outputs):
        """(cache, arrays, handles) for the outputs [(name, shape)]: data's or fresh ones."""
        if data is None:
            arrays = [np.empty(shape) for _, shape in outputs]
            return None, arrays, [self._functions.handle(a) for a in arrays]
        ptr = self._check(data)
        return (data._args, [getattr(data, name) for name, _ in outputs],
                [ptr[name] for name, _ in outputs])

    # -- evaluation -------------------------------------------------------------
    # Input slots of a Data's argument cache: q 0, u 2, tau 4, udot 6.
    def qdot(self, q, u, data: Data | None = None) -> np.ndarray:
        """q-dot = D(q) u."""
        f, lay = self._functions, self._layout
        cache, (out,), (h,) = self._outputs(data, ("qdot", lay.n))
        f.qdot(f.prepare(cache, 0, q, lay.n, "q"), f.prepare(cache, 2, u, lay.m, "u"),
               self._p, h)
        return out

    def mass_matrix(self, q, data: Data | None = None) -> np.ndarray:
        """M(q), m x m."""
        f, lay = self._functions, self._layout
        cache, (out,), (h,) = self._outputs(data, ("M", (lay.m, lay.m)))
        f.mass(f.prepare(cache, 0, q, lay.n, "q"), self._p, h)
        return out

    def bias(self, q, u, data: Data | None = None) -> np.ndarray:
        """h = C(q, u) u + F(q, u)."""
        f, lay = self._functions, self._layout
        cache, (out,), (h,) = self._outputs(data, ("h", lay.m))
        f.bias(f.prepare(cache, 0, q, lay.n, "q"), f.prepare(cache, 2, u, lay.m, "u"),
               self._p, h)
        return out

    def friction(self, q, u, data: Data | None = None) -> DryFriction:
        """The dry-friction terms of F = F0 + G sign(s), s = A u (appell.symbolic.coulomb):
        views into ``data`` (or fresh arrays) of s, G, A, b, h0 = C u + F0, w0 = u . F0."""
        f, lay = self._functions, self._layout
        cache, (out,), (h,) = self._outputs(data, ("friction", codegen.friction_size(lay)))
        f.friction(f.prepare(cache, 0, q, lay.n, "q"), f.prepare(cache, 2, u, lay.m, "u"),
                   self._p, h)
        nc, m = lay.friction_terms, lay.m
        cut = np.cumsum([nc, m * nc, nc * m, nc, m])
        s, G, A, b, h0, w0 = np.split(out, cut)
        return DryFriction(s, G.reshape(m, nc), A.reshape(nc, m), b, h0, float(w0[0]))

    def inputs(self, q, tau, data: Data | None = None) -> np.ndarray:
        """Q(q, tau), the generalized forces of the inputs."""
        f, lay = self._functions, self._layout
        cache, (out,), (h,) = self._outputs(data, ("Q", lay.m))
        f.inputs(f.prepare(cache, 0, q, lay.n, "q"), f.prepare(cache, 4, tau, lay.k, "tau"),
                 self._p, h)
        return out

    def input_map(self, q, data: Data | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(B, Q0) with Q(q, tau) = B tau + Q0; B is m x k."""
        f, lay = self._functions, self._layout
        if not lay.affine_inputs:
            raise AppellError(f"{self.name}: Q is not affine in the inputs")
        cache, (B, Q0), (hB, hQ0) = self._outputs(data, ("B", (lay.m, lay.k)), ("Q0", lay.m))
        f.input_map(f.prepare(cache, 0, q, lay.n, "q"), self._p, hB, hQ0)
        return B, Q0

    def forward_dynamics(self, q, u, tau, data: Data | None = None):
        """(q-dot, u-dot): q-dot = D u and M u-dot = Q - C u - F.

        Raises AppellError when M is singular at q.
        """
        f, lay = self._functions, self._layout
        if data is None:
            cache, qdot, udot = None, np.empty(lay.n), np.empty(lay.m)
            hq, hu = f.handle(qdot), f.handle(udot)
        else:
            ptr = self._check(data)
            cache, qdot, udot, hq, hu = data._args, data.qdot, data.udot, ptr["qdot"], ptr["udot"]
        prepare = f.prepare
        if f.forward(prepare(cache, 0, q, lay.n, "q"), prepare(cache, 2, u, lay.m, "u"),
                     prepare(cache, 4, tau, lay.k, "tau"), self._p, hq, hu):
            raise AppellError(f"{self.name}: the mass matrix is singular at "
                              f"q = {np.asarray(q).tolist()}")
        return qdot, udot

    def forward_dynamics_batch(self, q, u, tau):
        """Forward dynamics of many states: q (count x n), u (count x m), tau (count x k).

        Returns fresh arrays (count x n, count x m). Raises AppellError when M
        is singular in some row.
        """
        f, lay = self._functions, self._layout
        q, u, tau = _rows(q, lay.n, "q"), _rows(u, lay.m, "u"), _rows(tau, lay.k, "tau")
        count = q.shape[0]
        if u.shape[0] != count or tau.shape[0] != count:
            raise ValueError(f"q, u and tau must have as many rows: {q.shape[0]}, "
                             f"{u.shape[0]}, {tau.shape[0]}")
        qdot, udot = np.empty((count, lay.n)), np.empty((count, lay.m))
        failed = f.forward_batch(count, f.batch_arg(q), f.batch_arg(u), f.batch_arg(tau),
                                 self._p, f.handle(qdot), f.handle(udot))
        if failed:
            raise AppellError(f"{self.name}: the mass matrix is singular in {failed} of "
                              f"{count} rows (their u-dot is NaN)")
        return qdot, udot

    def qddot(self, q, u, udot) -> np.ndarray:
        """q-ddot = D(q) u-dot + D-dot(q, u) u: the accelerations of every coordinate."""
        f, lay = self._functions, self._layout
        out = np.empty(lay.n)
        f.qddot(f.arg(float_vector(q, lay.n, "q")), f.arg(float_vector(u, lay.m, "u")),
                f.arg(float_vector(udot, lay.m, "udot")), self._p, f.handle(out))
        return out

    def threads(self, n: int = 0) -> int:
        """Threads of :meth:`rk4_batch` (OpenMP in the C library): set n when n > 0;
        returns the number in use (1 for the NumPy backend or without OpenMP).
        Results do not depend on it: every row is stepped alone."""
        return int(self._functions.threads(int(n)))

    def _batch_arguments(self, x, tau, parameters, status):
        """(count, tau, parameters or None, status) of a batch call, each checked: the C
        loop writes into x and status, so their types and shapes are not taken on trust."""
        lay = self._layout
        if not (isinstance(x, np.ndarray) and x.dtype == np.float64 and x.flags.c_contiguous
                and x.ndim == 2 and x.shape[1] == lay.n + lay.m):
            raise ValueError(f"x: expected a C-contiguous float64 array (count, {lay.n + lay.m})")
        count = x.shape[0]
        tau = _rows(tau, lay.k if lay.k else 1, "tau") if lay.k else np.zeros((count, 1))
        if tau.shape[0] != count:
            raise ValueError(f"tau must have {count} rows, got {tau.shape[0]}")
        params = None
        if parameters is not None:
            params = _rows(parameters, lay.n_parameters, "parameters")
            if params.shape[0] != count:
                raise ValueError(f"parameters must have {count} rows, got {params.shape[0]}")
        if status is None:
            status = np.zeros(count, dtype=np.int32)
        else:
            _check_out(status, np.int32, (count,), "status")
        return count, tau, params, status

    def rk4_batch(self, x, tau, dt: float, steps: int, parameters=None, status=None) -> int:
        """Advance many robots ``steps`` RK4 steps of ``dt`` in place, the loop in C.

        ``x``: (count, n + m) float64, C-contiguous, rows (q, u), overwritten;
        ``tau``: (count, k), held over the steps; ``parameters``: None (this
        model's values for every row) or (count, n_parameters), one set per row
        (see :attr:`parameter_names`).  ``status``: None or an int32 array (count,)
        kept across calls: rows with a nonzero entry are skipped, and a row that
        stops early (singular M or a non-finite state; it keeps its last finite
        state) gets 1.  Returns the number of rows with a nonzero status.
        Each row is stepped exactly as :func:`appell.simulate.rk4_step` would.
        """
        f, lay = self._functions, self._layout
        count, tau, params, status = self._batch_arguments(x, tau, parameters, status)
        p, stride = (self._p, 0) if params is None else (f.batch_arg(params), lay.n_parameters)
        if f.backend == "numpy":
            flat, flags = x.reshape(-1).tolist(), status.tolist()
            failed = f.rk4_batch(count, int(steps), float(dt), flat, f.batch_arg(tau), p, stride,
                                 flags)
            x.reshape(-1)[:] = flat
            status[:] = flags
            return failed
        return f.rk4_batch(count, int(steps), float(dt), f.arg(x.reshape(-1)),
                           f.batch_arg(tau), p, stride, f.ffi.from_buffer("int[]", status))

    def forward_dynamics_modes(self, q, u, tau, modes):
        """(q-dot, u-dot, sigma) with the dry-friction terms in ``modes`` (+1 / -1 sliding,
        0 stuck: held at s_j = 0, sigma_j their holding fraction of N f), as
        :func:`appell.simulate.stick_slip.accelerations` defines them (the C backend
        evaluates them in C)."""
        f, lay = self._functions, self._layout
        if f.backend == "numpy":
            from ..simulate.stick_slip import accelerations_numpy
            return accelerations_numpy(self, q, u, tau, modes)
        nc1 = max(lay.friction_terms, 1)
        mode = np.zeros(nc1, dtype=np.int32)
        mode[:lay.friction_terms] = modes
        qdot, udot, sigma = np.empty(lay.n), np.empty(lay.m), np.empty(nc1)
        if f.forward_modes(f.arg(float_vector(q, lay.n, "q")), f.arg(float_vector(u, lay.m, "u")),
                           f.arg(float_vector(tau, lay.k, "tau")) if lay.k else f.arg(np.zeros(1)),
                           self._p, f.ffi.from_buffer("int[]", mode), f.handle(qdot),
                           f.handle(udot), f.handle(sigma)):
            raise AppellError(f"{self.name}: the accelerations are singular or not finite "
                              "(a torque or state that is not finite?)")
        return qdot, udot, sigma[:lay.friction_terms]

    def rk4_stick_slip_batch(self, x, modes, tau, dt: float, steps: int, parameters=None,
                             status=None, switches=None) -> int:
        """:meth:`rk4_batch` with rolling resistance's exact stick-slip law, the loop in C.

        ``modes``: (count, max(nc, 1)) int32, C-contiguous, kept across calls: each
        dry-friction term's mode (+1 / -1 sliding, 0 stuck; fill it with 2 before the first
        call to decide from the state).  ``switches``: None or (count,) int64 counting each
        row's switches.  Each row steps as :func:`appell.simulate.stick_slip.integrate_rk4`
        steps it (the NumPy backend runs that function).  The model's
        ``sign_smoothing_speed`` must be 0.
        """
        f, lay = self._functions, self._layout
        names = lay.parameters            # not self.parameters: a dict built per call
        if codegen.SIGN_SMOOTHING in names and self._values[names.index(codegen.SIGN_SMOOTHING)]:
            raise AppellError(f"{self.name}: the stick-slip loop is exact: "
                              "sign_smoothing_speed must be 0")
        count, tau, params, status = self._batch_arguments(x, tau, parameters, status)
        _check_out(modes, np.int32, (count, max(lay.friction_terms, 1)), "modes")
        if switches is None:
            switches = np.zeros(count, dtype=np.int64)
        else:
            _check_out(switches, np.int64, (count,), "switches")
        if f.backend == "numpy":
            rows = (np.broadcast_to(self._values, (count, lay.n_parameters)) if params is None
                    else params)
            return self._stick_slip_rows(x, modes, tau, dt, steps, rows, status, switches)
        p, stride = (self._p, 0) if params is None else (f.batch_arg(params), lay.n_parameters)
        return f.rk4_modes_batch(count, int(steps), float(dt), f.arg(x.reshape(-1)),
                                 f.ffi.from_buffer("int[]", modes), f.batch_arg(tau), p, stride,
                                 f.ffi.from_buffer("int[]", status),
                                 f.ffi.from_buffer("long long[]", switches))

    def stick_slip_stepper(self, x, modes, tau, parameters, status):
        """``step(dt, steps)``: :meth:`rk4_stick_slip_batch` on these very arrays, checked
        once here (a loop that steps the same robots every millisecond, the emulator's,
        spent more on the checks and pointers than on the step).  Every array must be
        the one stepped (C-contiguous, of its dtype and shape: nothing copied), updated
        in place by the caller and never replaced while the stepper is used."""
        f, lay = self._functions, self._layout
        count, tau_checked, params, status = self._batch_arguments(x, tau, parameters, status)
        if tau_checked is not tau or (parameters is not None and params is not parameters):
            raise ValueError("tau and parameters: the arrays themselves (float64, "
                             "C-contiguous) are needed, not copies")
        _check_out(modes, np.int32, (count, max(lay.friction_terms, 1)), "modes")
        names = lay.parameters
        if codegen.SIGN_SMOOTHING in names and self._values[names.index(codegen.SIGN_SMOOTHING)]:
            raise AppellError(f"{self.name}: the stick-slip loop is exact: "
                              "sign_smoothing_speed must be 0")
        switches = np.zeros(count, dtype=np.int64)
        if f.backend == "numpy":
            return lambda dt, steps: self.rk4_stick_slip_batch(x, modes, tau, dt, steps,
                                                               parameters, status, switches)
        p, stride = (self._p, 0) if params is None else (f.batch_arg(params), lay.n_parameters)
        ptrs = (f.arg(x.reshape(-1)), f.ffi.from_buffer("int[]", modes), f.batch_arg(tau), p,
                stride, f.ffi.from_buffer("int[]", status),
                f.ffi.from_buffer("long long[]", switches))
        run = f.rk4_modes_batch
        xp, mp, tp, pp, st, sp_, wp = ptrs

        def step(dt: float, steps: int) -> int:
            return run(count, steps, dt, xp, mp, tp, pp, st, sp_, wp)
        step.arrays = (x, modes, tau, params, status, switches)     # kept alive with it
        return step

    def _stick_slip_rows(self, x, modes, tau, dt, steps, params, status, switches) -> int:
        from ..simulate.stick_slip import ModeMachine, integrate_rk4
        lay = self._layout
        for i in range(x.shape[0]):
            if status[i]:
                continue
            row = CompiledModel(lay, params[i], self._functions)
            machine = ModeMachine(row, lambda t, y, i=i: tau[i, :lay.k])
            start = None if np.any(modes[i] == 2) else modes[i, :lay.friction_terms]
            try:
                _, X, M = integrate_rk4(machine, x[i], steps * dt, dt, modes=start)
            except (np.linalg.LinAlgError, AppellError):
                status[i] = 1
                continue
            if not np.all(np.isfinite(X[-1])):
                status[i] = 1
                continue
            x[i] = X[-1]
            modes[i, :lay.friction_terms] = M[-1]
            switches[i] += machine.events
        return int(np.count_nonzero(status))

    def inverse_dynamics_generalized(self, q, u, udot, data: Data | None = None) -> np.ndarray:
        """The generalized forces an acceleration needs: M u-dot + C u + F."""
        f, lay = self._functions, self._layout
        cache, (out,), (h,) = self._outputs(data, ("Q_needed", lay.m))
        f.inverse(f.prepare(cache, 0, q, lay.n, "q"), f.prepare(cache, 2, u, lay.m, "u"),
                  f.prepare(cache, 6, udot, lay.m, "udot"), self._p, h)
        return out

    def inverse_dynamics(self, q, u, udot, data: Data | None = None) -> np.ndarray:
        """The inputs tau with Q(q, tau) = M u-dot + C u + F (affine input maps).

        For AmigoBot Q = tau, so this is M u-dot + C u + F itself.  With more inputs than
        speeds (an over-actuated base: four mecanum wheels, three speeds) many tau do it;
        this is the one of least norm, tau = B^+ (M u-dot + C u + F - Q0), the usual
        torque allocation (least sum of squared torques).
        """
        f, lay = self._functions, self._layout
        if lay.affine_inputs and lay.k > lay.m:
            return self._least_norm_inputs(q, u, udot)
        if not lay.square_inputs:
            raise AppellError(
                f"{self.name}: the inputs do not determine the generalized forces ("
                f"{lay.k} inputs, {lay.m} speeds, or Q not affine in them); use "
                "inverse_dynamics_generalized for M u-dot + C u + F")
        cache, (out,), (h,) = self._outputs(data, ("tau", lay.k))
        if f.inverse_inputs(f.prepare(cache, 0, q, lay.n, "q"), f.prepare(cache, 2, u, lay.m, "u"),
                            f.prepare(cache, 6, udot, lay.m, "udot"), self._p, h):
            raise AppellError(f"{self.name}: the input map dQ/dtau is singular at "
                              f"q = {np.asarray(q).tolist()}")
        return out

    def _least_norm_inputs(self, q, u, udot) -> np.ndarray:
        B, Q0 = self.input_map(q)
        G = self.inverse_dynamics_generalized(q, u, udot)
        return _least_norm(B.copy(), G - Q0, self.name, q)


def _least_norm(B, rhs, name: str, q) -> np.ndarray:
    """The least-norm tau with B tau = rhs; an error where B (m x k, k > m) has rank < m."""
    tau, _, rank, _ = np.linalg.lstsq(B, rhs, rcond=1e-12)
    if rank < B.shape[0]:
        raise AppellError(f"{name}: the input map dQ/dtau has rank {rank} < {B.shape[0]} at "
                          f"q = {np.asarray(q).tolist()}: the inputs cannot give every "
                          "generalized force")
    return tau


def compile_model(model, backend: str = "auto", cache_dir=None) -> CompiledModel:
    """A :class:`CompiledModel` of a derived model (or a robot name, path or spec).

    ``backend``: ``"c"`` (generated C, compiled once and cached; AppellError
    without a working compiler), ``"numpy"`` (generated Python), or ``"auto"``
    (C, else a :class:`CompilerWarning` once and the generated Python).
    """
    if backend not in BACKENDS:
        raise AppellError(f"unknown backend {backend!r}; choose one of {', '.join(BACKENDS)}")
    if not hasattr(model, "M"):
        from ..symbolic.model import derive
        model = derive(model)
    lay = codegen.layout(model)
    values = [par.value for par in model.parameters.values()]
    values += [0.0] * (lay.n_parameters - len(values))     # sign smoothing: exact sign
    if backend in ("auto", "c"):
        try:
            functions = load_c(model, cache_dir)
        except NoCompiler as e:
            if backend == "c":
                raise AppellError(f"backend='c' is not available: {e}") from None
            _warn_once(str(e))
        else:
            return CompiledModel(lay, values, functions)
    return CompiledModel(lay, values, load_python(model))
