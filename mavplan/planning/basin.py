"""Escaping the basin step 2 ends in (issue 12): moves no waypoint-at-a-time step makes.

VVCO moves one waypoint with its neighbours fixed, and its global scan finds *the* best place
for that waypoint, but a better route often differs from the one found by two waypoints at
once: one long segment across where the route went round by two (paper-like fields, pk_max 1).
:func:`drop_rescan` makes that move: drop waypoint k and give a neighbour of k the best
position, scanned on VVCO's global grid, between its new neighbours; the best such move is
taken while it lowers J. Every move lowers J. :func:`basin_hop` makes the move no local step
makes: every waypoint at once shaken at random and the route optimised again from there, kept
when J is lower (monotonic basin hopping). Pure: arrays in, arrays out. Units: km.

The step 1 routes a plan is screened from are
:meth:`mavplan.planning.roadmap.RouteGraph.diverse_routes` (the graph's structure built once per
roadmap, so that a plan's Dijkstra runs cost the search alone).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .options import DEFAULT_PRUNE_TOL
from .polyline import length_km
from .prune import prune
from .survivability import ThreatField, candidate_pairs, segments_cost
from .vvco import default_scan_km, vvco
from .vvco._drop import _rescan_batch

#: Runs of up to this many waypoints are dropped by a drop-and-rescan move.
RESCAN_MAX_DROP = 3
#: A drop-and-rescan move re-places a neighbour on a grid of at most 12 x 12 points; on routes
#: of more than 40 waypoints (fields of thousands of threats) 6 x 6: each round tries every run,
#: so the fine grid made a 10,000-threat plan 1.2 s instead of 0.65 s for J lower by 0.016.
RESCAN_SCAN_N, RESCAN_SCAN_N_LONG, RESCAN_LONG_WAYPOINTS = 12, 6, 40
#: Basin hops (the options' ``hops``) are made on routes of at most this many waypoints, in
#: fields of at most this many threats. A hop shakes every waypoint at once, which on a long
#: route all but always ends worse (on three 1,000-threat fields, routes of 34-42 waypoints,
#: none of 15 was taken); and on 20,000 threats in 400 x 400 km (tools/bench_scale.py) 5 hops
#: lowered J by 0.11 for 0.2-0.35 s, over the issue's 2 s for that field.
HOP_MAX_WAYPOINTS, HOP_MAX_THREATS = 40, 5000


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
    its neighbours once the others are gone; the segments a .. b - 1 are replaced by a -> w -> b.

    A move is its neighbours a and b alone: the route after it is P[:a + 1], w, P[b:], whichever
    waypoint between them is said to be re-placed, and w is the best point between a and b. So
    each pair (a, b) is one row, the waypoint after the dropped run re-placed (re-placing the one
    before it gave the same routes at twice the cost)."""
    rows = []
    for d in range(1, max_drop + 1):
        for k0 in range(1, n - d - 1):
            k1 = k0 + d  # dropped: k0 .. k1 - 1, all interior; k1 re-placed between k0 - 1 and k1 + 1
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
    tx, ty = field.sites_km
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


#: A basin hop's VVCO is stopped after this many sweeps when its J is then more than
#: HOP_SCREEN_MARGIN above the best route's, and its end is pruned only when within
#: HOP_PRUNE_MARGIN of it: of 1,050 hops on 210 paper-like fields (5 a field), 182 were taken;
#: none of them was above by more than 0.29 after 3 sweeps, nor by more than 0.04 before
#: pruning, while 35 % (42 %) of all were, which these margins save.
HOP_SCREEN_SWEEPS, HOP_SCREEN_MARGIN, HOP_PRUNE_MARGIN = 3, 0.5, 0.1


@dataclass(frozen=True)
class HopResult:
    path_km: np.ndarray
    cost: float
    hops: int  # how many of the perturbed routes were taken (each lowered J)


