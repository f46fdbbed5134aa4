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

import csv
import math
import os
import time
import warnings
from operator import methodcaller

import numpy as np

from ..contact.report import friction_use
from ..errors import AppellError
from ..robots.aria import emulator_of
from ..tables import MAX_BYTES, MAX_COLUMNS, MAX_LINE, MAX_ROWS, NUMBER
from . import geometry as G
from .runlog import ORIGIN

MAX_ROBOTS = 100
MAX_TIME = 1e9          # s (31 years): a log's times, so that spans and sums stay finite
POSE = ("x_m", "y_m", "beta_rad")
ODOMETRY = ("odometry_x_m", "odometry_y_m", "odometry_theta_rad")
SPEEDS = ("right_m_s", "left_m_s", "cmd_right_m_s", "cmd_left_m_s")


class ReplaySource:
    """The frames of a run log for the view (:class:`appell.emulator.view.View`)."""

    def __init__(self, log, spec, world_map, speed: float = 1.0):
        from .maps import empty_map
        self.spec, self.map, self.speed = spec, world_map or empty_map(), float(speed)
        if not (math.isfinite(self.speed) and self.speed > 0):
            raise AppellError(f"the replay's speed must be a positive number, not {speed!r}")
        log = _Log(log)
        header = log.header
        wheels = [h[2:-2] for h in header if h.startswith("T_") and h.endswith("_N")]
        torques = list(header[header.index("left_m_s") + 1:header.index("x_m")]) \
            if {"left_m_s", "x_m"} <= set(header) else []
        sonar = sorted((h for h in header if h.startswith("sonar_") and h.endswith("_m")
                        and h[6:-2].isdigit()), key=lambda h: int(h[6:-2]))
        self.wheels, self.torques, self.sonar = wheels, torques, sonar
        # where the odometry's (0, 0, 0) lay: logged since the view draws it; a log
        # without it is taken to have reset odometry once, before its first row
        origin = list(ORIGIN) if set(ORIGIN) <= set(header) else []
        columns = ["t", "robot", *POSE, *ODOMETRY, *SPEEDS, *torques,
                   *[f"{k}_{w}_N" for w in wheels for k in ("T", "T0")],
                   *[f"N_{w}_N" for w in wheels], *sonar, *origin]
        data = log.read(columns)
        self.file = log.file
        robot = data[:, 1]
        if np.any(robot != np.round(robot)) or robot.min() < 0 or robot.max() >= MAX_ROBOTS:
            raise AppellError(f"{self.file}: column 'robot' must hold robot numbers 0 to "
                              f"{MAX_ROBOTS - 1}")
        self.count = int(robot.max()) + 1
        order = np.lexsort((data[:, 0], robot))       # by robot, then time (stable)
        data = data[order]
        ends = np.searchsorted(data[:, 1], np.arange(self.count + 1), "left")
        self.rows = []
        for i in range(self.count):
            if ends[i] == ends[i + 1]:
                raise AppellError(f"{self.file}: no rows of robot {i} (robots 0 to "
                                  f"{self.count - 1} appear)")
            self.rows.append(data[ends[i]:ends[i + 1]])
        self.columns = {c: k for k, c in enumerate(columns)}
        self.origins = [rows[:, [self.columns[c] for c in ORIGIN]] if origin else
                        np.tile(G.frame_origin(rows[0, 2:5], rows[0, 5:8]), (len(rows), 1))
                        for rows in self.rows]
        self.sonar_spec = emulator_of(self.spec).sonar
        self.fired = [_fired(rows[:, [self.columns[c] for c in sonar]]) for rows in self.rows]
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
        out["replay"] = os.path.basename(self.file)     # not where it lies: any page reads it
        return out

    def time_now(self) -> float:
        """The log time to show: from its start, ``speed`` times the wall clock, looping."""
        if self.started is None:
            self.started = time.monotonic()
        span = max(self.t1 - self.t0, 1e-9)
        return self.t0 + ((time.monotonic() - self.started) * self.speed) % span

    def _at(self, t: float) -> list[int]:
        """Each robot's row at log time ``t`` (the last at or before it)."""
        return [max(0, min(len(rows) - 1, int(np.searchsorted(rows[:, 0], t, "right")) - 1))
                for rows in self.rows]

    def poses(self) -> list[tuple[float, float]]:
        """Every robot's position at the time shown now (the trails)."""
        c = self.columns
        return [(float(rows[k, c["x_m"]]), float(rows[k, c["y_m"]]))
                for rows, k in zip(self.rows, self._at(self.time_now()))]

    def _beams(self, i: int, k: int) -> list:
        """Robot i's sonar echoes at row k, each from the pose of the row where its
        reading last changed (when the transducer fired), to its reading."""
        if not self.sonar:
            return []
        c, rows, spec = self.columns, self.rows[i], self.sonar_spec
        out = []
        for n, name in enumerate(self.sonar):
            reading = float(rows[k, c[name]])
            if spec is None or n >= len(spec.units) or not reading < spec.max_range:
                out.append(None)
                continue
            x, y, theta = rows[self.fired[i][k, n], 2:5]
            ux, uy, heading = spec.units[n]
            ox, oy, _ = G.compose((x, y, theta), (ux, uy, 0.0))
            a = theta + heading
            out.append([round(v, 3) for v in (ox, oy, ox + reading * math.cos(a),
                                               oy + reading * math.sin(a))])
        return out

    def frame(self, loop=None) -> dict:
        t = self.time_now()
        c = self.columns
        robots = []
        for i, (rows, k) in enumerate(zip(self.rows, self._at(t))):
            row = rows[k]
            with np.errstate(over="ignore"):         # an overflow is an inf: shown as null
                use = friction_use(*(np.array([row[c[f"{k}_{w}_N"]] for w in self.wheels])
                                     for k in ("T", "T0", "N")), self.mu)
            robots.append({
                "pose": [round(float(row[c[n]]), 4) for n in POSE],
                "odometry": [round(float(row[c[n]]), 4) for n in ODOMETRY],
                "odometry_origin": [round(float(v), 4) for v in self.origins[i][k]],
                "wheel_speeds": [float(row[c["right_m_s"]]), float(row[c["left_m_s"]])],
                "setpoints": [float(row[c["cmd_right_m_s"]]), float(row[c["cmd_left_m_s"]])],
                "torques": [float(row[c[n]]) for n in self.torques],
                "stall": [False, False], "laser": [], "collisions": 0,
                "sonar": [round(float(row[c[n]]), 3) for n in self.sonar],
                "sonar_beams": self._beams(i, k),
                "friction_use": [round(float(u), 3) if math.isfinite(u) else None
                                 for u in use],
            })
        return {"t": round(t, 3), "robots": robots, "replay": True}


