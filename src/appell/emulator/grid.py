"""A uniform grid over a map's walls and points: what lies near a place, at a cost that
does not grow with the map.

The plane is cut into square cells of ``CELL`` m.  Every wall is entered in each cell its
pieces of at most one cell's length touch (a piece's bounding box covers at most 2 x 2
cells; 3 x 3 with rounding), every point in the one cell it lies in; the entries are
kept sorted by cell (compressed rows: the cells' keys, where each cell's entries start,
the entries).  A query for a square around a place looks up only the cells of that
square, so what it examines depends on how many walls and points lie near the place,
not on how many the map holds.  Built once per map, in NumPy.

The grid returns candidates: every wall or point that *may* lie within the reach (a
superset); the callers' exact tests (:func:`appell.emulator.geometry.near`, the
distance to a point) decide, so a query through the grid gives exactly what the same
test over the whole map gives.
"""
from __future__ import annotations

import math

import numpy as np

CELL = 1.0      # m: a cell's side (a room's wall is a few cells long; a sonar sees ~10)
WALL_BATCH = 1 << 16   # walls cut into pieces at a time
PAD = 1e-7      # m: a wall piece's box is widened by this (far above rounding at 10 km)


def _distinct(values: np.ndarray) -> np.ndarray:
    """The values sorted, each once (a sort, not NumPy's hashing unique: faster here)."""
    values = np.sort(values)
    keep = np.ones(len(values), dtype=bool)
    keep[1:] = values[1:] != values[:-1]
    return values[keep]


class _Buckets:
    """Ids entered under cells (integer keys), kept sorted by cell."""

    def __init__(self, keys: np.ndarray, ids: np.ndarray, count: int):
        # one int64 per entry, sorted: by cell, then id; an id entered twice in a cell once
        entries = _distinct(keys.astype(np.int64) * max(count, 1) + ids)
        keys, ids = np.divmod(entries, max(count, 1))
        new = np.ones(len(keys), dtype=bool)
        new[1:] = keys[1:] != keys[:-1]
        self.cells = keys[new]
        self.starts = np.append(np.flatnonzero(new), len(keys)).astype(np.int64)
        self.ids = ids.astype(np.int32 if count < 2**31 else np.int64)

    def gather(self, wanted: np.ndarray) -> np.ndarray:
        """The ids entered in the cells ``wanted`` (keys; an id once per cell)."""
        if not len(wanted) or not len(self.cells):
            return self.ids[:0]
        k = np.searchsorted(self.cells, wanted)
        k = k[(k < len(self.cells)) & (self.cells[np.minimum(k, len(self.cells) - 1)]
                                       == wanted)]
        lo, hi = self.starts[k], self.starts[k + 1]
        counts = hi - lo
        total = int(counts.sum())
        if not total:
            return self.ids[:0]
        # the entries lo[c] .. hi[c] of every cell c, in one array
        offsets = np.repeat(lo - np.concatenate([[0], np.cumsum(counts)[:-1]]), counts)
        return self.ids[np.arange(total) + offsets]


