"""Monte Carlo studies of tracking controllers over parameter uncertainty, with Dask.

    >>> res = run_study("amigobot", "figure8", ("computed-torque", "adaptive"),
    ...                 samples=100, mismatch=0.3, seed=0)
    >>> print(res.summary())
    >>> res.to_csv("study.csv"); plot_study(res, "study.png")

A study is a list of experiments (:func:`appell.control.tracking.tracking_experiment`),
one per *sample* x *controller* x *gains setting*.  Sample ``i`` draws one plant:
each inertial parameter scaled by a factor in [1 - mismatch, 1 + mismatch], from
the per-sample seed

    seed_i = SeedSequence(seed).spawn(samples)[i].generate_state(1, uint64)[0] >> 1

(computed directly as ``SeedSequence(seed, spawn_key=(i,))``), so every controller
and every gains setting at sample ``i`` runs on the same plant, and adding samples
leaves the first ones unchanged.  The controllers keep the nominal model.

Reproducibility.  An experiment is a pure function of its task and of the study's
configuration (robot, trajectory, period, duration, slip check): the model, its
compiled form and the feasible reference are rebuilt the same way in every process
(once per process: :func:`_context` is cached), and the rows are sorted by the
task order (sample, controller, gains), whatever order the chunks finish in.  So
``scheduler="single"`` (in-process, no Dask), a ``LocalCluster`` and a remote
cluster give the same rows to the last bit, provided every worker runs the same
appell, NumPy and compiled backend (``StudyResult.info["backends"]`` lists them).

Failures.  An experiment that raises (e.g. a closed loop that diverges) becomes a
row with its message in ``error`` and no metrics; a worker that dies turns its
chunk's experiments into such rows.  Only a failure common to every experiment
(an unknown robot, a path that cannot be made feasible) stops the study.
"""
from __future__ import annotations

import contextlib
import dataclasses
import functools
import itertools
import logging
import math
import os
import socket
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import AppellError
from ..options import MAX_CONTROL_STEPS, check_samples
from .controllers import CONTROLLERS, Gains

#: The columns every row starts with, before the gains, plant parameters and metrics.
BASE_COLUMNS = ("sample", "controller", "gains", "seed")
#: Keyword arguments of tracking_experiment a study may pass through ``options``.
EXPERIMENT_OPTIONS = ("sensing", "start_offset", "transient", "draw")
#: Chunk sizes (experiments per Dask task) chosen when ``chunk`` is None.
CHUNK_RANGE = (1, 50)

_GAIN_FIELDS = tuple(f.name for f in dataclasses.fields(Gains))


# -- tasks ---------------------------------------------------------------------------
@dataclass(frozen=True)
class StudyTask:
    """One experiment of a study: small, picklable, and all a worker needs besides
    the study's :class:`StudyConfig`."""
    index: int                                # position in the study: the rows' order
    sample: int                               # which drawn plant
    controller: str
    gains_index: int                          # which setting of the gains grid
    gains: tuple[tuple[str, float], ...]      # (field, value) overriding Gains()
    seed: int                                 # per-sample seed of the plant draw
    mismatch: float

    def gains_object(self) -> Gains:
        return Gains(**dict(self.gains))


def sample_seed(seed: int, sample: int) -> int:
    """The plant seed of sample ``sample``: 63 bits (it fits a signed 64-bit CSV
    column) of the state of the ``sample``-th child of ``SeedSequence(seed)``
    (``SeedSequence(seed).spawn(n)[sample]``, made directly)."""
    ss = np.random.SeedSequence(int(seed), spawn_key=(int(sample),))
    return int(ss.generate_state(1, np.uint64)[0]) >> 1


def gains_settings(gains_grid=None) -> list[dict[str, float]]:
    """The gains settings of a grid, each a {Gains field: value} override of Gains().

    ``gains_grid``: None (the default gains only); a mapping {field: values}
    (the Cartesian product, first field slowest: ``{"k_p": [16, 25]}``); or a
    sequence of mappings / :class:`Gains` (those settings, in order).
    """
    if gains_grid is None:
        return [{}]
    if isinstance(gains_grid, Mapping):
        names = list(gains_grid)
        values = []
        for n in names:
            v = gains_grid[n]
            v = [v] if np.isscalar(v) else list(v)
            if not v:
                raise AppellError(f"gains grid: no values for {n}")
            values.append(v)
        settings = [dict(zip(names, combo)) for combo in itertools.product(*values)]
    else:
        settings = [dataclasses.asdict(g) if isinstance(g, Gains) else dict(g)
                    for g in gains_grid]
        if not settings:
            raise AppellError("gains grid: no settings")
    for s in settings:
        unknown = sorted(set(s) - set(_GAIN_FIELDS))
        if unknown:
            raise AppellError(f"gains grid: no gain {', '.join(unknown)}; the gains are "
                              f"{', '.join(_GAIN_FIELDS)}")
        for name, value in s.items():
            try:
                s[name] = float(value)
            except (TypeError, ValueError):
                raise AppellError(f"gains grid: {name} = {value!r} is not a number") from None
    return settings


