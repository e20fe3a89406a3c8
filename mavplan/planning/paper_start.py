"""The paper's start (issue 12: a plan never worse than ``--paper``; on by default,
``PlanOptions(paper_start=False)`` and ``mavplan plan --no-paper-start`` leave it out):
``--paper``'s own plan, made beside the default's (:func:`paper_plan`): the paper's step 1
route, the roadmap's shortest, optimised by VVCO with the plan's search on every waypoint, not
pruned. The default keeps it when it ends lower than its other routes, so the default's J is
never above ``--paper``'s: the same computation on the same arrays gives the same route to the
bit. Pure: arrays in, arrays out. Units: km.
"""

from __future__ import annotations

from .basin import HOP_MAX_THREATS
from .beside import beside
from .prune import prune
from .roadmap import shortest_route
from .survivability import ThreatField, path_cost
from .vvco import vvco

#: ``--paper``'s plan is made beside the default on shortest routes of at most this many
#: waypoints, in fields of at most HOP_MAX_THREATS threats: VVCO with the global scan on every
#: waypoint of a long route costs more than the rest of the plan (paper-like fields of 100
#: threats in 400 km have shortest routes of 20-31 waypoints).
PAPER_START_MAX_WAYPOINTS = 60


def paper_plan(
    roadmap, edge_length_km, field: ThreatField, lower_km, upper_km, *, worst, length_weight, rel_tol, search
):  # fmt: skip
    """``--paper``'s plan on this roadmap: the shortest route
    (:func:`~mavplan.planning.roadmap.shortest_route` by ``edge_length_km``, on a graph of its
    own) and VVCO on it with ``search``, as ``PlanOptions(paper=True, search=search)`` makes it:
    (route, (J, path, sweeps, history, 0)), or (route, None) on a route of over
    :data:`PAPER_START_MAX_WAYPOINTS` waypoints or a field of over :data:`HOP_MAX_THREATS`
    threats. A module-level function of arrays, so that it runs in the helper process
    (:mod:`~mavplan.planning.beside`) as well as here.

    >>> import numpy as np
    >>> from mavplan.planning.roadmap import build_roadmap
    >>> f = ThreatField.from_arrays([[50.0, 50.0], [30.0, 60.0], [70.0, 40.0]], [10.0, 5.0, 5.0], [0.9] * 3)
    >>> rm = build_roadmap(f.xy_km, np.array([0.0, 0.0]), np.array([100.0, 100.0]), (5, 5), (95, 95))
    >>> a, b = rm.nodes_km[rm.edges[:, 0]], rm.nodes_km[rm.edges[:, 1]]
    >>> route, (J, path, sweeps, history, pruned) = paper_plan(rm, np.hypot(*(b - a).T), f, [0, 0], [100, 100],
    ...     worst=False, length_weight=0.0, rel_tol=1e-5, search="global")
    >>> len(path) == len(route), J <= history[0], pruned
    (True, True, 0)
    """
    path0 = shortest_route(roadmap, edge_length_km)
    if len(path0) > PAPER_START_MAX_WAYPOINTS or len(field) > HOP_MAX_THREATS:
        return path0, None
    lam = float(length_weight)
    v = vvco(path0, field, lower_km, upper_km, worst=worst, length_weight=lam, rel_tol=rel_tol, search=search)
    return path0, (path_cost(v.path_km, field, worst, lam), v.path_km, v.sweeps, v.history, 0)


def begin_paper_plan(roadmap, edge_length_km, field: ThreatField, lower_km, upper_km, **kw):
    """:func:`paper_plan` begun beside the caller (:func:`~mavplan.planning.beside.beside`: in
    the helper process when there is one; its ``result()`` gives :func:`paper_plan`'s), or None
    in a field of over :data:`HOP_MAX_THREATS` threats (its arrays are not sent)."""
    if len(field) > HOP_MAX_THREATS:
        return None
    return beside(paper_plan, roadmap, edge_length_km, field, lower_km, upper_km, **kw)


def pruned_and_polished(path_km, cost, field: ThreatField, lower_km, upper_km, *, worst, length_weight, rel_tol,
                        prune_tol, search):  # fmt: skip
    """``--paper``'s route ``path_km`` (of J ``cost``) pruned and polished by VVCO with
    ``search``, as the default's own routes are, when it has ended lowest: (J, path, waypoints
    pruned) of the polished route when it is lower, else ``(cost, path_km, 0)``.

    >>> import numpy as np
    >>> f = ThreatField.from_arrays([[50.0, 50.0]], [10.0], [0.9])
    >>> P = np.array([[0.0, 50.0], [30.0, 20.0], [50.0, 15.0], [70.0, 20.0], [100.0, 50.0]])
    >>> J = path_cost(P, f)
    >>> J2, path, pruned = pruned_and_polished(P, J, f, [0, 0], [100, 100], worst=False, length_weight=0.0,
    ...                                        rel_tol=1e-5, prune_tol=1e-3, search="global")
    >>> J2 < J, len(path) == len(P) - pruned
    (True, True)
    """
    kw = dict(worst=worst, length_weight=float(length_weight))
    r = prune(path_km, field, lower_km, upper_km, tol=prune_tol, rel_tol=rel_tol, **kw)
    if not r.removed:
        return cost, path_km, 0
    v = vvco(r.path_km, field, lower_km, upper_km, rel_tol=rel_tol, search=search, **kw)
    J = path_cost(v.path_km, field, worst, length_weight)
    return (J, v.path_km, r.removed) if J < cost else (cost, path_km, 0)
