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

import math
import re
import shlex
from dataclasses import dataclass

import numpy as np

from ..errors import AppellError
from ..tables import decode_utf8, read_bounded

MAX_MAP_BYTES = 64 << 20           # 64 MiB
MAX_LINE_CHARS = 4096
MAX_SEGMENTS = 1_000_000
MAX_POINTS = 2_000_000
MAX_CAIRNS = 100_000
MAX_COORDINATE_MM = 10_000_000     # 10 km: a building, not a planet
HEADERS = ("2D-Map", "2D-Map-Ex", "2D-Map-Ex2", "2D-Map-Ex3", "2D-Map-Ex4")
_INTEGER = re.compile(r"-?[0-9]{1,9}")
_KEYWORD = re.compile(r"([A-Za-z][A-Za-z0-9_]*):(.*)")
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


def _integers(words: list[str], count: int, file: str, line: int, what: str) -> list[int]:
    if len(words) != count:
        _fail(file, line, f"a {what} is {count} integers (mm), got {len(words)} fields")
    out = []
    for w in words:
        if not _INTEGER.fullmatch(w):
            _fail(file, line, f"{w[:40]!r} is not an integer (mm)")
        v = int(w)
        if abs(v) > MAX_COORDINATE_MM:
            _fail(file, line, f"{v} mm is beyond the {MAX_COORDINATE_MM // 1_000_000} km "
                  "a map may span")
        out.append(v)
    return out


def _number(word: str, file: str, line: int, what: str) -> float:
    try:
        v = float(word) if len(word) <= 32 else math.nan
    except ValueError:
        _fail(file, line, f"the Cairn's {what} {word[:40]!r} is not a number")
    if not math.isfinite(v) or abs(v) > MAX_COORDINATE_MM:
        _fail(file, line, f"the Cairn's {what} {word[:40]!r} is not a finite number within "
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
        _fail(file, line, f"{kind[:40]!r} is not a Cairn type")
    x, y, th = (_number(w, file, line, n) for w, n in zip(words[1:4], ("x", "y", "heading")))
    points: tuple[float, ...] = ()
    if len(words) >= 11:
        points = tuple(_number(w, file, line, "point") / 1000 for w in words[7:11])
    label = words[6][:200]
    return Cairn(kind, x / 1000, y / 1000, math.radians(th), label, points)


def parse_map(text: str, file: str = "<map>") -> WorldMap:
    """A WorldMap from the text of an ARIA .map file (AppellError naming the line)."""
    lines = text.splitlines()
    first = lines[0].strip() if lines else ""
    if first not in HEADERS:
        _fail(file, 1, f"an ARIA map starts with '2D-Map', not {first[:40]!r}")
    segments: list[list[int]] = []
    points: list[list[int]] = []
    cairns: list[Cairn] = []
    resolution = 20
    section = None
    for number, raw in enumerate(lines[1:], start=2):
        if len(raw) > MAX_LINE_CHARS:
            _fail(file, number, f"longer than {MAX_LINE_CHARS} characters")
        s = raw.strip()
        if not s:
            continue
        if s in ("LINES", "DATA") or re.fullmatch(r"[A-Za-z0-9]+_(LINES|DATA)", s):
            section = s                        # a sensor's own section (-Ex maps): skipped
            continue
        if section is None:                    # the header: keywords
            match = _KEYWORD.fullmatch(s)
            if not match:
                _fail(file, number, f"{s[:40]!r} is not a 'Keyword: values' header line")
            key, rest = match.group(1), match.group(2)
            if key == "Cairn":
                if len(cairns) >= MAX_CAIRNS:
                    _fail(file, number, f"more than {MAX_CAIRNS} Cairn objects")
                cairns.append(_cairn(rest, file, number))
            elif key == "Resolution":
                (resolution,) = _integers(rest.split(), 1, file, number, "resolution")
                if resolution <= 0:
                    _fail(file, number, "the resolution must be a positive number of mm")
            continue
        if section == "LINES":
            if len(segments) >= MAX_SEGMENTS:
                _fail(file, number, f"more than {MAX_SEGMENTS} lines")
            segments.append(_integers(s.split(), 4, file, number, "line"))
        elif section == "DATA":
            if len(points) >= MAX_POINTS:
                _fail(file, number, f"more than {MAX_POINTS} points")
            points.append(_integers(s.split(), 2, file, number, "point"))
    return WorldMap(file, np.array(segments, dtype=float).reshape(-1, 4) / 1000,
                    np.array(points, dtype=float).reshape(-1, 2) / 1000, tuple(cairns),
                    resolution / 1000)


def load_map(path) -> WorldMap:
    """Read an ARIA map: a file (a regular file of at most 64 MiB, UTF-8) or the name of a
    map shipped with appell (``corridor``, ``office``, ``obstacles``)."""
    path = str(path)
    if path in SHIPPED:
        from importlib import resources
        return parse_map((resources.files("appell.emulator") / "maps" / f"{path}.map")
                         .read_text(encoding="utf-8"), f"{path}.map")
    data = read_bounded(path, MAX_MAP_BYTES, "map")
    return parse_map(decode_utf8(data, path), path)


#: The maps shipped in the package, by name.
SHIPPED = ("corridor", "office", "obstacles")
