"""Escaping the basin step 2 ends in (issue 12): moves no waypoint-at-a-time step makes.

VVCO moves one waypoint with its neighbours fixed, and its global scan finds *the* best place
for that waypoint, but a better route often differs from the one found by two waypoints at
once: one long segment across where the route went round by two (paper-like fields, pk_max 1).
:func:`drop_rescan` makes that move: drop waypoint k and give a neighbour of k the best
position, scanned on VVCO's global grid, between its new neighbours; the best such move is
taken while it lowers J. Every move lowers J. Pure: arrays in, arrays out. Units: km.

The step 1 routes a plan is screened from are
:meth:`mavplan.planning.roadmap.RouteGraph.diverse_routes` (the graph's structure built once per
roadmap, so that a plan's Dijkstra runs cost the search alone).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .survivability import ThreatField, candidate_pairs, segments_cost
from .vvco import default_scan_km
from .vvco._drop import _rescan_batch


@dataclass(frozen=True)
class RescanResult:
    path_km: np.ndarray
    cost: float
    moves: int  # how many drop-and-rescan moves were taken


def _segment_costs(P, field, worst, lam):
    J = segments_cost(P[:-1], P[1:], field, worst)[0]
    if lam:
        J = J + lam * np.hypot(*np.diff(P, axis=0).T)
    return J


def _move_rows(n: int, max_drop: int, insert: bool) -> np.ndarray:
    """The moves on a path of n points as rows (k0, k1, j, a, b): waypoints k0..k1 - 1 dropped
    (none when k0 == k1), the point j re-placed (j == -1: a new point inserted after a), a and b
    its neighbours once the others are gone; the segments a .. b - 1 are replaced by a -> w -> b."""
    rows = []
    for d in range(1, max_drop + 1):
        for k0 in range(1, n - d):
            k1 = k0 + d  # dropped: k0 .. k1 - 1, all interior
            if k0 - 1 >= 1:
                rows.append((k0, k1, k0 - 1, k0 - 2, k1))
            if k1 <= n - 2:
                rows.append((k0, k1, k1, k0 - 1, k1 + 1))
    if insert:
        rows += [(i + 1, i + 1, -1, i, i + 1) for i in range(n - 1)]
    return np.array(rows, dtype=np.int64).reshape(-1, 5)


def drop_rescan(
    path_km,
    field: ThreatField,
    lower_km,
    upper_km,
    *,
    worst: bool = False,
    length_weight: float = 0.0,
    rel_tol: float = 1e-5,
    max_moves: int = 8,
    max_drop: int = 1,
    insert: bool = False,
    scan_max_n: int = 12,
    xtol_km: float = 1e-6,
) -> RescanResult:
    """Drop-and-rescan moves on ``path_km`` ((n, 2) km; start and goal never move), at most
    ``max_moves``. One round tries, for every run of up to ``max_drop`` interior waypoints and
    each interior neighbour j of the run, the route without the run whose j has the best
    position between its new neighbours (the grid of
    :func:`~mavplan.planning.vvco.default_scan_km`, at most ``scan_max_n`` points per axis,
    then the local minimum nearest the best point); with ``insert``, also a new waypoint at the
    best position in each segment. The move that lowers J most is taken when it lowers J by
    more than ``rel_tol * max(1, J)``, and a new round starts.

    >>> f = ThreatField.from_arrays([[30.0, 40.0]], [5.0], [1.0])
    >>> P = [[0.0, 0.0], [0.0, 40.0], [60.0, 40.0], [60.0, 0.0]]  # round, over the threat
    >>> r = drop_rescan(P, f, [-10, -40], [70, 50])
    >>> r.moves >= 1, r.cost < 1e-3, len(r.path_km) < 4
    (True, True, True)
    """
    P = np.array(path_km, dtype=float).reshape(-1, 2)
    lo = np.asarray(lower_km, dtype=float)
    hi = np.asarray(upper_km, dtype=float)
    lam = float(length_weight)
    seg = _segment_costs(P, field, worst, lam)
    margin, step = default_scan_km(field, lo, hi)
    tx, ty = field.xy_km[:, 0].copy(), field.xy_km[:, 1].copy()
    moves = 0
    while moves < max_moves and len(field):
        R = _move_rows(len(P), max_drop, insert)
        if len(R) == 0:
            break
        csum = np.r_[0.0, np.cumsum(seg)]
        removed = csum[R[:, 4]] - csum[R[:, 3]]
        J = float(seg.sum())
        tol = rel_tol * max(1.0, J)
        A, B = P[R[:, 3]], P[R[:, 4]]
        ptr, idx = candidate_pairs(A, B, field, margin_km=margin + step)
        W, F = _rescan_batch(
            A, B, ptr, idx, removed - tol, tx, ty, field.kappa, field.pk_max, field.qcut, bool(worst), lam,
            lo[0], hi[0], lo[1], hi[1], margin, step, int(scan_max_n), xtol_km,
        )  # fmt: skip
        gain = removed - F
        m = int(np.argmax(gain))
        if not gain[m] > tol:
            break
        k0, k1, j = (int(v) for v in R[m, :3])
        if j < 0:
            P = np.insert(P, k0, W[m], axis=0)
        else:
            Q = P.copy()
            Q[j] = W[m]
            P = np.delete(Q, np.arange(k0, k1), axis=0)
        seg = _segment_costs(P, field, worst, lam)
        moves += 1
    return RescanResult(P, float(seg.sum()), moves)