def _fired(readings: np.ndarray) -> np.ndarray:
    """(rows, transducers): the row at or before each where the reading last changed
    (the log repeats a transducer's latest range until it fires again)."""
    index = np.arange(len(readings))[:, None]
    changed = np.vstack([np.ones((1, readings.shape[1]), dtype=bool),
                         readings[1:] != readings[:-1]]) if len(readings) else \
        np.zeros(readings.shape, dtype=bool)
    return np.maximum.accumulate(np.where(changed, index, 0), axis=0)


#: The characters of a block of plain numeric CSV rows.
_PLAIN = b"0123456789+-.eE \t,\r\n"


class _Log:
    """A run log read as CSV a block of lines at a time (the file is never whole in
    memory, and the numbers go straight into NumPy arrays, not lists of floats)."""

    def __init__(self, path):
        from ..files import bounded_line_blocks
        self.file = str(path)
        self._blocks = bounded_line_blocks(path, MAX_BYTES, "run log", MAX_LINE)
        self._pending: tuple[int, list[str]] | None = None
        self.header = self._header()

    def _header(self) -> tuple[str, ...]:
        for first, lines in self._blocks:
            for k, line in enumerate(lines):
                if first + k == 1:
                    line = line.removeprefix("\ufeff")    # a byte-order mark: no column
                fields = self._fields(line, first + k)
                if any(f.strip() for f in fields):
                    names = tuple(f.strip() for f in fields)
                    if len(names) > MAX_COLUMNS:
                        raise AppellError(f"{self.file}: line {first + k} (header): "
                                          f"{len(names)} columns, more than {MAX_COLUMNS}")
                    self.head_line = first + k
                    self._pending = (first + k + 1, lines[k + 1:])
                    return names
        raise AppellError(f"{self.file}: empty file; the run log needs a header line")

    def _fields(self, line: str, number: int) -> list[str]:
        if "\0" in line:
            raise AppellError(f"{self.file}: line {number}: a NUL character; the run log "
                              "must be CSV text")
        if '"' not in line:
            return line.split(",")
        try:
            return next(csv.reader([line]), [])
        except csv.Error as exc:
            raise AppellError(f"{self.file}: line {number}: not CSV ({exc})") from None

    def read(self, columns: list[str]) -> np.ndarray:
        """The columns ``columns`` of every row (R, C): finite numbers, |t| <= MAX_TIME."""
        names = self.header
        missing = [c for c in columns if c not in names]
        if missing:
            raise AppellError(             # the file's own names are not quoted: it may
                f"{self.file}: line {self.head_line} (header): missing column(s) "  # be any
                f"{', '.join(missing)} (the header has {len(names)} column"  # file
                f"{'s' if len(names) != 1 else ''}; is it a run log of `appell emulate "
                "--log`?)")

        twice = sorted({n for n in columns if names.count(n) > 1})
        if twice:
            raise AppellError(f"{self.file}: line {self.head_line} (header): column "
                              f"{twice[0]!r} appears twice")
        index = [names.index(c) for c in columns]
        parts, count = [], 0
        blocks = [self._pending] if self._pending else []
        for first, lines in (*blocks, *self._blocks):
            part = self._block(first, lines, index, columns)
            count += len(part)
            if count > MAX_ROWS:
                raise AppellError(f"{self.file}: more than the limit of {MAX_ROWS} rows")
            parts.append(part)
        data = np.concatenate([np.zeros((0, len(columns))), *parts])
        if not len(data):
            raise AppellError(f"{self.file}: 0 data rows; the run log needs at least 1")
        return data

    def _block(self, first: int, lines: list[str], index: list[int], columns) -> np.ndarray:
        """The rows of lines ``first``... : at once when they are plain numbers, else line
        by line (which names the line and column at fault)."""
        fast = _plain_block(lines, len(self.header), index)
        if fast is not None:
            return self._in_time(fast, first, None)
        rows, numbers = [], []
        for k, line in enumerate(lines):
            fields = self._fields(line, first + k)
            if not any(f.strip() for f in fields):
                continue                                  # a blank line
            for c, j in zip(columns, index):
                if j >= len(fields):
                    raise AppellError(f"{self.file}: line {first + k}: column {c!r} is "
                                      f"missing (the row has {len(fields)} fields)")
            rows.append([self._number(fields[j], first + k, c) for c, j in zip(columns, index)])
            numbers.append(first + k)
        return self._in_time(np.array(rows, dtype=float).reshape(-1, len(columns)), first,
                             numbers)

    def _number(self, text: str, line: int, column: str) -> float:
        s = text.strip()
        if len(s) <= 64 and NUMBER.fullmatch(s) and math.isfinite(float(s)):
            return float(s)
        try:
            finite = math.isfinite(float(s))
        except ValueError:
            finite = True
        what = "a number" if finite else "a finite number (NaN or infinity)"
        raise AppellError(f"{self.file}: line {line}, column {column!r}: not {what}")

    def _in_time(self, rows: np.ndarray, first: int, numbers) -> np.ndarray:
        far = np.flatnonzero(np.abs(rows[:, 0]) > MAX_TIME)
        if far.size:
            line = numbers[far[0]] if numbers is not None else first + far[0]   # 1 a line
            raise AppellError(f"{self.file}: line {line}, column 't': {rows[far[0], 0]:g} s "
                              f"is beyond the {MAX_TIME:g} s a run log may span")
        return rows


def _plain_block(lines: list[str], width: int, index: list[int]) -> np.ndarray | None:
    """The columns ``index`` of the lines, if every line is ``width`` finite plain numbers
    apart by commas (no blank line, no quote); else None."""
    if not lines:
        return np.zeros((0, len(index)))
    try:
        data = "\n".join(lines).encode("ascii")
    except UnicodeEncodeError:
        return None
    if data.translate(None, _PLAIN):
        return None
    commas = np.fromiter(map(methodcaller("count", ","), lines), dtype=np.int64,
                         count=len(lines))
    if np.any(commas != width - 1):
        return None
    with warnings.catch_warnings():         # a field that is not a number: read short
        warnings.simplefilter("ignore")
        values = np.fromstring(data.replace(b"\n", b","), dtype=float, sep=",")
    if values.size != len(lines) * width:
        return None
    rows = values.reshape(len(lines), width)[:, index]
    return rows if np.all(np.isfinite(rows)) else None
