"""A uniform grid over a map's walls and points: what lies near a place, at a cost that
does not grow with the map.

The plane is cut into square cells of ``CELL`` m.  Every wall is entered in each cell its
pieces of at most one cell's length touch (a piece's bounding box covers at most 2 x 2
cells; 3 x 3 with rounding), every point in the one cell it lies in; the entries are kept sorted by cell
(compressed rows: the cells' keys, where each cell's entries start, the entries).  A
query for a square around a place looks up only the cells of that square, so what it
examines depends on how many walls and points lie near the place, not on how many the
map holds.  Built once per map, in NumPy.

The grid returns candidates: every wall or point that *may* lie within the reach (a
superset); the callers' exact tests (:func:`appell.emulator.geometry.near`, the
distance to a point) decide, so a query through the grid gives exactly what the same
test over the whole map gives.
"""
from __future__ import annotations

import math

import numpy as np

CELL = 1.0      # m: a cell's side (a room's wall is a few cells long; a sonar sees ~10)
PAD = 1e-7      # m: a wall piece's box is widened by this (far above rounding at 10 km)


class _Buckets:
    """Ids entered under integer cells (ix, iy), kept sorted by cell."""

    def __init__(self, ix: np.ndarray, iy: np.ndarray, ids: np.ndarray, span: int):
        self.span = span                            # iy lies in [0, span)
        keys = ix.astype(np.int64) * span + iy
        order = np.lexsort((ids, keys))
        keys, ids = keys[order], ids[order]
        if len(keys):                               # a wall entered twice in one cell: once
            keep = np.ones(len(keys), dtype=bool)
            keep[1:] = (keys[1:] != keys[:-1]) | (ids[1:] != ids[:-1])
            keys, ids = keys[keep], ids[keep]
        self.cells, starts = np.unique(keys, return_index=True)
        self.starts = np.append(starts, len(keys)).astype(np.int64)
        self.ids = ids.astype(np.int32 if len(ids) < 2**31 else np.int64)

    def gather(self, ix0: int, ix1: int, iy0: int, iy1: int) -> np.ndarray:
        """The ids entered in the cells [ix0, ix1] x [iy0, iy1] (an id once per cell)."""
        if ix1 < ix0 or iy1 < iy0 or not len(self.cells):
            return self.ids[:0]
        gx, gy = np.meshgrid(np.arange(ix0, ix1 + 1, dtype=np.int64),
                             np.arange(iy0, iy1 + 1, dtype=np.int64), indexing="ij")
        wanted = (gx * self.span + gy).ravel()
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
        self._points = _Buckets(ix, iy, np.arange(len(self.points)), int(self.size[1]))

    def _cell_of(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c = np.floor((xy - self.origin) / self.cell).astype(np.int64)
        c = np.clip(c, 0, self.size - 1)                    # the top edge: the last cell
        return c[:, 0], c[:, 1]

    def _wall_buckets(self) -> _Buckets:
        """Each wall cut into pieces of at most one cell; each piece entered in the cells
        its bounding box covers (at most 2 x 2)."""
        s = self.segments
        length = np.hypot(s[:, 2] - s[:, 0], s[:, 3] - s[:, 1])
        pieces = np.maximum(1, np.ceil(length / self.cell)).astype(np.int64)
        wall = np.repeat(np.arange(len(s)), pieces)
        first = np.repeat(np.cumsum(pieces) - pieces, pieces)
        k = np.arange(len(wall)) - first                     # piece k of its wall
        n = pieces[wall]
        a, b = s[wall, :2], s[wall, 2:]
        p = a + (b - a) * (k / n)[:, None]
        q = a + (b - a) * ((k + 1) / n)[:, None]
        # padded: rounding in p and q must not leave out a cell the wall touches
        lo_x, lo_y = self._cell_of(np.minimum(p, q) - PAD)
        hi_x, hi_y = self._cell_of(np.maximum(p, q) + PAD)
        ix, iy, ids = [], [], []
        for dx in (0, 1, 2):
            for dy in (0, 1, 2):
                keep = (lo_x + dx <= hi_x) & (lo_y + dy <= hi_y)
                ix.append(lo_x[keep] + dx)
                iy.append(lo_y[keep] + dy)
                ids.append(wall[keep])
        return _Buckets(np.concatenate(ix), np.concatenate(iy), np.concatenate(ids),
                        int(self.size[1]))

    def _box(self, center, reach: float) -> tuple[int, int, int, int]:
        """The cells of the square of half-side ``reach`` around ``center``, clipped to the
        grid (empty when the square misses it)."""
        lo = np.floor((np.asarray(center, float) - reach - self.origin) / self.cell)
        hi = np.floor((np.asarray(center, float) + reach - self.origin) / self.cell)
        lo = np.maximum(lo, 0)
        hi = np.minimum(hi, self.size - 1)
        return int(lo[0]), int(hi[0]), int(lo[1]), int(hi[1])

    def _query(self, buckets: _Buckets, items: np.ndarray, center, reach: float):
        if not len(items):
            return items
        if not math.isfinite(reach) or not np.all(np.isfinite(center)):
            ids = np.arange(len(items))
        else:
            ids = buckets.gather(*self._box(center, reach))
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
