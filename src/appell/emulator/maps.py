"""ARIA's 2D map format (``.map``), read into SI: the walls of the emulated world.

The facts this reader relies on (ARIA's ArMap and MobileSim's map loader; written
out in docs/emulator-world.md):

* line 1 is ``2D-Map`` (or ``2D-Map-Ex``, ``-Ex2`` ... ``-Ex4``);
* then header lines ``Keyword: values`` (MinPos, MaxPos, NumPoints, LineMinPos,
  LineMaxPos, NumLines, Resolution, MapInfo, Cairn, ...), blank lines ignored;
* a line ``LINES`` starts the wall segments, one ``x1 y1 x2 y2`` per line; a line
  ``DATA`` starts the obstacle points, one ``x y`` per line; integers, mm;
* ``Cairn: Type x y th "internal" icon "label" [x1 y1 x2 y2] ["description"]``: x, y in
  mm, th in degrees (numbers, not only integers); ForbiddenLine and ForbiddenArea carry
  their end points or corners in x1 y1 x2 y2.

Physical (seen by sonar and laser, collided with): the LINES and the DATA points.
Not physical: every Cairn (RobotHome and Dock give start poses; ForbiddenLine and
ForbiddenArea, Goal, ... are kept for the view).  The header's counts and bounds are
not trusted (ARIA's own advice): bounds are computed from the data.
"""
from __future__ import annotations

import io
import math
import re
import shlex
from dataclasses import dataclass

import numpy as np

from ..errors import AppellError

MAX_MAP_BYTES = 64 << 20           # 64 MiB
MAX_LINE_CHARS = 4096
MAX_SEGMENTS = 1_000_000
MAX_POINTS = 2_000_000
MAX_CAIRNS = 100_000
MAX_COORDINATE_MM = 10_000_000     # 10 km: a building, not a planet
MAX_WALL_LENGTH_MM = 2_000_000_000  # 2000 km of walls in all (the grid's entries)
#: lines of a file, blank ones included (a file of nothing but line ends is refused early)
MAX_MAP_LINES = 2 * (MAX_SEGMENTS + MAX_POINTS + MAX_CAIRNS)
_MOST = {"LINES": MAX_SEGMENTS, "DATA": MAX_POINTS}
BLOCK_LINES = 1 << 14     # the rows of LINES and DATA are read this many lines at a time
HEADERS = ("2D-Map", "2D-Map-Ex", "2D-Map-Ex2", "2D-Map-Ex3", "2D-Map-Ex4")
_INTEGER = re.compile(r"-?[0-9]{1,9}")
_KEYWORD = re.compile(r"([A-Za-z][A-Za-z0-9_]*):(.*)")
_SECTION = re.compile(r"[A-Za-z0-9]+_(LINES|DATA)")
#: The Cairn types whose pose is a start pose, in order of preference.
START_TYPES = ("RobotHome", "Dock")


@dataclass(frozen=True)
class Cairn:
    """A map object: type, pose (m, m, rad), label and, for lines and areas, the two
    points x1 y1 x2 y2 (m)."""
    kind: str
    x: float
    y: float
    theta: float
    label: str
    points: tuple[float, ...] = ()


@dataclass(frozen=True)
class WorldMap:
    """The walls (segments ``lines`` (L, 4): x1 y1 x2 y2, m), obstacle points (P, 2), m,
    and the map objects of an ARIA map."""
    file: str
    lines: np.ndarray
    points: np.ndarray
    cairns: tuple[Cairn, ...]
    resolution: float = 0.02

    def starts(self) -> list[tuple[float, float, float]]:
        """The start poses: every RobotHome, else every Dock, else the origin."""
        for kind in START_TYPES:
            poses = [(c.x, c.y, c.theta) for c in self.cairns if c.kind == kind]
            if poses:
                return poses
        return [(0.0, 0.0, 0.0)]

    def bounds(self) -> tuple[float, float, float, float]:
        """(x_min, y_min, x_max, y_max) of the walls and points (m); zeros if empty."""
        xy = np.concatenate([self.lines.reshape(-1, 2), self.points])
        if not len(xy):
            return 0.0, 0.0, 0.0, 0.0
        lo, hi = xy.min(axis=0), xy.max(axis=0)
        return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])


