"""The emulator's run log: commanded and actual wheel speeds, torques, pose, friction forces.

One row per robot every ``every`` ms of physics (default 10 ms), written in blocks of
about one second to a temporary file beside the target (``.NAME.*.tmp.csv``, each block
flushed, so a killed emulator keeps what it logged there); when the emulator stops, the
log takes the target's name.  The friction forces are recovered along each block from
the states and torques (appell.contact; each row on its own, so the rate does not change
them); the lateral split between the wheels is the one the contact module states.  That
work runs in a thread of its own, so the event loop (physics, SIPs) does not wait.

Numbers are written with 6 significant digits (``%.6g``), magnitudes below 1e-9 (in SI
units: a nanometre per second, a nanonewton) as ``0``, and the time ``t`` in seconds to
the millisecond.  After the odometric pose, the world pose where odometry was last
reset (ORIGIN), which a replay draws it from.  The last columns are each sonar transducer's latest range (max range
before its first reading), which a replay draws (``appell replay``).  Then how the
physics kept up (OVERRUNS): the times it fell behind the clock so far and the seconds of
clock time it dropped (never simulated: ``t`` is the physics time, so its rows go on
10 ms apart across a drop, and these two columns say where the run lost real time).  A row of the
AmigoBot takes about 150 bytes on average, one robot standing and one moving (measured by
tests/emulator/test_runlog.py), so the log grows by 25-65 MB per robot-hour at the
default 10 ms (100 rows per second), 2.5-6.5 MB at ``every=100`` and 0.25-0.65 MB at
``every=1000``; idle robots are logged like moving ones.
"""
from __future__ import annotations

import csv
import math
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from ..contact import contact_forces
from ..contact.report import contact_functions
from ..simulate.run import SimulationResult

EVERY = 10          # physics ticks (ms) between rows, by default
#: the columns of the world pose where the odometry's (0, 0, 0) lies (it moves when the
#: odometry is reset: a new session, SETO, SIM_SET_POSE), which a replay composes with it
ORIGIN = ("odometry_origin_x_m", "odometry_origin_y_m", "odometry_origin_theta_rad")
#: the emulator's count of physics overruns and the s of clock time they dropped, so far
OVERRUNS = ("emulator_overruns", "emulator_dropped_s")
BLOCK_TICKS = 1000  # physics ticks (1 s) between writes, at least one row
TINY = 1e-9         # magnitudes below it are written as 0


def number(value) -> str:
    """``value`` as the log writes it: 6 significant digits, tiny magnitudes as 0
    (:func:`appell.formatting.number` at the scale where ``TINY`` is its noise)."""
    from ..formatting import NOISE, number as shown
    return shown(value, TINY / NOISE, 6)


class RunLog:
    """The log of ``world`` into ``path`` (a path or a checked :class:`~appell.files.Target`),
    written to a temporary beside it and put in its place by :meth:`close`."""

    def __init__(self, path, world, every: int = EVERY):
        every = _every(every)
        from ..files import Target, open_staged, resolve_target
        self.world = world
        self.target = path if isinstance(path, Target) else Target(
            str(path), resolve_target(path, "--log"), "--log")
        self.path = self.target.path
        self.file, self.tmp = open_staged(self.target)
        self.out = csv.writer(self.file)
        cm = world.compiled
        self.wheels = [c.name for c in world.model.system.contacts]
        sonar = world.emulator.sonar
        # each transducer's latest range, for a replay (no reading yet: max range)
        self.sonar_units = len(sonar.units) if sonar is not None else 0
        self.sonar_none = sonar.max_range if sonar is not None else 0.0
        self.out.writerow(["t", "robot", "cmd_right_m_s", "cmd_left_m_s", "right_m_s",
                           "left_m_s", *cm.input_names, "x_m", "y_m", "beta_rad",
                           "odometry_x_m", "odometry_y_m", "odometry_theta_rad",
                           *ORIGIN,
                           *[f"{k}_{w}_N" for w in self.wheels for k in ("T", "T0")],
                           *[f"N_{s.name}_N" for s in world.model.system.supports],
                           *[f"sonar_{n}_m" for n in range(self.sonar_units)],
                           *OVERRUNS])
        self.every = every
        self.block = max(1, BLOCK_TICKS // self.every)
        self.rows = [[] for _ in world.robots]
        self.ticks = 0
        contact_functions(world.model)   # build the friction functions now, not mid-run
        self.worker = ThreadPoolExecutor(max_workers=1, thread_name_prefix="appell-log")
        self.pending = []

    def tick(self, overruns: int = 0, dropped: float = 0.0) -> None:
        """A physics step done; ``overruns`` and ``dropped``: the emulator's so far."""
        self.ticks += 1
        if self.ticks % self.every:
            return
        w = self.world
        for robot in w.robots:
            i = robot.index
            fw, odo = robot.firmware, robot.odometry
            sonar = tuple(robot.sonar.latest) if robot.sonar is not None else ()
            self.rows[i].append((w.time, tuple(fw.wheel_setpoints), w.side_speeds(i),
                                 w.x[i].copy(), w.tau[i].copy(),
                                 (odo.x, odo.y, odo.theta, *robot.odometry_origin), sonar,
                                 (overruns, dropped)))
        if len(self.rows[0]) >= self.block:
            self.flush()

    def flush(self) -> None:
        """Hand the rows gathered so far to the log thread."""
        blocks, self.rows = self.rows, [[] for _ in self.world.robots]
        self.pending = [f for f in self.pending if not f.done()]
        self.pending.append(self.worker.submit(self._write, blocks))

    def _write(self, blocks) -> None:
        w = self.world
        cm, n = w.compiled, w.compiled.n
        for i, rows in enumerate(blocks):
            if not rows:
                continue
            t = np.array([r[0] for r in rows])
            X = np.array([r[3] for r in rows])
            tau = np.array([r[4] for r in rows])
            motion = SimulationResult(t, X[:, :n], X[:, n:], tau, cm.coordinate_names,
                                      cm.speed_names, cm.input_names)
            forces = contact_forces(w.model, cm, motion)
            for k, (t_k, commanded, measured, x, torques, odometry, latest,
                    (overruns, dropped)) in enumerate(rows):
                friction = [v for j in range(len(self.wheels))
                            for v in (forces.longitudinal[k, j], forces.lateral[k, j])]
                sonar = [v if math.isfinite(v) else self.sonar_none for v in latest]
                values = [*commanded, *measured, *torques, *x[w.pose], *odometry, *friction,
                          *forces.normal[k], *sonar]
                self.out.writerow([f"{t_k:.3f}", i, *map(number, values), overruns,
                                   number(round(dropped, 3))])
        self.file.flush()

    def close(self) -> None:
        if not self.file.closed:
            self.flush()
            self.worker.shutdown(wait=True)
            self.file.close()
            from ..files import discard, install
            try:
                for f in self.pending:
                    f.result()              # a failure in the log thread surfaces here
            except BaseException:
                discard(self.tmp)
                raise
            install(self.tmp, self.target)

    def discard(self) -> None:
        """Close without putting the log in place (a run that never started): the
        temporary goes, and whatever the target held before stays as it was."""
        if not self.file.closed:
            self.worker.shutdown(wait=True)
            self.file.close()
            from ..files import discard
            discard(self.tmp)


def _every(every) -> int:
    """The row interval in ms: a positive whole number."""
    if isinstance(every, bool) or int(every) != every or every < 1:
        raise ValueError(f"the run log's interval must be a whole number of ms >= 1, "
                         f"not {every!r}")
    return int(every)
