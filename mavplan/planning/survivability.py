"""Path survivability (Park et al., eq. 2, 4) against the threat model of
:mod:`mavplan.planning.threat_model` (eq. 1), in -ln form: a segment i survives threat j with
``S_ij = 1 - Pk_j(d_ij)``, d_ij its closest approach.

Pure: arrays in, arrays out (numba kernels, a grid of the sites for culling,
:mod:`mavplan.planning.threat_grid`). Units: km throughout.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numba
import numpy as np

from ..errors import PlanningError
from .threat_grid import ThreatGrid, grid_runs

# --------------------------------------------------------------------------- threat field

#: Pairs whose kill probability is below this at closest approach are culled: each culled pair
#: changes J = -ln S by at most -ln(1 - PK_CUTOFF) (PK_CUTOFF to 1e-24), so a segment's J is
#: exact to (number of threats) * PK_CUTOFF (to PK_CUTOFF with the worst threat only), a
#: route's to (segments * threats) * PK_CUTOFF; tests/test_scale.py checks the bound.
PK_CUTOFF = 1e-12
#: Kill probabilities are capped below 1 so that J stays finite on a threat centre with pk_max = 1.
_PK_CAP = 1.0 - 1e-12


@dataclass(frozen=True)
class ThreatField:
    """Threats as arrays (km) with their culling radii and a grid of the sites.

    ``kappa = 1 / (2 sigma^2)`` (1/km^2); ``qcut = ln(pk_max / PK_CUTOFF)``: a pair with
    ``kappa d^2 > qcut`` is culled; ``rcut_km = sqrt(qcut / kappa)`` is that distance.
    """

    xy_km: np.ndarray
    sigma_km: np.ndarray
    pk_max: np.ndarray
    kappa: np.ndarray
    qcut: np.ndarray
    rcut_km: np.ndarray
    grid: ThreatGrid

    @classmethod
    def from_arrays(cls, xy_km, sigma_km, pk_max=None) -> ThreatField:
        xy = np.ascontiguousarray(np.asarray(xy_km, dtype=float).reshape(-1, 2))
        sigma = np.ascontiguousarray(np.asarray(sigma_km, dtype=float).reshape(-1))
        pk = (
            np.ones_like(sigma)
            if pk_max is None
            else np.ascontiguousarray(np.broadcast_to(np.asarray(pk_max, dtype=float), sigma.shape).copy())
        )
        if xy.shape[0] != sigma.shape[0]:
            raise PlanningError("xy_km and sigma_km must describe the same number of threats")
        if np.any(~np.isfinite(xy)) or np.any(~(sigma > 0)) or np.any(~((pk > 0) & (pk <= 1))):
            raise PlanningError("threats need finite positions, sigma_km > 0 and 0 < pk_max <= 1")
        kappa = 1.0 / (2.0 * sigma**2)
        qcut = np.log(np.maximum(pk / PK_CUTOFF, 1.0))
        rcut = np.sqrt(qcut / kappa)
        return cls(xy, sigma, pk, kappa, qcut, rcut, ThreatGrid.build(xy, rcut))

    @classmethod
    def from_scenario(cls, scenario) -> ThreatField:
        return cls.from_arrays(scenario.threat_xy_km, scenario.threat_sigma_km, scenario.threat_pk_max)

    def __len__(self) -> int:
        return int(self.xy_km.shape[0])

    @property
    def rcut_max_km(self) -> float:
        return float(self.rcut_km.max()) if len(self) else 0.0

    @cached_property
    def sites_km(self) -> tuple[np.ndarray, np.ndarray]:
        """The sites' x and y (km) as two contiguous arrays, as the kernels take them (made once:
        the kernels are called hundreds of times a plan)."""
        return np.ascontiguousarray(self.xy_km[:, 0]), np.ascontiguousarray(self.xy_km[:, 1])

    @cached_property
    def sigma_range_km(self) -> tuple[float, float]:
        """The smallest and the largest sigma (km), (0, 0) without threats: read by every VVCO
        call (its trust region and scan grid), so kept once computed (the arrays never change)."""
        if not len(self):
            return 0.0, 0.0
        return float(self.sigma_km.min()), float(self.sigma_km.max())


# --------------------------------------------------------------------------- kernels (numba)
#
# One implementation, compiled once and cached on disk. A "pair" is one segment against one
# threat; segments are given by their end points (ax, ay) -> (bx, by).


@numba.njit(cache=True, fastmath=False)
def _pair_cost(ax, ay, bx, by, cx, cy, kappa, pk, qcut):
    """J_ij = -ln(1 - Pk(d)) of segment a->b against one threat, and dJ/da, dJ/db (km^-1)."""
    ex = bx - ax
    ey = by - ay
    rx = cx - ax
    ry = cy - ay
    L2 = ex * ex + ey * ey
    t = 0.0
    if L2 > 0.0:
        t = (rx * ex + ry * ey) / L2
        if t < 0.0:
            t = 0.0
        elif t > 1.0:
            t = 1.0
    # vector from the closest point p to the threat c
    vx = rx - t * ex
    vy = ry - t * ey
    d2 = vx * vx + vy * vy
    q = kappa * d2
    if q > qcut:
        return 0.0, 0.0, 0.0, 0.0, 0.0
    u = pk * np.exp(-q)
    if u > 1.0 - 1e-12:
        u = 1.0 - 1e-12
    J = -np.log1p(-u)
    # dJ/d(d2) = -kappa u / (1 - u); d(d2)/da = -2 v (1 - t), d(d2)/db = -2 v t (envelope theorem)
    f = 2.0 * kappa * u / (1.0 - u)
    return J, f * vx * (1.0 - t), f * vy * (1.0 - t), f * vx * t, f * vy * t


@numba.njit(cache=True, nogil=True)
def _segment_cost(ax, ay, bx, by, tx, ty, kappa, pk, qcut, idx, lo, hi, worst):
    """Cost J_i of one segment over the candidate threats idx[lo:hi], with its gradient."""
    J = 0.0
    gax = 0.0
    gay = 0.0
    gbx = 0.0
    gby = 0.0
    for m in range(lo, hi):
        j = idx[m]
        c, a1, a2, b1, b2 = _pair_cost(ax, ay, bx, by, tx[j], ty[j], kappa[j], pk[j], qcut[j])
        if worst:
            if c > J:
                J, gax, gay, gbx, gby = c, a1, a2, b1, b2
        else:
            J += c
            gax += a1
            gay += a2
            gbx += b1
            gby += b2
    return J, gax, gay, gbx, gby


@numba.njit(cache=True, nogil=True)
def _segments_cost(ax, ay, bx, by, tx, ty, kappa, pk, qcut, ptr, idx, worst):
    """J of each segment k (a[k] -> b[k]) over its candidates idx[ptr[k]:ptr[k+1]]; grads (n, 4)."""
    n = ax.shape[0]
    J = np.zeros(n)
    G = np.zeros((n, 4))
    for k in range(n):
        c, a1, a2, b1, b2 = _segment_cost(
            ax[k], ay[k], bx[k], by[k], tx, ty, kappa, pk, qcut, idx, ptr[k], ptr[k + 1], worst
        )
        J[k] = c
        G[k, 0] = a1
        G[k, 1] = a2
        G[k, 2] = b1
        G[k, 3] = b2
    return J, G


#: Added to every grid query's reach (km), so that rounding never drops a threat on its radius.
_REACH_PAD_KM = 1e-9


@numba.njit(cache=True, nogil=True)
def _grid_segments_cost(ax, ay, bx, by, tx, ty, kappa, pk, qcut, pad, x0, y0, cell, nx, ny, reach, base, cstart,
                        members, runs, worst):  # fmt: skip
    """J of each segment k (a[k] -> b[k]) over the threats the grid finds within their layer's
    reach (each pair still culled by its own radius in :func:`_pair_cost`); grads (n, 4)."""
    n = ax.shape[0]
    J = np.zeros(n)
    G = np.zeros((n, 4))
    for k in range(n):
        nr = grid_runs(ax[k], ay[k], bx[k], by[k], pad, x0, y0, cell, nx, ny, reach, base, cstart, runs)
        s = 0.0
        g0 = 0.0
        g1 = 0.0
        g2 = 0.0
        g3 = 0.0
        for r in range(nr):
            c, a1, a2, b1, b2 = _segment_cost(
                ax[k], ay[k], bx[k], by[k], tx, ty, kappa, pk, qcut, members, runs[r, 0], runs[r, 1], worst
            )
            if worst:
                if c > s:
                    s, g0, g1, g2, g3 = c, a1, a2, b1, b2
            else:
                s += c
                g0 += a1
                g1 += a2
                g2 += b1
                g3 += b2
        J[k] = s
        G[k, 0] = g0
        G[k, 1] = g1
        G[k, 2] = g2
        G[k, 3] = g3
    return J, G


@numba.njit(cache=True, inline="always")
def _within(ax, ay, ex, ey, L2, cx, cy, r):
    """Whether the segment from (ax, ay) along (ex, ey) (L2 its squared length) passes within
    ``r`` of (cx, cy): the closest approach test of every candidate list (km)."""
    rx = cx - ax
    ry = cy - ay
    t = 0.0
    if L2 > 0.0:
        t = min(1.0, max(0.0, (rx * ex + ry * ey) / L2))
    vx = rx - t * ex
    vy = ry - t * ey
    return vx * vx + vy * vy <= r * r


@numba.njit(cache=True, nogil=True)
def _grid_pairs(ax, ay, bx, by, tx, ty, rcut, margin, x0, y0, cell, nx, ny, reach, base, cstart, members, runs):
    """CSR (ptr, idx) of the threats j within rcut[j] + margin of each segment, by increasing j."""
    n = ax.shape[0]
    ptr = np.zeros(n + 1, dtype=np.int64)
    pad = margin + _REACH_PAD_KM
    for sweep in range(2):  # count, then fill
        idx = np.empty(ptr[n], dtype=np.int64)
        for k in range(n):
            nr = grid_runs(ax[k], ay[k], bx[k], by[k], pad, x0, y0, cell, nx, ny, reach, base, cstart, runs)
            ex = bx[k] - ax[k]
            ey = by[k] - ay[k]
            L2 = ex * ex + ey * ey
            c = 0
            for r in range(nr):
                for m in range(runs[r, 0], runs[r, 1]):
                    j = members[m]
                    if _within(ax[k], ay[k], ex, ey, L2, tx[j], ty[j], rcut[j] + margin):
                        if sweep == 1:
                            idx[ptr[k] + c] = j
                        c += 1
            if sweep == 0:
                ptr[k + 1] = ptr[k] + c
            else:
                idx[ptr[k] : ptr[k + 1]] = np.sort(idx[ptr[k] : ptr[k + 1]])
    return ptr, idx


#: Below this many (segment, threat) pairs, :func:`candidate_pairs` tests every pair directly
#: instead of building k-d trees: the same lists (the same exact test), without the trees' set-up
#: (about 0.2 ms a call; pruning and VVCO call it some fifty times a plan for a few segments).
_DIRECT_PAIRS = 8192


@numba.njit(cache=True, nogil=True)
def _all_near_pairs(ax, ay, bx, by, tx, ty, rcut, margin):
    """(ptr, idx) of every (segment, threat) pair within rcut + margin, in (segment, threat)
    order: :func:`_near_pairs`'s test on all pairs, for small inputs."""
    n = ax.shape[0]
    m = tx.shape[0]
    ptr = np.zeros(n + 1, dtype=np.int64)
    idx = np.empty(n * m, dtype=np.int64)
    c = 0
    for k in range(n):
        ex = bx[k] - ax[k]
        ey = by[k] - ay[k]
        L2 = ex * ex + ey * ey
        for j in range(m):
            if _within(ax[k], ay[k], ex, ey, L2, tx[j], ty[j], rcut[j] + margin):
                idx[c] = j
                c += 1
        ptr[k + 1] = c
    return ptr, idx[:c].copy()