def basin_hop(
    path_km,
    field: ThreatField,
    lower_km,
    upper_km,
    *,
    worst: bool = False,
    length_weight: float = 0.0,
    rel_tol: float = 1e-5,
    prune_tol: float = DEFAULT_PRUNE_TOL,
    hops: int = 5,
    scale_km: float | None = None,
    seed: int = 1,
    max_length_km: float | None = None,
) -> HopResult:
    """Monotonic basin hopping on ``path_km`` ((n, 2) km; start and goal never move): ``hops``
    times, every interior waypoint of the best route so far moved by a normal step of
    ``scale_km`` on each axis (default: 1.5 times the field's median sigma; kept in the area),
    then VVCO's first stage ("nearest") and pruning from there (cut short when
    :data:`HOP_SCREEN_SWEEPS` sweeps leave it far above); the route found replaces the best when
    its J is lower by more than ``rel_tol * max(1, J)`` (and, with ``max_length_km``, it is no
    longer than that: hops within a range limit). A route a waypoint-at-a-time
    step cannot leave (a waypoint on the wrong side of a threat, two waypoints where one
    segment would do) is left this way. ``seed`` makes it reproducible. (scipy's
    ``basinhopping`` works on a vector of fixed length; pruning changes the route's.)

    >>> f = ThreatField.from_arrays([[39, 43], [14, 16], [28, 32], [40, 24]], [3, 4, 5, 4], [1, 1, 1, 1])
    >>> P = [[0, 0], [20, 40], [60, 60]]  # between two threats
    >>> round(float(segments_cost(np.array(P[:-1]), np.array(P[1:]), f, False)[0].sum()), 3)
    0.898
    >>> r = basin_hop(P, f, [0, 0], [60, 60])
    >>> r.hops, round(r.cost, 3), r.path_km.round(1).tolist()  # round them all by the west edge
    (1, 0.002, [[0.0, 0.0], [0.0, 58.6], [60.0, 60.0]])
    """
    P = np.array(path_km, dtype=float).reshape(-1, 2)
    lo = np.asarray(lower_km, dtype=float)
    hi = np.asarray(upper_km, dtype=float)
    lam = float(length_weight)
    cost = float(_segment_costs(P, field, worst, lam).sum())
    if len(P) < 3 or not len(field) or hops < 1:
        return HopResult(P, cost, 0)
    scale = 1.5 * float(np.median(field.sigma_km)) if scale_km is None else float(scale_km)
    rng = np.random.default_rng(seed)
    taken = 0
    for _ in range(int(hops)):
        Q = P.copy()
        Q[1:-1] = np.clip(Q[1:-1] + rng.normal(0.0, scale, Q[1:-1].shape), lo, hi)
        v = vvco(Q, field, lo, hi, worst=worst, length_weight=lam, rel_tol=rel_tol, max_sweeps=HOP_SCREEN_SWEEPS)
        if v.cost > cost + HOP_SCREEN_MARGIN:
            continue
        v = vvco(v.path_km, field, lo, hi, worst=worst, length_weight=lam, rel_tol=rel_tol)
        if v.cost > cost + HOP_PRUNE_MARGIN:
            continue
        r = prune(v.path_km, field, lo, hi, worst=worst, length_weight=lam, tol=prune_tol, rel_tol=rel_tol)
        if r.cost < cost - rel_tol * max(1.0, cost) and (
            max_length_km is None or length_km(r.path_km) <= max_length_km
        ):
            P, cost, taken = r.path_km, r.cost, taken + 1
    return HopResult(P, cost, taken)


def escape_rescan(path_km, cost: float, *, field, lower_km, upper_km, worst, length_weight, rel_tol, search):
    """The default plan's drop-and-rescan moves on a route planned through (J ``cost``): at
    most :data:`RESCAN_MAX_DROP` waypoints dropped a move, then VVCO's polish with ``search``:
    (path, moves, J), the path unchanged unless J fell."""
    kw = dict(worst=worst, length_weight=length_weight, rel_tol=rel_tol)
    long = len(path_km) > RESCAN_LONG_WAYPOINTS
    r = drop_rescan(
        path_km, field, lower_km, upper_km, max_drop=RESCAN_MAX_DROP,
        scan_max_n=RESCAN_SCAN_N_LONG if long else RESCAN_SCAN_N, **kw,
    )  # fmt: skip
    return _polished(path_km, cost, r.path_km, r.cost, r.moves, field, lower_km, upper_km, search, kw)


def escape_hops(
    path_km, cost: float, *, field, lower_km, upper_km, worst, length_weight, rel_tol, search, hops, prune_tol,
    max_length_km=None,
):  # fmt: skip
    """The default plan's basin hops (:func:`basin_hop`, ``hops`` of them) on its final route
    (J ``cost``; routes of up to :data:`HOP_MAX_WAYPOINTS` waypoints), then VVCO's polish with
    ``search`` when one was taken: (path, hops taken, J), the path unchanged unless J fell; none
    on fields of over :data:`HOP_MAX_THREATS` threats. With ``max_length_km``, every route taken
    is within it (:func:`basin_hop`; the polish only when it stays within)."""
    if len(path_km) > HOP_MAX_WAYPOINTS or len(field) > HOP_MAX_THREATS:
        return path_km, 0, cost
    kw = dict(worst=worst, length_weight=length_weight, rel_tol=rel_tol)
    h = basin_hop(path_km, field, lower_km, upper_km, prune_tol=prune_tol, hops=hops, max_length_km=max_length_km, **kw)
    return _polished(path_km, cost, h.path_km, h.cost, h.hops, field, lower_km, upper_km, search, kw, max_length_km)


def _polished(path_km, cost, moved_km, moved_cost, moves, field, lower_km, upper_km, search, kw, max_length_km=None):
    """``moved_km`` (J ``moved_cost``, after ``moves`` moves) polished by VVCO with ``search``
    (the polish kept when lower and within ``max_length_km``, if set) and taken when it is lower
    than ``path_km``'s ``cost``: (path, moves taken, J)."""
    if moves == 0:
        return path_km, 0, cost
    v = vvco(moved_km, field, lower_km, upper_km, search=search, **kw)
    within = max_length_km is None or length_km(v.path_km) <= max_length_km
    P, J = (v.path_km, v.cost) if v.cost <= moved_cost and within else (moved_km, moved_cost)
    return (P, moves, J) if J < cost else (path_km, 0, cost)