def empty_map() -> WorldMap:
    """A world without walls."""
    return WorldMap("<no map>", np.zeros((0, 4)), np.zeros((0, 2)), ())


def _fail(file: str, line: int, reason: str):
    raise AppellError(f"{file}: line {line}: {reason}")


def _token(word: str) -> str:
    """A short offending field of a map, escaped, for a message."""
    return repr(word[:20]) + ("..." if len(word) > 20 else "")


def _integers(words: list[str], count: int, file: str, line: int, what: str) -> list[int]:
    if len(words) != count:
        _fail(file, line, f"a {what} is {count} integers (mm), got {len(words)} fields")
    out = []
    for w in words:
        if not _INTEGER.fullmatch(w):
            _fail(file, line, f"{_token(w)} is not an integer (mm)")
        out.append(_coordinate(int(w), file, line))
    return out


def _coordinate(v: int, file: str, line: int) -> int:
    if abs(v) > MAX_COORDINATE_MM:
        _fail(file, line, f"{v} mm is beyond the {MAX_COORDINATE_MM // 1_000_000} km "
              "a map may span")
    return v


def _number(word: str, file: str, line: int, what: str) -> float:
    try:
        v = float(word) if len(word) <= 32 else math.nan
    except ValueError:
        _fail(file, line, f"the Cairn's {what} {_token(word)} is not a number")
    if not math.isfinite(v) or abs(v) > MAX_COORDINATE_MM:
        _fail(file, line, f"the Cairn's {what} {_token(word)} is not a finite number within "
              f"{MAX_COORDINATE_MM // 1_000_000} km")
    return v


def _cairn(rest: str, file: str, line: int) -> Cairn:
    try:
        words = shlex.split(rest, posix=True)       # quoted names; nothing is evaluated
    except ValueError as exc:
        _fail(file, line, f"a Cairn that cannot be split into fields ({exc})")
    if len(words) < 7:
        _fail(file, line, "a Cairn needs at least: Type x y th \"name\" icon \"label\"")
    kind = words[0]
    if not re.fullmatch(r"[A-Za-z][A-Za-z0-9_.]{0,63}", kind):
        _fail(file, line, f"{_token(kind)} is not a Cairn type")
    x, y, th = (_number(w, file, line, n) for w, n in zip(words[1:4], ("x", "y", "heading")))
    points: tuple[float, ...] = ()
    if len(words) >= 11:
        points = tuple(_number(w, file, line, "point") / 1000 for w in words[7:11])
    label = words[6][:200]
    return Cairn(kind, x / 1000, y / 1000, math.radians(th), label, points)


