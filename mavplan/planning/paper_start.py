"""The paper's start (issue 12: a plan never worse than ``--paper``;
``PlanOptions(paper_start=True)``, ``mavplan plan --paper-start``): the paper's step 1 route,
the roadmap's shortest, optimised as the paper does (VVCO with a global scan on every waypoint,
:func:`paper_start_route`) but on a coarser grid, then pruned and polished, then given the
plan's basin hops (:func:`paper_start_plan`). The default plan's starts go round the threats;
this one goes through them first, and its spare waypoints leave basins a pruned route is held
in. Pure: arrays in, arrays out. Units: km.
"""

from __future__ import annotations

from .basin import HOP_MAX_THREATS, escape_hops
from .prune import prune
from .roadmap import shortest_route
from .survivability import ThreatField, path_cost
from .vvco import vvco

#: The paper's start (issue 12: never worse than ``--paper``; ``PlanOptions(paper_start=True)``):
#: the paper's step 1 route, optimised by VVCO with a global scan of at most this many points a
#: side on all its waypoints (``--paper`` scans up to 64), stopped when a sweep gains less than
#: PAPER_START_REL_TOL * J, then pruned and polished by VVCO with a global scan of at most
#: PAPER_START_POLISH_N points a side. Chosen on 800 paper-like fields (seeds 500-999 and the
#: 300 held-out ones of tools/bench_fields.py): the default plan is worse than ``--paper`` on 13,
#: with this start on none; 12 points a side: 4; the first stage to 1e-2: 3; every second
#: waypoint of the route only: 8; the polish with the nearest minimum instead: 1.
PAPER_START_SCAN_N, PAPER_START_REL_TOL, PAPER_START_POLISH_N = 16, 1e-3, 16
#: ... on routes of at most this many waypoints, in fields of at most HOP_MAX_THREATS threats
#: (a global scan of every waypoint of a long route costs more than the rest of the plan).
PAPER_START_MAX_WAYPOINTS = 60


def paper_start_route(path_km, field: ThreatField, lower_km, upper_km, *, worst, length_weight, rel_tol, prune_tol):
    """The paper's step 2 on its own start, cheaper: VVCO with a global scan of
    :data:`PAPER_START_SCAN_N` points a side on every waypoint of ``path_km`` (the roadmap's
    shortest route), then pruning and VVCO's global polish (:data:`PAPER_START_POLISH_N` points a
    side): (VVCO's first result, the route, its J, waypoints pruned), or None on a route of over
    :data:`PAPER_START_MAX_WAYPOINTS` waypoints or a field of over :data:`HOP_MAX_THREATS`
    threats. Unlike the default's first stage, every waypoint of the unpruned route scans: a
    route with spare waypoints leaves basins the pruned one is held in.

    >>> f = ThreatField.from_arrays([[50.0, 50.0]], [10.0], [0.9])
    >>> P = [[0.0, 50.0], [30.0, 50.0], [70.0, 50.0], [100.0, 50.0]]  # through the threat
    >>> v, route, J, pruned = paper_start_route(P, f, [0, 0], [100, 100], worst=False, length_weight=0.0,
    ...                                        rel_tol=1e-5, prune_tol=1e-3)
    >>> round(float(v.history[0]), 2), J < 0.01, len(route) == len(P) - pruned  # round the threat
    (2.56, True, True)
    """
    if len(path_km) > PAPER_START_MAX_WAYPOINTS or len(field) > HOP_MAX_THREATS:
        return None
    kw = dict(worst=worst, length_weight=length_weight)
    v = vvco(
        path_km, field, lower_km, upper_km, search="global", scan_max_n=PAPER_START_SCAN_N, rel_tol=PAPER_START_REL_TOL,
        **kw,
    )  # fmt: skip
    r = prune(v.path_km, field, lower_km, upper_km, tol=prune_tol, rel_tol=rel_tol, **kw)
    w = vvco(
        r.path_km, field, lower_km, upper_km, rel_tol=rel_tol, search="global", scan_max_n=PAPER_START_POLISH_N, **kw
    )
    return v, w.path_km, path_cost(w.path_km, field, worst, length_weight), r.removed


def paper_start_plan(
    roadmap, edge_length_km, field: ThreatField, lower_km, upper_km, *, worst, length_weight, rel_tol, prune_tol,
    hops, search,
):  # fmt: skip
    """The paper's start as a plan makes it: the roadmap's shortest route
    (:func:`~mavplan.planning.roadmap.shortest_route` by ``edge_length_km``, on a graph of its
    own, so that it is safe beside a plan on another thread),
    :func:`paper_start_route` on it, then ``hops`` basin hops
    (:func:`mavplan.planning.basin.escape_hops`, polished with ``search``): (route,
    (J, path, sweeps, history, pruned, hops)), or (route, None) on a route or field too large."""
    path0 = shortest_route(roadmap, edge_length_km)
    kw = dict(worst=worst, length_weight=float(length_weight), rel_tol=rel_tol)
    got = paper_start_route(path0, field, lower_km, upper_km, prune_tol=prune_tol, **kw)
    if got is None:
        return path0, None
    v, path, cost, pruned = got
    taken = 0
    if hops:
        path, taken, cost = escape_hops(
            path, cost, hops=hops, prune_tol=prune_tol, field=field, lower_km=lower_km, upper_km=upper_km,
            search=search, **kw,
        )  # fmt: skip
    return path0, (cost, path, v.sweeps, v.history, pruned, taken)