# --------------------------------------------------------------------------- public functions


def candidate_pairs(a_km: np.ndarray, b_km: np.ndarray, field: ThreatField, margin_km: float = 0.0):
    """CSR lists of the threats that can matter to each segment a[k] -> b[k].

    A threat is a candidate when the segment passes within its culling radius plus
    ``margin_km``; a segment whose end points each move by at most ``margin_km`` keeps every
    threat that can matter to it. Returns ``(ptr, idx)``: the candidates of segment k are
    ``idx[ptr[k]:ptr[k+1]]``, in increasing threat order (so sums are deterministic).
    """
    a = np.ascontiguousarray(a_km, dtype=float).reshape(-1, 2)
    b = np.ascontiguousarray(b_km, dtype=float).reshape(-1, 2)
    n = a.shape[0]
    if len(field) == 0 or n == 0:
        return np.zeros(n + 1, dtype=np.int64), np.zeros(0, dtype=np.int64)
    if n * len(field) <= _DIRECT_PAIRS:  # a few segments: every pair tested at once, no grid walk
        return _all_near_pairs(a[:, 0], a[:, 1], b[:, 0], b[:, 1], *field.sites_km, field.rcut_km, float(margin_km))
    g = field.grid
    return _grid_pairs(
        a[:, 0], a[:, 1], b[:, 0], b[:, 1], *field.sites_km, field.rcut_km,
        float(margin_km), *g.args(), g.runs_buffer(),
    )  # fmt: skip