class _Reader:
    """An ARIA map read line by line: the walls and points kept as integer arrays (8 bytes
    a coordinate), not as Python lists.  The rows of LINES and DATA are gathered in blocks
    and a block of plain rows is checked and converted at once (NumPy); a block with
    anything else in it is read again line by line, which names the line at fault."""

    def __init__(self, file: str):
        self.file = file
        self.rows: dict[str, list[np.ndarray]] = {"LINES": [], "DATA": []}
        self.count = {"LINES": 0, "DATA": 0}
        self.cairns: list[Cairn] = []
        self.resolution = 20
        self.section = None
        self._block: list[str] | None = None      # in LINES or DATA: the lines gathered
        self._first = 0                           # the number of the block's first line
        self._slow: dict[str, list[int]] = {"LINES": [], "DATA": []}   # read one by one

    def header(self, text: str) -> None:
        if text.strip() not in HEADERS:       # the line itself is not quoted: it may be
            _fail(self.file, 1, "not an ARIA map: an ARIA map starts with a line '2D-Map' "
                  "(or '2D-Map-Ex' to '2D-Map-Ex4')")          # any file's first line

    def lines(self, first: int, lines: list[str]) -> None:
        """Lines ``first``, ``first + 1``, ... of the map (the header's line 1 excluded)."""
        if self._block is not None:         # LINES or DATA: gathered, read in blocks
            if not self._block:
                self._first = first
            self._block.extend(lines)
            if len(self._block) >= BLOCK_LINES:
                self.flush()
            return
        for k, raw in enumerate(lines):
            self._one(first + k, raw)
            if self._block is not None:     # LINES or DATA began: the rest in blocks
                self.lines(first + k + 1, lines[k + 1:])
                return

    def flush(self) -> None:
        """Read the lines gathered: at once if they are plain rows, else one by one."""
        block, first = self._block, self._first
        if not block:
            return
        self._block = []
        width = 4 if self.section == "LINES" else 2
        rows = _plain_rows(block, width)
        if (rows is not None and self.count[self.section] + len(rows) <= _MOST[self.section]
                and first + len(block) <= MAX_MAP_LINES
                and not np.any(np.abs(rows) > MAX_COORDINATE_MM)):
            self.rows[self.section].append(rows)
            self.count[self.section] += len(rows)
            return
        for k, raw in enumerate(block):
            self._one(first + k, raw)
        for name, width in (("LINES", 4), ("DATA", 2)):
            if self._slow[name]:
                self.rows[name].append(np.array(self._slow[name], dtype=np.int64)
                                       .reshape(-1, width))
                self._slow[name] = []

    def _one(self, number: int, raw: str) -> None:
        file = self.file
        if number > MAX_MAP_LINES:
            _fail(file, number, f"more than {MAX_MAP_LINES} lines (a map holds at most "
                  f"{MAX_SEGMENTS} walls, {MAX_POINTS} points and {MAX_CAIRNS} Cairns)")
        if len(raw) > MAX_LINE_CHARS:
            _fail(file, number, f"longer than {MAX_LINE_CHARS} characters")
        s = raw.strip()
        if not s:
            return
        if s in ("LINES", "DATA") or _SECTION.fullmatch(s):
            self.section = s                   # a sensor's own section (-Ex maps): skipped
            self._block = [] if s in ("LINES", "DATA") else None
        elif self.section is None:             # the header: keywords
            self._keyword(number, s)
        elif self.section == "LINES":
            self._add(number, _integers(s.split(), 4, file, number, "line"))
        elif self.section == "DATA":
            self._add(number, _integers(s.split(), 2, file, number, "point"))

    def _add(self, number: int, values: list[int]) -> None:
        if self.count[self.section] >= _MOST[self.section]:
            _fail(self.file, number, f"more than {_MOST[self.section]} "
                  f"{'lines (walls)' if self.section == 'LINES' else 'points'}, more than "
                  "the emulator carries (docs/emulator-world.md)")
        self._slow[self.section].extend(values)
        self.count[self.section] += 1

    def _keyword(self, number: int, s: str) -> None:
        file = self.file
        match = _KEYWORD.fullmatch(s)
        if not match:
            _fail(file, number, "not a 'Keyword: values' header line, nor LINES or DATA")
        key, rest = match.group(1), match.group(2)
        if key == "Cairn":
            if len(self.cairns) >= MAX_CAIRNS:
                _fail(file, number, f"more than {MAX_CAIRNS} Cairn objects")
            self.cairns.append(_cairn(rest, file, number))
        elif key == "Resolution":
            (self.resolution,) = _integers(rest.split(), 1, file, number, "resolution")
            if self.resolution <= 0:
                _fail(file, number, "the resolution must be a positive number of mm")

    def _section(self, name: str, width: int) -> np.ndarray:
        """A section's rows (R, width), mm."""
        return np.concatenate([np.zeros((0, width), dtype=np.int64), *self.rows[name]])

    def world_map(self) -> WorldMap:
        if self._block is not None:
            self.flush()
        lines = _distinct_walls(self._section("LINES", 4))
        points = self._section("DATA", 2)
        points = points[_first_of_each(_packed(points[:, 0], points[:, 1]))]
        length = float(np.hypot(lines[:, 2] - lines[:, 0], lines[:, 3] - lines[:, 1]).sum())
        if length > MAX_WALL_LENGTH_MM:
            raise AppellError(f"{self.file}: the walls are {length / 1e6:.0f} km long in all, "
                              f"more than the {MAX_WALL_LENGTH_MM // 1_000_000} km the "
                              "emulator indexes")
        return WorldMap(self.file, lines / 1000, points / 1000, tuple(self.cairns),
                        self.resolution / 1000)


_PLAIN = b"0123456789- \t\n"


