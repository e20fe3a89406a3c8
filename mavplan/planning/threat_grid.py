"""A uniform grid of the threat sites, for culling inside numba kernels.

The threats are binned into square cells (cells column by column: cell ``ix * ny + iy``), so
that the threats of one column's cells ``iy0 .. iy1`` are one contiguous run of
``members[cell_start[ix * ny + iy0] : cell_start[ix * ny + iy1 + 1]]``. A segment's query walks
the columns its reach crosses and, in each, only the rows its reach spans there: the threats
within ``reach`` of a segment of length L are found by testing about
``density * (L + 2 reach + cell) * (2 reach + cell)`` of them, with no (segment, threat) pair
list in memory. Which threats matter is still decided threat by threat (each one's own culling
radius); the grid only chooses which are tested.

Pure: numpy and numba. Units: km.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

#: At most this many cells per axis (a field a few threats spread over a huge area).
MAX_CELLS_PER_AXIS = 4096


@dataclass(frozen=True)
class ThreatGrid:
    """Cells of ``cell_km`` from (``x0_km``, ``y0_km``), ``nx`` by ``ny``; ``members`` the threat
    ids by cell (increasing id within a cell), ``cell_start`` ((nx * ny + 1,)) where each cell's
    run begins; ``reach_km`` the largest culling radius of the threats."""

    x0_km: float
    y0_km: float
    cell_km: float
    nx: int
    ny: int
    cell_start: np.ndarray
    members: np.ndarray
    reach_km: float

    @classmethod
    def build(cls, xy_km: np.ndarray, rcut_km: np.ndarray) -> ThreatGrid:
        """Grid of the sites ``xy_km`` ((n, 2)) with culling radii ``rcut_km`` ((n,)).

        The cell is half the largest culling radius, or larger where the threats are sparse
        (about one threat per cell at the least), and never so small that an axis has more than
        :data:`MAX_CELLS_PER_AXIS` cells."""
        xy = np.asarray(xy_km, dtype=float).reshape(-1, 2)
        n = len(xy)
        if n == 0:
            return cls(0.0, 0.0, 1.0, 1, 1, np.zeros(2, dtype=np.int64), np.zeros(0, dtype=np.int64), 0.0)
        lo = xy.min(axis=0)
        span = xy.max(axis=0) - lo
        reach = float(np.max(rcut_km))
        sparse = float(np.sqrt(max(span[0], 1e-9) * max(span[1], 1e-9) / n))
        cell = max(0.5 * reach, sparse, float(span.max()) / MAX_CELLS_PER_AXIS, 1e-6)
        nx, ny = (np.floor(span / cell).astype(np.int64) + 1).tolist()
        ix = np.minimum(((xy[:, 0] - lo[0]) / cell).astype(np.int64), nx - 1)
        iy = np.minimum(((xy[:, 1] - lo[1]) / cell).astype(np.int64), ny - 1)
        cid = ix * ny + iy
        members = np.argsort(cid, kind="stable").astype(np.int64)
        cell_start = np.zeros(nx * ny + 1, dtype=np.int64)
        np.cumsum(np.bincount(cid, minlength=nx * ny), out=cell_start[1:])
        return cls(float(lo[0]), float(lo[1]), float(cell), int(nx), int(ny), cell_start, members, reach)

    def args(self) -> tuple:
        """The grid as the kernels take it: (x0, y0, cell, nx, ny, cell_start, members)."""
        return (self.x0_km, self.y0_km, self.cell_km, self.nx, self.ny, self.cell_start, self.members)


@numba.njit(cache=True)
def column_runs(ax, ay, bx, by, reach, x0, y0, cell, nx, ny, cell_start, out):
    """The runs of ``members`` (one per grid column) holding every threat within ``reach`` of
    the segment a -> b: writes (begin, end) pairs into ``out`` ((nx, 2)), returns their count."""
    k = 0
    if not (np.isfinite(ax) and np.isfinite(ay) and np.isfinite(bx) and np.isfinite(by)):
        return 0
    xmin = min(ax, bx) - reach
    xmax = max(ax, bx) + reach
    if xmax < x0 or xmin > x0 + nx * cell:
        return 0
    # (clamped as floats first: a far segment must not overflow the integer)
    ix0 = int(max(np.floor((xmin - x0) / cell), 0.0))
    ix1 = int(min(np.floor((xmax - x0) / cell), nx - 1.0))
    ex = bx - ax
    ey = by - ay
    for ix in range(ix0, ix1 + 1):
        # the part of the segment whose points are within reach of this column (in x)
        cx0 = x0 + ix * cell - reach
        cx1 = x0 + (ix + 1) * cell + reach
        if ix == nx - 1:
            cx1 = np.inf  # the last column also holds the sites on the far edge
        if ix == 0:
            cx0 = -np.inf
        if ex == 0.0:
            if ax < cx0 or ax > cx1:
                continue
            ylo = min(ay, by)
            yhi = max(ay, by)
        else:
            t0 = (cx0 - ax) / ex
            t1 = (cx1 - ax) / ex
            tlo = max(0.0, min(t0, t1))
            thi = min(1.0, max(t0, t1))
            if tlo > thi:
                continue
            ya = ay + tlo * ey
            yb = ay + thi * ey
            ylo = min(ya, yb)
            yhi = max(ya, yb)
        if yhi + reach < y0 or ylo - reach > y0 + ny * cell:
            continue
        iy0 = int(max(np.floor((ylo - reach - y0) / cell), 0.0))
        iy1 = int(min(np.floor((yhi + reach - y0) / cell), ny - 1.0))
        if iy0 > iy1:
            continue
        b = cell_start[ix * ny + iy0]
        e = cell_start[ix * ny + iy1 + 1]
        if e > b:
            out[k, 0] = b
            out[k, 1] = e
            k += 1
    return k