class Grid:
    """The walls (L, 4) and points (P, 2) of a map, indexed by cell.

    ``examined`` counts the candidates the queries have returned so far (a work count:
    what the exact tests downstream examine)."""

    def __init__(self, segments: np.ndarray, points: np.ndarray, cell: float = CELL):
        self.segments = np.asarray(segments, dtype=float).reshape(-1, 4)
        self.points = np.asarray(points, dtype=float).reshape(-1, 2)
        self.cell = float(cell)
        xy = np.concatenate([self.segments.reshape(-1, 2), self.points])
        self.origin = xy.min(axis=0) if len(xy) else np.zeros(2)
        top = xy.max(axis=0) if len(xy) else np.zeros(2)
        self.size = (np.floor((top - self.origin) / self.cell).astype(np.int64) + 1)
        self.examined = 0
        self._walls = self._wall_buckets()
        ix, iy = self._cell_of(self.points)
        self._points = _Buckets(self._key(ix, iy), np.arange(len(self.points)),
                                len(self.points))

    def _key(self, ix: np.ndarray, iy: np.ndarray) -> np.ndarray:
        return ix.astype(np.int64) * int(self.size[1]) + iy

    def _cell_of(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c = np.floor((xy - self.origin) / self.cell).astype(np.int64)
        c = np.clip(c, 0, self.size - 1)                    # the top edge: the last cell
        return c[:, 0], c[:, 1]

    def _wall_buckets(self) -> _Buckets:
        """Each wall cut into pieces of at most one cell; each piece entered in the cells
        its bounding box covers (at most 2 x 2; 3 x 3 with rounding).  A batch of walls at
        a time, so that the pieces of a big map are never all in memory at once."""
        keys, ids = [], []
        for start in range(0, len(self.segments), WALL_BATCH):
            k, i = self._wall_entries(self.segments[start:start + WALL_BATCH])
            keys.append(k)
            ids.append(i + start)
        if not keys:
            return _Buckets(np.zeros(0, np.int64), np.zeros(0, np.int64), 0)
        return _Buckets(np.concatenate(keys), np.concatenate(ids), len(self.segments))

    def _wall_entries(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(cell keys, wall ids) of the walls ``s`` (ids from 0)."""
        length = np.hypot(s[:, 2] - s[:, 0], s[:, 3] - s[:, 1])
        pieces = np.maximum(1, np.ceil(length / self.cell)).astype(np.int64)
        wall = np.repeat(np.arange(len(s)), pieces)
        k = np.arange(len(wall)) - np.repeat(np.cumsum(pieces) - pieces, pieces)
        n = pieces[wall]
        a, e = s[wall, :2], s[wall, 2:] - s[wall, :2]
        p = a + e * (k / n)[:, None]
        q = a + e * ((k + 1) / n)[:, None]
        # padded: rounding in p and q must not leave out a cell the wall touches
        lo_x, lo_y = self._cell_of(np.minimum(p, q) - PAD)
        hi_x, hi_y = self._cell_of(np.maximum(p, q) + PAD)
        keys, ids = [], []
        for dx in (0, 1, 2):
            for dy in (0, 1, 2):
                keep = (lo_x + dx <= hi_x) & (lo_y + dy <= hi_y)
                keys.append(self._key(lo_x[keep] + dx, lo_y[keep] + dy))
                ids.append(wall[keep])
        return np.concatenate(keys), np.concatenate(ids)

    def _box(self, buckets: _Buckets, center, reach: float) -> np.ndarray:
        """The keys of the cells of the square of half-side ``reach`` around ``center``,
        clipped to the grid (none when the square misses it); of the cells that hold
        something, when those are fewer (a very long reach)."""
        lo = np.floor((np.asarray(center, float) - reach - self.origin) / self.cell)
        hi = np.floor((np.asarray(center, float) + reach - self.origin) / self.cell)
        lo = np.maximum(lo, 0).astype(np.int64)
        hi = np.minimum(hi, self.size - 1).astype(np.int64)
        if np.any(hi < lo):
            return np.zeros(0, dtype=np.int64)
        if np.prod(hi - lo + 1) > len(buckets.cells):
            ix, iy = np.divmod(buckets.cells, int(self.size[1]))
            return buckets.cells[(ix >= lo[0]) & (ix <= hi[0]) & (iy >= lo[1]) & (iy <= hi[1])]
        gx, gy = np.meshgrid(np.arange(lo[0], hi[0] + 1), np.arange(lo[1], hi[1] + 1),
                             indexing="ij")
        return self._key(gx.ravel(), gy.ravel())

    def _query(self, buckets: _Buckets, items: np.ndarray, center, reach: float):
        if not len(items) or not np.all(np.isfinite(center)) or math.isnan(reach):
            return items[:0]                # nothing is near a place that is not one
        if math.isinf(reach):
            ids = np.arange(len(items))
        else:
            ids = buckets.gather(self._box(buckets, center, reach))
            if buckets is self._walls:
                ids = np.unique(ids)                         # a wall spans several cells
        self.examined += len(ids)
        return items[ids]

    def segments_near(self, center, reach: float) -> np.ndarray:
        """Every wall that may come within ``reach`` of ``center`` (the others cannot)."""
        return self._query(self._walls, self.segments, center, reach)

    def points_near(self, center, reach: float) -> np.ndarray:
        """Every point that may lie within ``reach`` of ``center`` (the others cannot)."""
        return self._query(self._points, self.points, center, reach)