def segments_cost(a_km, b_km, field: ThreatField, worst: bool = False, pairs=None):
    """J = -ln S of each straight segment a[k] -> b[k] (arrays (n, 2), km) and its gradient.

    Returns ``(J (n,), G (n, 4))`` with G[k] = (dJ/dax, dJ/day, dJ/dbx, dJ/dby) in 1/km.
    ``pairs``: the candidate lists of :func:`candidate_pairs` to sum over (then in increasing
    threat order); without them each segment's threats come from the field's grid (summed
    layer by layer, column by column: the same pairs, so the same J to rounding). ``worst``: a
    segment's survivability is its worst single threat (eq. 2 read literally) instead of the
    product over threats.
    """
    a = np.ascontiguousarray(a_km, dtype=float).reshape(-1, 2)
    b = np.ascontiguousarray(b_km, dtype=float).reshape(-1, 2)
    if len(field) == 0:
        return np.zeros(a.shape[0]), np.zeros((a.shape[0], 4))
    threats = (*field.sites_km, field.kappa, field.pk_max, field.qcut)
    if pairs is None:
        # no pair lists: the grid finds each segment's threats as it is evaluated (memory O(n))
        g = field.grid
        return _grid_segments_cost(
            a[:, 0], a[:, 1], b[:, 0], b[:, 1], *threats, _REACH_PAD_KM, *g.args(), g.runs_buffer(), bool(worst)
        )
    ptr, idx = pairs
    return _segments_cost(a[:, 0], a[:, 1], b[:, 0], b[:, 1], *threats, ptr, idx, bool(worst))


