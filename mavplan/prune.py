"""Pruning redundant waypoints (the paper's conclusion, its future work).

Optimised waypoints collapse onto their neighbours or line up between them, since every
segment is one more factor in the product. Three rules, each taken only when the path's J
(= -ln S, plus the length term) rises by at most ``tol``:

1. loops: where the route crosses itself, the loop between the crossing is cut out and the
   crossing point becomes a waypoint;
2. near-coincident waypoints (closer than ``merge_km``) are merged;
3. a waypoint is dropped when dropping it, with its two neighbours re-optimised (VVCO on them
   alone), raises J by at most ``tol``; the cheapest drop first, again until none qualifies.

Units: km.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .survivability import ThreatField, path_cost, segments_cost
from .vvco import vvco

DEFAULT_TOL = 1e-3
DEFAULT_MERGE_KM = 1e-3


@dataclass(frozen=True)
class PruneResult:
    path_km: np.ndarray
    cost: float
    removed: int


def prune(path_km, field: ThreatField, lower_km, upper_km, *, worst: bool = False,
          length_weight: float = 0.0, tol: float = DEFAULT_TOL, merge_km: float = DEFAULT_MERGE_KM,
          rel_tol: float = 1e-5) -> PruneResult:
    """Remove redundant waypoints of ``path_km`` ((n, 2) km; start and goal stay)."""
    P = np.array(path_km, dtype=float).reshape(-1, 2)
    n0 = len(P)

    def cost(Q):
        return path_cost(Q, field, worst, length_weight)

    def local(Q, ks):
        ks = [k for k in ks if 0 < k < len(Q) - 1]
        if not ks:
            return Q, cost(Q)
        r = vvco(Q, field, lower_km, upper_km, worst=worst, length_weight=length_weight,
                 rel_tol=rel_tol, waypoints=ks, max_sweeps=20)
        return r.path_km, r.cost

    J = cost(P)
    # 1. loops
    while True:
        cut = _first_crossing(P)
        if cut is None:
            break
        i, j, x = cut
        Q = np.vstack([P[: i + 1], x[None, :], P[j + 1:]])
        Q, JQ = local(Q, [i, i + 1, i + 2])
        if JQ > J + tol:
            break
        P, J = Q, JQ
    # 2. near-coincident neighbours
    k = 1
    while k < len(P) - 1 and len(P) > 2:
        if np.hypot(*(P[k] - P[k - 1])) < merge_km or np.hypot(*(P[k + 1] - P[k])) < merge_km:
            Q = np.delete(P, k, axis=0)
            JQ = cost(Q)
            if JQ <= J + tol:
                P, J = Q, JQ
                continue
        k += 1
    # 3. drops, cheapest first
    while len(P) > 2:
        a, b = P[:-2], P[2:]
        J_skip = segments_cost(a, b, field, worst)[0]
        J_seg = segments_cost(P[:-1], P[1:], field, worst)[0]
        rise = J_skip - J_seg[:-1] - J_seg[1:]
        if length_weight:
            rise += length_weight * (np.hypot(*(b - a).T) - np.hypot(*(P[1:-1] - a).T)
                                     - np.hypot(*(b - P[1:-1]).T))
        accepted = False
        for m in np.argsort(rise, kind="stable"):
            k = int(m) + 1
            Q = np.delete(P, k, axis=0)
            JQ = J + float(rise[m])
            if JQ > J + tol:
                Q, JQ = local(Q, [k - 1, k])
            if JQ <= J + tol:
                P, J = Q, JQ
                accepted = True
                break
            if rise[m] > tol:
                break  # the rest are costlier still
        if not accepted:
            break
    return PruneResult(P, J, n0 - len(P))


def _first_crossing(P):
    """First (i, j, point) where segment i crosses a later, non-adjacent segment j, else None."""
    n = len(P) - 1
    if n < 3:
        return None
    a, b = P[:-1], P[1:]
    d = b - a
    for i in range(n - 2):
        js = np.arange(i + 2, n)
        e = d[js]
        denom = d[i, 0] * e[:, 1] - d[i, 1] * e[:, 0]
        w = a[js] - a[i]
        with np.errstate(divide="ignore", invalid="ignore"):
            s = (w[:, 0] * e[:, 1] - w[:, 1] * e[:, 0]) / denom
            t = (w[:, 0] * d[i, 1] - w[:, 1] * d[i, 0]) / denom
        hit = (np.abs(denom) > 1e-12) & (s > 1e-9) & (s < 1 - 1e-9) & (t > 1e-9) & (t < 1 - 1e-9)
        if hit.any():
            j = int(js[np.argmax(hit)])
            return i, j, a[i] + s[np.argmax(hit)] * d[i]
    return None
