"""Pruning redundant waypoints (the paper's conclusion, its future work).

Optimised waypoints collapse onto their neighbours or line up between them, since every
segment is one more factor in the product. Two rules, each taken only when the path's J
(= -ln S, plus the length term) rises by at most ``tol``:

1. loops: where the route crosses itself, the loop is cut out and the crossing point becomes
   a waypoint (its neighbours re-optimised);
2. drops: a waypoint is dropped when that, with its two neighbours re-optimised (VVCO on them
   alone), raises J by at most ``tol``; the cheapest drop first, again until none qualifies.
   Near-coincident waypoints are merged by this rule: dropping a waypoint that sits on its
   neighbour removes a zero-length segment and never raises J.

Work is local: a drop re-evaluates only the segments it changes. Units: km.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from .options import DEFAULT_PRUNE_TOL
from .survivability import ThreatField, path_cost, segments_cost
from .vvco import vvco


@dataclass(frozen=True)
class PruneResult:
    path_km: np.ndarray
    cost: float
    removed: int


class _Path:
    """A path with its segment costs, updated locally as waypoints are dropped or moved."""

    def __init__(self, P, field, worst, lam):
        self.field, self.worst, self.lam = field, worst, lam
        self.P = np.array(P, dtype=float)
        self.seg, self.skip = self._seg_costs(self.P[:-1], self.P[1:], self.P[:-2], self.P[2:])

    def _seg_costs(self, a, b, c, d):
        """The costs of the segments a[k] -> b[k] and of c[k] -> d[k], in one evaluation (each
        segment's J is its own, so the same as two)."""
        n = len(a)
        if n + len(c) == 0:
            return np.zeros(0), np.zeros(0)
        A, B = np.concatenate([a, c]), np.concatenate([b, d])
        J = segments_cost(A, B, self.field, self.worst)[0]
        if self.lam:
            J = J + self.lam * np.hypot(*(B - A).T)
        return J[:n], J[n:]

    @property
    def cost(self) -> float:
        return float(self.seg.sum())

    def rise(self) -> np.ndarray:
        """J change from dropping each interior waypoint (index i + 1), neighbours unmoved."""
        return self.skip - self.seg[:-1] - self.seg[1:]

    def replace(self, Q, lo_pt, hi_pt):
        """Take path Q, equal to the current one outside points lo_pt..hi_pt of Q; update costs."""
        n_old = len(self.P)
        seg = np.empty(len(Q) - 1)
        skip = np.empty(max(len(Q) - 2, 0))
        shift = len(Q) - n_old
        # segments i of Q: unchanged before lo_pt - 1 and after hi_pt (shifted)
        s0, s1 = max(lo_pt - 1, 0), min(hi_pt, len(Q) - 2)
        seg[:s0] = self.seg[:s0]
        seg[s1 + 1 :] = self.seg[s1 + 1 - shift :]
        k0, k1 = max(lo_pt - 2, 0), min(hi_pt, len(Q) - 3)
        if len(skip):
            skip[:k0] = self.skip[:k0]
            skip[k1 + 1 :] = self.skip[k1 + 1 - shift :]
        k1 = max(k1, k0 - 1) if len(skip) else k0 - 1  # (no skip segments to re-cost)
        seg[s0 : s1 + 1], skip[k0 : k1 + 1] = self._seg_costs(
            Q[s0 : s1 + 1], Q[s0 + 1 : s1 + 2], Q[k0 : k1 + 1], Q[k0 + 2 : k1 + 3]
        )
        self.P, self.seg, self.skip = Q, seg, skip


def prune(
    path_km,
    field: ThreatField,
    lower_km,
    upper_km,
    *,
    worst: bool = False,
    length_weight: float = 0.0,
    tol: float = DEFAULT_PRUNE_TOL,
    rel_tol: float = 1e-5,
) -> PruneResult:
    """Remove redundant waypoints of ``path_km`` ((n, 2) km; start and goal stay)."""
    n0 = len(path_km)

    def reopt(Q, ks):
        """Q with waypoints ks re-optimised (VVCO on a window around them), and the J change."""
        ks = sorted(k for k in set(ks) if 0 < k < len(Q) - 1)
        if not ks:
            return Q, 0.0
        a, b = ks[0] - 1, ks[-1] + 1
        W = Q[a : b + 1]
        r = vvco(
            W,
            field,
            lower_km,
            upper_km,
            worst=worst,
            length_weight=length_weight,
            rel_tol=rel_tol,
            waypoints=[k - a for k in ks],
            max_sweeps=20,
        )
        Q = Q.copy()
        Q[a : b + 1] = r.path_km
        return Q, r.cost - r.history[0]  # (VVCO's J of the window before and after, one sum)

    path = _Path(path_km, field, worst, length_weight)
    while True:
        n_before = len(path.P)
        path = _cut_loops(path, reopt, field, worst, length_weight, tol)
        path = _drops(path, reopt, tol)
        # the drops' re-optimised neighbours can cross the route again: once more, then
        if len(path.P) == n_before or _first_crossing(path.P) is None:
            break
    return PruneResult(path.P, path.cost, n0 - len(path.P))


def _cut_loops(path, reopt, field, worst, length_weight, tol):
    """Rule 1: where the route crosses itself, the loop cut out (while J rises by <= tol)."""
    while True:
        cut = _first_crossing(path.P)
        if cut is None:
            break
        i, j, x = cut
        Q = np.vstack([path.P[: i + 1], x[None, :], path.P[j + 1 :]])
        Q, _ = reopt(Q, [i, i + 1, i + 2])
        JQ = path_cost(Q, field, worst, length_weight)
        if JQ > path.cost + tol:
            break
        path = _Path(Q, field, worst, length_weight)
    return path


def _drops(path, reopt, tol):
    """Rule 2: drops, cheapest first (while J rises by <= tol)."""
    while len(path.P) > 2:
        rise = path.rise()
        accepted = False
        for m in np.argsort(rise, kind="stable"):
            k = int(m) + 1
            Q = _without(path.P, k)
            delta = float(rise[m])
            lo_pt, hi_pt = k - 1, k - 1
            if delta > tol:
                Q, d = reopt(Q, [k - 1, k])
                delta += d
                lo_pt, hi_pt = k - 1, k
            if delta <= tol:
                path.replace(Q, lo_pt, hi_pt)
                accepted = True
                break
            if rise[m] > tol:
                break  # the rest are costlier still before re-optimisation
        if not accepted:
            break
    return path


def _without(P, k: int) -> np.ndarray:
    """P without its point k (np.delete's result, with less set-up: pruning tries every drop)."""
    Q = np.empty((len(P) - 1, 2))
    Q[:k] = P[:k]
    Q[k:] = P[k + 1 :]
    return Q


def _first_crossing(P):
    """First (i, j, point) where segment i crosses a later, non-adjacent segment j, else None."""
    P = np.ascontiguousarray(P, dtype=float)
    if len(P) - 1 < 3:
        return None
    i, j, s = _crossing(P)
    if i < 0:
        return None
    return i, j, P[i] + s * (P[i + 1] - P[i])


@numba.njit(cache=True, nogil=True)
def _crossing(P):
    """(i, j, s) of the first i, then first j > i + 1, where segment i crosses segment j
    strictly inside both (at P[i] + s (P[i+1] - P[i])); (-1, -1, 0) if none. O(n^2) in one
    compiled loop (at 1,000 waypoints a Python loop over i took 30 ms a call)."""
    n = P.shape[0] - 1
    for i in range(n - 2):
        d0 = P[i + 1, 0] - P[i, 0]
        d1 = P[i + 1, 1] - P[i, 1]
        for j in range(i + 2, n):
            e0 = P[j + 1, 0] - P[j, 0]
            e1 = P[j + 1, 1] - P[j, 1]
            denom = d0 * e1 - d1 * e0
            if not abs(denom) > 1e-12:
                continue
            w0 = P[j, 0] - P[i, 0]
            w1 = P[j, 1] - P[i, 1]
            s = (w0 * e1 - w1 * e0) / denom
            t = (w0 * d1 - w1 * d0) / denom
            if s > 1e-9 and s < 1 - 1e-9 and t > 1e-9 and t < 1 - 1e-9:
                return i, j, s
    return -1, -1, 0.0