def _plain_rows(block: list[str], width: int) -> np.ndarray | None:
    """The lines as rows of ``width`` integers (R, width) (blank lines skipped), if every
    line is blank or ``width`` integers -?[0-9]{1,9} apart by spaces or tabs; else None."""
    try:
        data = "\n".join(block).encode("ascii") + b"\n"
    except UnicodeEncodeError:
        return None
    if data.translate(None, _PLAIN) or max(map(len, block)) > MAX_LINE_CHARS:
        return None
    a = np.frombuffer(data, dtype=np.uint8)
    gap = (a == 32) | (a == 9) | (a == 10)
    start = ~gap & np.concatenate([[True], gap[:-1]])
    end = ~gap & np.append(gap[1:], True)
    minus = a == 45
    starts, ends = np.flatnonzero(start), np.flatnonzero(end)
    digits = ends - starts + 1 - minus[starts]
    if (np.any(minus & ~start) or np.any(digits < 1) or np.any(digits > 9)):
        return None
    line_of = np.cumsum(a == 10, dtype=np.int32)
    per_line = np.bincount(line_of[starts], minlength=len(block) + 1)
    if np.any((per_line != 0) & (per_line != width)):
        return None
    return np.fromstring(data, dtype=np.int64, sep=" ").reshape(-1, width)


def _packed(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """One int64 for a point (x, y) in mm within the coordinate bound."""
    return (x + _HALF) * (2 * _HALF) + (y + _HALF)


_HALF = 1 << 24                                 # above MAX_COORDINATE_MM


def _first_of_each(*keys: np.ndarray) -> np.ndarray:
    """The indices of the rows whose keys have not come before, in order."""
    if len(keys) == 1:
        return np.sort(np.unique(keys[0], return_index=True)[1])     # the first of each
    order = np.lexsort(keys[::-1])             # stable: the first of equal rows first
    new = np.ones(len(order), dtype=bool)
    if len(order):
        new[1:] = np.any([k[order][1:] != k[order][:-1] for k in keys], axis=0)
    return np.sort(order[new])


def _distinct_walls(rows: np.ndarray) -> np.ndarray:
    """The walls without repeats (a wall drawn twice, either way round, once) and without
    walls of zero length (they have no side to meet), in the order they came."""
    a, b = _packed(rows[:, 0], rows[:, 1]), _packed(rows[:, 2], rows[:, 3])
    long = a != b
    rows, a, b = rows[long], a[long], b[long]
    return rows[_first_of_each(np.minimum(a, b), np.maximum(a, b))]


def _read(blocks, file: str) -> WorldMap:
    """The map of ``blocks``: pairs (number of the first line, lines)."""
    reader = _Reader(file)
    started = False
    for first, lines in blocks:
        if not started and lines:
            reader.header(lines[0])
            first, lines, started = first + 1, lines[1:], True
        reader.lines(first, lines)
    if not started:
        reader.header("")
    return reader.world_map()


def parse_map(text: str, file: str = "<map>") -> WorldMap:
    """A WorldMap from the text of an ARIA .map file (AppellError naming the line)."""
    lines = io.StringIO(text, newline=None).read().split("\n")   # \r\n and \r read as \n
    if not lines[-1]:
        lines.pop()
    return _read([(1, lines)], file)


def load_map(path) -> WorldMap:
    """Read an ARIA map: a file (a regular file of at most 64 MiB, UTF-8, read a block of
    lines at a time) or the name of a map shipped with appell (``corridor``, ``office``,
    ``obstacles``)."""
    path = str(path)
    if path in SHIPPED:
        from importlib import resources
        return parse_map((resources.files("appell.emulator") / "maps" / f"{path}.map")
                         .read_text(encoding="utf-8"), f"{path}.map")
    from pathlib import Path

    from ..files import bounded_line_blocks
    if not Path(path).exists():
        from ..escaping import plain_text
        raise AppellError(f"--map {plain_text(path[:80])}: no such map file, and not a shipped "
                          f"map ({', '.join(SHIPPED)})")
    return _read(bounded_line_blocks(path, MAX_MAP_BYTES, "map", MAX_LINE_CHARS), path)


#: The maps shipped in the package, by name.
SHIPPED = ("corridor", "office", "obstacles")
