"""A run log played back in the live view: ``appell replay run.csv``.

The emulator's ``--log`` (:mod:`appell.emulator.runlog`) records, every few ms and for
each robot, the commanded and measured wheel speeds, the torques, the true and
odometric poses and the friction forces and normal loads the model recovered.  That is
what the view draws, so a replay serves the same page with frames read from the log:
the robots move as they did, at the recorded speed (or ``speed`` times it), from the
start again when the log ends.  The friction-cone use is |T| / (mu N) from the logged
forces and the robot file's mu; the sonar ranges are each transducer's latest reading,
as logged.  Not in the log, so not replayed: the laser scans and the stall flags.
"""
from __future__ import annotations

import math
import time

import numpy as np

from ..contact.report import friction_use
from ..errors import AppellError
from ..tables import read_table

MAX_ROBOTS = 100
POSE = ("x_m", "y_m", "beta_rad")
ODOMETRY = ("odometry_x_m", "odometry_y_m", "odometry_theta_rad")
SPEEDS = ("right_m_s", "left_m_s", "cmd_right_m_s", "cmd_left_m_s")


class ReplaySource:
    """The frames of a run log for the view (:class:`appell.emulator.view.View`)."""

    def __init__(self, log, spec, world_map, speed: float = 1.0):
        from .maps import empty_map
        self.spec, self.map, self.speed = spec, world_map or empty_map(), float(speed)
        header = read_table(log, [], "run log", min_rows=0).header
        wheels = [h[2:-2] for h in header if h.startswith("T_") and h.endswith("_N")]
        torques = list(header[header.index("left_m_s") + 1:header.index("x_m")]) \
            if {"left_m_s", "x_m"} <= set(header) else []
        sonar = sorted((h for h in header if h.startswith("sonar_") and h.endswith("_m")
                        and h[6:-2].isdigit()), key=lambda h: int(h[6:-2]))
        self.wheels, self.torques, self.sonar = wheels, torques, sonar
        columns = ["t", "robot", *POSE, *ODOMETRY, *SPEEDS, *torques,
                   *[f"{k}_{w}_N" for w in wheels for k in ("T", "T0")],
                   *[f"N_{w}_N" for w in wheels], *sonar]
        table = read_table(log, columns, "run log")
        robot = table.column("robot")
        if np.any(robot != np.round(robot)) or robot.min() < 0 or robot.max() >= MAX_ROBOTS:
            raise AppellError(f"{table.file}: column 'robot' must hold robot numbers 0 to "
                              f"{MAX_ROBOTS - 1}")
        self.file = table.file
        self.count = int(robot.max()) + 1
        self.rows = []
        for i in range(self.count):
            mine = table.data[robot == i]
            if not len(mine):
                raise AppellError(f"{table.file}: no rows of robot {i} (robots 0 to "
                                  f"{self.count - 1} appear)")
            self.rows.append(mine[np.argsort(mine[:, 0], kind="stable")])
        self.columns = {c: k for k, c in enumerate(columns)}
        self.t0 = min(r[0, 0] for r in self.rows)
        self.t1 = max(r[-1, 0] for r in self.rows)
        self.mu = self._mu()
        self.started = None

    def _mu(self) -> np.ndarray:
        values = self.spec.values()
        by_contact = {f"wheel_{w.name}": w.friction_coefficient for w in self.spec.wheels}
        out = []
        for name in self.wheels:
            mu = by_contact.get(name)
            out.append(float(mu.xreplace(values)) if mu is not None else math.nan)
        return np.array(out)

    def describe(self) -> dict:
        from .view import description
        out = description(self.spec, self.map, self.count, self.wheels,
                          sonar=bool(self.sonar), laser=False)
        out["replay"] = self.file
        return out

    def time_now(self) -> float:
        """The log time to show: from its start, ``speed`` times the wall clock, looping."""
        if self.started is None:
            self.started = time.monotonic()
        span = max(self.t1 - self.t0, 1e-9)
        return self.t0 + ((time.monotonic() - self.started) * self.speed) % span

    def frame(self, loop=None) -> dict:
        t = self.time_now()
        c = self.columns
        robots = []
        for rows in self.rows:
            k = max(0, min(len(rows) - 1, int(np.searchsorted(rows[:, 0], t, "right")) - 1))
            row = rows[k]
            use = friction_use(*(np.array([row[c[f"{k}_{w}_N"]] for w in self.wheels])
                                 for k in ("T", "T0", "N")), self.mu)
            robots.append({
                "pose": [round(float(row[c[n]]), 4) for n in POSE],
                "odometry": [round(float(row[c[n]]), 4) for n in ODOMETRY],
                "wheel_speeds": [float(row[c["right_m_s"]]), float(row[c["left_m_s"]])],
                "setpoints": [float(row[c["cmd_right_m_s"]]), float(row[c["cmd_left_m_s"]])],
                "torques": [float(row[c[n]]) for n in self.torques],
                "stall": [False, False], "laser": [], "collisions": 0,
                "sonar": [round(float(row[c[n]]), 3) for n in self.sonar],
                "friction_use": [round(float(u), 3) if math.isfinite(u) else None
                                 for u in use],
            })
        return {"t": round(t, 3), "robots": robots, "replay": True}
