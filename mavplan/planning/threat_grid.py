"""A uniform grid of the threat sites, for culling inside numba kernels.

The threats are binned into square cells (cells column by column: cell ``ix * ny + iy``), so
that the threats of one column's cells ``iy0 .. iy1`` are one contiguous run of
``members[cell_start[ix * ny + iy0] : cell_start[ix * ny + iy1 + 1]]``. A segment's query walks
the columns its reach crosses and, in each, only the rows its reach spans there: the threats
within ``reach`` of a segment of length L are found by testing about
``density * (L + 2 reach + cell) * (2 reach + cell)`` of them, with no (segment, threat) pair
list in memory. Which threats matter is still decided threat by threat (each one's own culling
radius); the grid only chooses which are tested.

Threats of very different sizes are kept in layers, one grid each: layer k holds the threats
whose culling radius is within a factor 4^-k .. 4^-(k+1) of the largest (the last layer all the
smaller ones), and is searched with its own largest radius. One threat of sigma 50 km among
20,000 of 0.5-3 km then costs what it costs alone, instead of widening every segment's search
to its radius (with one grid, the roadmap's edge costs of that field took 17 s instead of 0.4 s).

Pure: numpy and numba. Units: km.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numba
import numpy as np

#: At most this many cells per axis (a field a few threats spread over a huge area).
MAX_CELLS_PER_AXIS = 4096
#: Threats whose culling radii are within this factor share a layer (a finer split costs more in
#: walking the layers than it saves in threats tested, on the paper-like fields).
LAYER_RATIO = 4.0
#: A layer with fewer threats than this fraction of the layer above joins it (a few small threats
#: cost less searched with the larger reach than walked as a layer of their own).
MERGE_FRACTION = 0.1
#: At most this many layers (radii below LAYER_RATIO^-(MAX_LAYERS-1) of the largest share the last).
MAX_LAYERS = 6


@dataclass(frozen=True)
class ThreatGrid:
    """Layers of square cells. Layer l: cells of ``cell_km[l]`` from (``x0_km[l]``,
    ``y0_km[l]``), ``nx[l]`` by ``ny[l]``, its cell c's threats
    ``members[cell_start[base[l] + c] : cell_start[base[l] + c + 1]]`` (threat ids, increasing
    within a cell), ``reach_km[l]`` the largest culling radius among them."""

    x0_km: np.ndarray
    y0_km: np.ndarray
    cell_km: np.ndarray
    nx: np.ndarray
    ny: np.ndarray
    reach_km: np.ndarray
    base: np.ndarray
    cell_start: np.ndarray
    members: np.ndarray

    @classmethod
    def build(cls, xy_km: np.ndarray, rcut_km: np.ndarray) -> ThreatGrid:
        """Layered grid of the sites ``xy_km`` ((n, 2)) with culling radii ``rcut_km`` ((n,)).

        A layer's cell is half its largest culling radius, or larger where its threats are
        sparse (about one threat per cell at the least), and never so small that an axis has
        more than :data:`MAX_CELLS_PER_AXIS` cells."""
        xy = np.asarray(xy_km, dtype=float).reshape(-1, 2)
        rcut = np.asarray(rcut_km, dtype=float).reshape(-1)
        layers = []
        if len(xy):
            top = float(rcut.max())
            with np.errstate(divide="ignore"):
                ratio = np.log(top / np.maximum(rcut, 1e-300)) / np.log(LAYER_RATIO) if top > 0 else np.zeros(len(rcut))
            k = np.minimum(np.floor(ratio), MAX_LAYERS - 1).astype(np.int64)
            for lay in range(MAX_LAYERS):
                ids = np.flatnonzero(k == lay)
                if len(ids) and layers and len(ids) < MERGE_FRACTION * len(layers[-1]):
                    layers[-1] = np.sort(np.r_[layers[-1], ids])  # a sliver: searched with the wider reach
                elif len(ids):
                    layers.append(ids)
        fields = [[] for _ in range(6)]
        starts, members, base, offset = [], [], [], 0
        for ids in layers:
            lay = _layer(xy[ids], rcut[ids])
            for f, v in zip(fields, lay[:6]):
                f.append(v)
            base.append(sum(len(c) for c in starts))
            starts.append(lay[6] + offset)
            members.append(ids[lay[7]])
            offset += len(ids)
        base_arr = np.array(base, dtype=np.int64)
        cs = np.concatenate(starts) if starts else np.zeros(0, dtype=np.int64)
        mem = np.concatenate(members) if members else np.zeros(0, dtype=np.int64)
        x0, y0, cell, nx, ny, reach = (
            np.array(f, dtype=t) for f, t in zip(fields, (float,) * 3 + (np.int64,) * 2 + (float,))
        )
        return cls(x0, y0, cell, nx, ny, reach, base_arr, cs.astype(np.int64), mem.astype(np.int64))

    def args(self) -> tuple:
        """The grid as the kernels take it: (x0, y0, cell, nx, ny, reach, base, cell_start, members)."""
        return self._args

    @cached_property
    def _args(self) -> tuple:
        # (made once: the kernels are called hundreds of times a plan)
        return (self.x0_km, self.y0_km, self.cell_km, self.nx, self.ny, self.reach_km, self.base,
                self.cell_start, self.members)  # fmt: skip

    def runs_buffer(self) -> np.ndarray:
        """Scratch for :func:`grid_runs`: one (begin, end) row per column of every layer."""
        return np.empty((self._columns, 2), dtype=np.int64)

    @cached_property
    def _columns(self) -> int:
        return max(int(self.nx.sum()), 1)


def _layer(xy, rcut):
    """One layer's grid: (x0, y0, cell, nx, ny, reach, cell_start, order of the sites)."""
    n = len(xy)
    lo = xy.min(axis=0)
    span = xy.max(axis=0) - lo
    reach = float(np.max(rcut))
    sparse = float(np.sqrt(max(span[0], 1e-9) * max(span[1], 1e-9) / n))
    cell = max(0.5 * reach, sparse, float(span.max()) / MAX_CELLS_PER_AXIS, 1e-6)
    nx, ny = (np.floor(span / cell).astype(np.int64) + 1).tolist()
    ix = np.minimum(((xy[:, 0] - lo[0]) / cell).astype(np.int64), nx - 1)
    iy = np.minimum(((xy[:, 1] - lo[1]) / cell).astype(np.int64), ny - 1)
    cid = ix * ny + iy
    order = np.argsort(cid, kind="stable").astype(np.int64)
    cell_start = np.zeros(nx * ny + 1, dtype=np.int64)
    np.cumsum(np.bincount(cid, minlength=nx * ny), out=cell_start[1:])
    return float(lo[0]), float(lo[1]), float(cell), int(nx), int(ny), reach, cell_start, order