def _gain_columns(settings) -> tuple[str, ...]:
    """The gains that appear in some setting, in Gains' field order."""
    used = set().union(*settings)
    return tuple(n for n in _GAIN_FIELDS if n in used)


def study_tasks(controllers, samples: int, mismatch: float, seed: int,
                gains_grid=None) -> list[StudyTask]:
    """The study's experiments in order: sample-major, then controller, then gains.

    ``controllers``: names (see :data:`~appell.control.controllers.CONTROLLERS`) or
    one comma-separated string; ``samples``: plants to draw; ``mismatch`` in [0, 1);
    ``seed``: a non-negative integer; ``gains_grid``: see :func:`gains_settings`.
    Every task at a given sample has the same plant seed (:func:`sample_seed`).
    """
    controllers = _controllers(controllers)
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 0:
        raise AppellError(f"samples must be a non-negative integer, got {samples!r}")
    mismatch = float(mismatch)
    if not 0 <= mismatch < 1:
        raise AppellError(f"the mismatch must be in [0, 1), got {mismatch:g}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise AppellError(f"the seed must be a non-negative integer, got {seed!r}")
    settings = gains_settings(gains_grid)
    tasks = []
    for i in range(int(samples)):
        s = sample_seed(seed, i)
        for c in controllers:
            for g, setting in enumerate(settings):
                tasks.append(StudyTask(len(tasks), i, c, g, tuple(setting.items()), s,
                                       mismatch))
    return tasks


def _controllers(controllers) -> tuple[str, ...]:
    if isinstance(controllers, str):
        controllers = [c.strip() for c in controllers.split(",") if c.strip()]
    controllers = tuple(controllers)
    if not controllers:
        raise AppellError("a study needs at least one controller")
    unknown = [c for c in controllers if c not in CONTROLLERS]
    if unknown:
        raise AppellError(f"unknown controller {', '.join(map(repr, unknown))}; choose from "
                          f"{', '.join(CONTROLLERS)}")
    if len(set(controllers)) != len(controllers):
        raise AppellError(f"a controller is given twice: {', '.join(controllers)}")
    return controllers


# -- running one chunk (in a worker, or in-process) ---------------------------------
@dataclass(frozen=True)
class StudyConfig:
    """What every experiment of a study shares (sent with each chunk)."""
    robot: str
    trajectory: str
    period: float = 0.01
    duration: float | None = None
    check_slip: bool = True
    options: tuple[tuple[str, object], ...] = ()
    gain_columns: tuple[str, ...] = ()
    path_options: tuple[tuple[str, float], ...] = ()     # size, radius, ... of a built-in path


@functools.lru_cache(maxsize=8)
def _context(robot: str, trajectory: str, period: float, duration: float | None,
             path_options: tuple = ()):
    """(spec, model, compiled, reference), built once per process and study setup."""
    from .. import derive, load_robot
    from ..numeric import compile_model
    from ..paths import path_from
    from .references import feasible_reference
    spec = load_robot(robot)
    model = derive(spec)
    compiled = compile_model(model)
    reference = feasible_reference(compiled, path_from(trajectory, **dict(path_options)),
                                   dict(spec.limits),
                                   period=period, duration=duration)
    return spec, model, compiled, reference


def _quietly(context, config: StudyConfig):
    """``context(config's setup)`` without stage lines: a worker's would cut into the
    study's bar and know nothing of ``--quiet``; the study said them before it began."""
    from ..progress import quiet, set_quiet
    was = quiet()
    set_quiet(True)
    try:
        return context(config.robot, config.trajectory, config.period, config.duration,
                       config.path_options)
    finally:
        set_quiet(was)


def _plant_parameters(model, compiled, mismatch: float, seed: int, draw=None) -> dict:
    from ..simulate import chosen_parameters
    from .tracking import plant_with_mismatch
    if mismatch:
        return plant_with_mismatch(model, compiled, mismatch, seed, draw)[1]
    values = compiled.parameters
    return {n: values[n] for n in chosen_parameters(model, draw)}


def run_chunk(config: StudyConfig, tasks: Sequence[StudyTask]) -> dict:
    """Run ``tasks`` in this process (the Dask task; also the single-process path).

    Returns {"rows": [(task index, row)], "seconds" and "cpu" (wall and CPU time of
    each), "plant" (the plant-parameter names), "backend", "host", "pid"}.  An
    experiment that raises becomes a row with ``error``; when the model or the
    reference cannot be built (which would fail every experiment) the answer is
    {"rows": [], "fatal": message} (returned, not raised: no worker traceback in the log).
    """
    from ..simulate import chosen_parameters
    from .tracking import tracking_experiment
    options = dict(config.options)
    try:
        spec, model, compiled, reference = _quietly(_context, config)
        plant = chosen_parameters(model, options.get("draw"))
    except AppellError as exc:
        return {"rows": [], "seconds": [], "fatal": str(exc)}
    out, seconds, cpu = [], [], []
    for task in tasks:
        start, start_cpu = time.perf_counter(), time.process_time()
        gains = task.gains_object()
        row = {"sample": task.sample, "controller": task.controller,
               "gains": task.gains_index}
        row.update({n: getattr(gains, n) for n in config.gain_columns})
        row["seed"] = task.seed
        try:
            drawn = _plant_parameters(model, compiled, task.mismatch, task.seed,
                                      options.get("draw"))
            row.update(drawn)
            with np.errstate(all="ignore"):
                exp = tracking_experiment(spec, config.trajectory, task.controller,
                                          mismatch=task.mismatch, seed=task.seed,
                                          period=config.period, duration=config.duration,
                                          gains=gains, check_slip=config.check_slip,
                                          compiled=compiled, reference=reference,
                                          model=model, **options)
            if exp.plant_parameters:
                row.update(exp.plant_parameters)
            metrics = {k: v for k, v in exp.metrics.items() if k not in ("controller", "seed")}
            row.update(metrics)
            row["error"] = None
        except Exception as exc:          # noqa: BLE001 -- one failed run is a row, not a crash
            row["error"] = _message(exc)
        out.append((task.index, row))
        seconds.append(time.perf_counter() - start)
        cpu.append(time.process_time() - start_cpu)
    return {"rows": out, "seconds": seconds, "cpu": cpu,
            "plant": plant,
            "backend": compiled.backend, "host": socket.gethostname(), "pid": os.getpid()}


def _message(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
    return text if isinstance(exc, AppellError) else f"{type(exc).__name__}: {text}".rstrip(": ")


# -- the result ----------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class StudyResult:
    """The rows of a study (one dict per experiment, in task order) and how it ran.

    ``rows``: sample, controller, gains (index of the setting), the gains of the grid,
    seed, the drawn plant parameters, the metrics of tracking_experiment, error
    (None, or the message of a failed experiment).  ``timing``: setup_s (starting
    the cluster), run_s, total_s, experiment_s and experiment_cpu_s (the experiments'
    own wall and CPU time, summed), workers, chunks, chunk, experiments.  ``info``:
    the hosts, compiled backends and process ids that ran it.
    """
    rows: list[dict]
    robot: str
    trajectory: str
    controllers: tuple[str, ...]
    samples: int
    mismatch: float
    seed: int
    gains: list[dict]                 # the settings of the gains grid
    gain_columns: tuple[str, ...]
    plant_columns: tuple[str, ...]
    limits: dict
    scheduler: str
    timing: dict = field(default_factory=dict)
    info: dict = field(default_factory=dict)

    @property
    def columns(self) -> list[str]:
        """The CSV header: base columns, gains, plant parameters, metrics, error."""
        cols = [*BASE_COLUMNS[:3], *self.gain_columns, BASE_COLUMNS[3], *self.plant_columns]
        seen = set(cols) | {"error"}
        for row in self.rows:
            for k in row:
                if k not in seen:
                    seen.add(k)
                    cols.append(k)
        return cols + ["error"]

    def to_csv(self, path) -> None:
        """Write the rows as CSV (atomically); missing values (failed runs, slip not
        checked) are empty; floats are written exactly (repr)."""
        from ..files import write_csv
        cols = self.columns
        write_csv(cols, [[_cell(r.get(c)) for c in cols] for r in self.rows], path)

    @property
    def failures(self) -> list[dict]:
        return [r for r in self.rows if r.get("error")]

    def groups(self) -> list[tuple[str, list[dict]]]:
        """(label, rows) per controller and gains setting, in study order."""
        out = []
        for c in self.controllers:
            for g, setting in enumerate(self.gains):
                label = c if len(self.gains) == 1 else f"{c} {_gains_label(setting)}"
                out.append((label, [r for r in self.rows
                                    if r["controller"] == c and r["gains"] == g]))
        return out

    def summary(self) -> str:
        """Per controller (and gains setting): runs, failures, RMS position error
        (median, 90th percentile, max), runs with slip, runs that saturate."""
        n = len(self.rows)
        t = self.timing
        head = (f"appell study: {self.robot}, {self.trajectory}, {self.samples} samples x "
                f"{len(self.controllers)} controller{'s' * (len(self.controllers) != 1)}"
                + (f" x {len(self.gains)} gains" if len(self.gains) > 1 else "")
                + f", mismatch +-{self.mismatch:.0%}, seed {self.seed}: {n} experiments, "
                f"{len(self.failures)} failed")
        if t.get("total_s") is not None:
            head += (f"; {t['total_s']:.3g} s ({self.scheduler}, {t.get('workers', 1)} "
                     f"worker{'s' * (t.get('workers', 1) != 1)})")
        lines = [head]
        if self.mismatch and self.plant_columns:
            lines.append(f"  drawn within +-{self.mismatch:.0%}: {', '.join(self.plant_columns)}")
        width = max([len(lab) for lab, _ in self.groups()] + [10])
        lines.append(f"  {'controller':<{width}}  {'runs':>5} {'failed':>6}  "
                     f"{'RMS position error [mm]: median':>31} {'p90':>8} {'max':>8}  "
                     f"{'slip':>10}  {'saturated':>9}")
        for label, rows in self.groups():
            ok = [r for r in rows if not r.get("error")]
            e = np.array([r["rms_position_error_m"] for r in ok], dtype=float) * 1e3
            if e.size:
                stats = (f"{np.median(e):31.4g} {np.percentile(e, 90):8.4g} "
                         f"{np.max(e):8.4g}")
            else:
                stats = f"{'-':>31} {'-':>8} {'-':>8}"
            checked = [r for r in ok if r.get("slip_events") is not None]
            if checked:
                slipped = sum(1 for r in checked if r["slip_events"] > 0)
                slip = f"{slipped / len(checked):.1%}"
            else:
                slip = "not checked"
            sat = sum(1 for r in ok if r.get("saturated_fraction", 0) > 0)
            lines.append(f"  {label:<{width}}  {len(rows):>5} {len(rows) - len(ok):>6}  "
                         f"{stats}  {slip:>10}  {sat:>9}")
        errors = {}
        for r in self.failures:
            errors.setdefault(r["error"], []).append(r)
        for msg, rows in errors.items():
            lines.append(f"  {len(rows)} failed: {msg}")
        return "\n".join(lines) + "\n"


def _cell(v):
    if v is None:
        return ""
    if isinstance(v, (bool, np.bool_)):
        return int(v)
    if isinstance(v, float):
        return repr(v)
    return v


def _gains_label(setting: dict) -> str:
    return " ".join(f"{k}={v:g}" for k, v in setting.items()) or "default gains"


# -- running a study -----------------------------------------------------------------
def run_study(robot="amigobot", trajectory="figure8",
              controllers=("computed-torque", "adaptive"), samples: int = 100,
              mismatch: float = 0.3, seed: int = 0, gains_grid=None, scheduler=None,
              workers: int | None = None, chunk: int | None = None, progress: bool = True,
              check_slip: bool = True, duration: float | None = None, period: float = 0.01,
              options: Mapping | None = None, path_options: Mapping | None = None
              ) -> StudyResult:
    """A Monte Carlo over parameter uncertainty (and optionally a gains grid).

    ``robot``: a built-in name or a robot file; ``trajectory``: figure8, circle,
    line or a waypoint CSV; ``controllers``: names or "a,b"; ``samples`` plants
    drawn within +-``mismatch`` from ``seed`` (see :func:`study_tasks`);
    ``gains_grid``: see :func:`gains_settings`.  ``duration`` of the unscaled path
    (default its own) and control ``period`` as for feasible_reference;
    ``check_slip``: count slip events (the contact forces along every run);
    ``options``: more tracking_experiment keywords (sensing, start_offset, transient);
    ``path_options``: the built-in path's size, period, radius, speed, heading.

    ``scheduler``: None or "local" (a ``dask.distributed.LocalCluster`` of
    ``workers`` processes, default ``os.cpu_count()``, one thread each, closed
    afterwards); "single" (in this process, without Dask: the reference); a
    scheduler address such as "tcp://10.0.0.5:8786" (workers there need appell
    and the same robot and trajectory files); or a ``distributed.Client`` or
    cluster object to use as it is.  ``chunk``: experiments per Dask task (the
    model and reference are built once per worker process, so this only trades
    scheduling overhead for balance; default: about four tasks per worker, at
    most 50 experiments; unused with "single").  ``progress``: a bar on standard error.

    The rows are the same, bit for bit, whatever the scheduler, workers and chunk.
    """
    t0 = time.perf_counter()
    from .. import load_robot
    from ..inverse.dynamics import check_facing
    from ..paths import path_from
    from ..simulate.batch import check_draw
    tasks = study_tasks(controllers, samples, mismatch, seed, gains_grid)
    controllers = _controllers(controllers)
    settings = gains_settings(gains_grid)
    options = dict(options or {})
    unknown = sorted(set(options) - set(EXPERIMENT_OPTIONS))
    if unknown:
        raise AppellError(f"study options: {', '.join(unknown)} cannot be set; the options "
                          f"are {', '.join(EXPERIMENT_OPTIONS)}")
    if not (period > 0 and math.isfinite(period)):
        raise AppellError(f"the control period must be positive, got {period!r}")
    if duration is not None and not (duration > 0 and math.isfinite(duration)):
        raise AppellError(f"the duration must be positive, got {duration!r}")
    for name, value in (("chunk", chunk), ("workers", workers)):
        if value is not None and (isinstance(value, bool) or not isinstance(value, int)
                                  or value < 1):
            raise AppellError(f"{name} must be a positive integer, got {value!r}")
    robot_id = _resolve(robot)
    trajectory_id = _resolve(trajectory)
    spec = load_robot(robot_id)               # fail early on a wrong robot or path name
    path_options = tuple(sorted(dict(path_options or {}).items()))
    path = path_from(trajectory_id, **dict(path_options))
    check_facing(spec, path)                  # and what would fail every run, before deriving
    if options.get("draw") is not None:
        check_draw(spec, options["draw"])
    span = path.duration if duration is None else float(duration)
    check_samples(span / period + 1, f"each run ({span:.4g} s at a period of {period:g} s)",
                  "raise --period or shorten --duration", MAX_CONTROL_STEPS)
    config = StudyConfig(robot_id, trajectory_id, float(period),
                         None if duration is None else float(duration), bool(check_slip),
                         tuple(options.items()), _gain_columns(settings), path_options)
    mode, label = _mode(scheduler)
    # derived (or loaded) and compiled here first, saying so: the workers then find the
    # model in the cache, and a model that cannot be built fails before any worker starts
    _context(config.robot, config.trajectory, config.period, config.duration,
             config.path_options)
    timing = {"experiments": len(tasks)}
    if mode == "single":                      # one experiment at a time: chunk is moot
        n_workers, size, n_chunks = 1, 1, len(tasks)
        setup = time.perf_counter()
        parts = _run_single(config, tasks, progress)
    else:
        with contextlib.ExitStack() as stack:
            client = _client(mode, scheduler, workers, stack)
            n_workers = _count_workers(client)
            size = chunk or _auto_chunk(len(tasks), n_workers)
            chunks = [tasks[i:i + size] for i in range(0, len(tasks), size)]
            n_chunks = len(chunks)
            setup = time.perf_counter()
            parts = _run_dask(client, config, chunks, len(tasks), progress)
    end = time.perf_counter()
    indexed = sorted((pair for part in parts for pair in part["rows"]), key=lambda p: p[0])
    rows = [row for _, row in indexed]
    if [i for i, _ in indexed] != list(range(len(tasks))):
        raise AppellError("the study lost experiments: some chunks returned no rows")
    plant_columns = next((tuple(p["plant"]) for p in parts if p.get("plant")), ())
    timing.update(setup_s=setup - t0, run_s=end - setup, total_s=end - t0,
                  experiment_s=float(sum(s for p in parts for s in p["seconds"])),
                  experiment_cpu_s=float(sum(s for p in parts for s in p.get("cpu", ()))),
                  workers=n_workers, chunks=n_chunks, chunk=size)
    info = {"backends": sorted({p["backend"] for p in parts if p.get("backend")}),
            "hosts": sorted({p["host"] for p in parts if p.get("host")}),
            "pids": sorted({p["pid"] for p in parts if p.get("pid")})}
    return StudyResult(rows, str(robot), str(trajectory), controllers, int(samples),
                       float(mismatch), int(seed), settings, config.gain_columns,
                       plant_columns, dict(spec.limits), label, timing, info)


def _resolve(name) -> str:
    """Names stay names; an existing file becomes an absolute path (workers' cwd may differ)."""
    p = Path(os.fspath(name))
    return str(p.resolve()) if os.path.isfile(p) else os.fspath(name)


def _mode(scheduler):
    if scheduler is None or scheduler == "local":
        return "local", "LocalCluster"
    if scheduler == "single":
        return "single", "single process"
    if isinstance(scheduler, str):
        return "address", scheduler
    return "object", type(scheduler).__name__


def _client(mode, scheduler, workers, stack: contextlib.ExitStack):
    """The Client to use; what this opens is closed by ``stack`` (a given Client is not)."""
    import dask
    from dask.distributed import Client, LocalCluster
    if mode == "local":
        n = workers or os.cpu_count() or 1
        env = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
        # the workers' statistical profiler costs ~10 % of a compute-bound study
        with dask.config.set({"distributed.worker.profile.enabled": False}):
            cluster = stack.enter_context(
                LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                             dashboard_address=":0", env=env, silence_logs=logging.ERROR))
        return stack.enter_context(Client(cluster))
    if mode == "address":
        try:
            client = Client(scheduler, timeout="30s")
        except (OSError, ValueError, TypeError) as exc:     # ValueError: a bad address
            raise AppellError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
        return stack.enter_context(client)
    if isinstance(scheduler, Client):
        return scheduler
    if hasattr(scheduler, "scheduler_address"):      # a cluster object (LocalCluster, ...)
        return stack.enter_context(Client(scheduler))
    raise AppellError(f"scheduler: expected None, 'local', 'single', an address, a Client "
                      f"or a cluster, got {scheduler!r}")


def _count_workers(client) -> int:
    try:
        info = client.scheduler_info(n_workers=-1)
    except TypeError:                                 # distributed before 2025
        info = client.scheduler_info()
    return max(1, len(info.get("workers", {})))


def _auto_chunk(n_tasks: int, n_workers: int) -> int:
    lo, hi = CHUNK_RANGE
    return max(lo, min(hi, math.ceil(n_tasks / (4 * n_workers)) if n_tasks else 1))


def _bar(total, progress):
    """The runs' bar on standard error (appell.progress: ``--quiet`` silences it); none
    without ``progress``."""
    from ..progress import bar
    if not progress:
        return contextlib.nullcontext(_NoBar())
    return bar(f"study: {total} runs", total)


class _NoBar:
    def advance(self, n: int = 1) -> None:
        pass


def _run_single(config, tasks, progress) -> list[dict]:
    parts = []
    with _bar(len(tasks), progress) as bar:
        for task in tasks:
            part = run_chunk(config, [task])
            if part.get("fatal"):
                raise AppellError(part["fatal"])
            parts.append(part)
            bar.advance(1)
    return parts


def _run_dask(client, config, chunks, total, progress) -> list[dict]:
    from dask.distributed import as_completed
    from distributed import KilledWorker
    futures = [client.submit(run_chunk, config, c, pure=False) for c in chunks]
    which = {f.key: c for f, c in zip(futures, chunks)}
    parts = []
    try:
        with _bar(total, progress) as bar:
            for fut in as_completed(futures):
                try:
                    part = fut.result()
                except KilledWorker as exc:
                    part = {"rows": [(t.index, _lost(t, config, exc)) for t in which[fut.key]],
                            "seconds": []}
                if part.get("fatal"):
                    raise AppellError(part["fatal"])
                parts.append(part)
                bar.advance(len(part["rows"]))
    except BaseException:
        client.cancel(futures)
        raise
    return parts


def _lost(task: StudyTask, config: StudyConfig, exc) -> dict:
    gains = task.gains_object()
    row = {"sample": task.sample, "controller": task.controller, "gains": task.gains_index}
    row.update({n: getattr(gains, n) for n in config.gain_columns})
    row["seed"] = task.seed
    row["error"] = f"the worker running it died ({type(exc).__name__})"
    return row