def path_segment_costs(path_km, field: ThreatField, worst: bool = False) -> np.ndarray:
    """J_i = -ln S_i of each segment of a path (waypoints (n, 2) in km, start and goal included)."""
    p = np.asarray(path_km, dtype=float).reshape(-1, 2)
    return segments_cost(p[:-1], p[1:], field, worst)[0]


def path_cost(path_km, field: ThreatField, worst: bool = False, length_weight: float = 0.0) -> float:
    """Total J = -ln S of a path plus ``length_weight`` (1/km) times its length in km (eq. 4)."""
    p = np.asarray(path_km, dtype=float).reshape(-1, 2)
    J = float(path_segment_costs(p, field, worst).sum())
    if length_weight:
        J += length_weight * float(np.hypot(*np.diff(p, axis=0).T).sum())
    return J


def path_cost_grad(path_km, field: ThreatField, worst: bool = False, length_weight: float = 0.0, pairs=None):
    """Total J of a path and its gradient with respect to every waypoint ((n, 2), 1/km)."""
    p = np.asarray(path_km, dtype=float).reshape(-1, 2)
    J, G = segments_cost(p[:-1], p[1:], field, worst, pairs)
    grad = np.zeros_like(p)
    grad[:-1] += G[:, :2]
    grad[1:] += G[:, 2:]
    total = float(J.sum())
    if length_weight:
        d = np.diff(p, axis=0)
        L = np.hypot(*d.T)
        total += length_weight * float(L.sum())
        u = np.divide(d, L[:, None], out=np.zeros_like(d), where=L[:, None] > 0)
        grad[:-1] -= length_weight * u
        grad[1:] += length_weight * u
    return total, grad


def path_survivability(path_km, field: ThreatField, worst: bool = False):
    """Survivability of a path: (total S, per-segment S_i), eq. 4; S = exp(-J)."""
    J = path_segment_costs(path_km, field, worst)
    return float(np.exp(-J.sum())), np.exp(-J)