@numba.njit(cache=True, nogil=True)
def grid_runs(ax, ay, bx, by, margin, x0, y0, cell, nx, ny, reach, base, cell_start, out):
    """The runs of ``members`` holding every threat within its layer's reach plus ``margin`` of
    the segment a -> b (one run per grid column of each layer): (begin, end) rows written into
    ``out`` (:meth:`ThreatGrid.runs_buffer`); returns how many."""
    k = 0
    for lay in range(x0.shape[0]):
        cs = cell_start[base[lay] : base[lay] + nx[lay] * ny[lay] + 1]
        k = column_runs(ax, ay, bx, by, reach[lay] + margin, x0[lay], y0[lay], cell[lay], nx[lay], ny[lay], cs, out, k)
    return k


@numba.njit(cache=True, nogil=True)
def column_runs(ax, ay, bx, by, reach, x0, y0, cell, nx, ny, cell_start, out, k):
    """The runs of ``members`` (one per grid column of one layer) holding every threat within
    ``reach`` of the segment a -> b: (begin, end) rows written into ``out`` from row ``k`` on;
    returns the rows used then."""
    if not (np.isfinite(ax) and np.isfinite(ay) and np.isfinite(bx) and np.isfinite(by)):
        return k
    xmin = min(ax, bx) - reach
    xmax = max(ax, bx) + reach
    if xmax < x0 or xmin > x0 + nx * cell:
        return k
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
