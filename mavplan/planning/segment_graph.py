"""A step 1 route in the true cost: Dijkstra over straight segments between roadmap nodes.

The Voronoi roadmap's Dijkstra (:mod:`mavplan.planning.roadmap`) sums an exposure over short
ridge edges, so it cannot see what the objective rewards: one long straight segment across a
gap costs each threat once, where the ridges round it count the same threats again on every
edge. This graph joins every roadmap node to every other within :data:`REACH_SPACINGS` node
spacings (and keeps the roadmap's own edges), and prices each join by its exact J = -ln S
(eq. 2, 4, the threats summed, or the worst one) plus the length term. A route's cost in it is
its J, so Dijkstra gives the lowest-J route through roadmap nodes; the Voronoi route is one of
the graph's paths, so this one is never worse in J (to the graph's cut-off,
:data:`GRAPH_PK_CUTOFF`).

The joins are priced lazily, as Dijkstra reaches them, each sum stopped as soon as it exceeds
what could still improve the node it leads to (every term is >= 0), and over the threats that
can reach a join from its node only. Issue 12, measured on 150 paper-like fields (seeds 0-29,
1000-1029, 2000-2029, 3000-3059): planned through beside the Voronoi route, the default plan
is within 0.1 of the best of 50 restarts on 142 instead of 134 (docs/benchmarks.md). Pure: arrays in, arrays out.
Units: km.
"""

from __future__ import annotations

import numba
import numpy as np

from .roadmap import Roadmap
from .survivability import ThreatField

#: Nodes are joined to the nodes within this many node spacings (sqrt(area / nodes)). On seeds
#: 0-29 and 1000-1029 the graph's route alone, planned through, came within 0.1 of the best of
#: 50 restarts on 49 of 60 fields with joins up to 2.1 spacings, 54-56 with 3.2-4.2, and 47 with
#: every pair joined (10x the work): long joins are priced well, but Dijkstra then favours
#: crossings that VVCO cannot hold.
REACH_SPACINGS = 3.2
#: The graph's culling: a threat is left out of a join's sum where its kill probability is
#: below this at closest approach (each such term is below 1e-6; the route is only a start).
GRAPH_PK_CUTOFF = 1e-6
#: Larger roadmaps (fields of some 1,500 threats and more) get no graph route: it is built and
#: searched in O(nodes^2) (a dense edge mask, a linear scan for Dijkstra's next node); at 1,000
#: threats (2,000 nodes) it takes 39 ms of a 0.19 s plan.
MAX_NODES = 3000
#: Length weight (1/km) always added: ties between equally safe joins go to the shorter one.
TIE_LENGTH_WEIGHT = 1e-5


@numba.njit(cache=True, nogil=True)
def _join_cost(ax, ay, bx, by, tx, ty, kappa, pk, qcut, idx, lo, hi, worst, lam, cap):
    """J of the segment a -> b over the threats idx[lo:hi] plus ``lam`` per km; inf as soon as
    it exceeds ``cap``. (The closest-approach cost of survivability's ``_pair_cost``, inlined
    with the segment's terms hoisted out of the loop: built on ``_pair_cost`` or the global
    scan's ``_capped_cost``, the graph's route took 1.6 ms instead of 1.1 on paper-400km.)"""
    ex = bx - ax
    ey = by - ay
    L2 = ex * ex + ey * ey
    J = lam * np.sqrt(L2)
    if J > cap:
        return np.inf
    worst_J = 0.0
    for m in range(lo, hi):
        k = idx[m]
        rx = tx[k] - ax
        ry = ty[k] - ay
        t = 0.0
        if L2 > 0.0:
            t = min(1.0, max(0.0, (rx * ex + ry * ey) / L2))
        vx = rx - t * ex
        vy = ry - t * ey
        q = kappa[k] * (vx * vx + vy * vy)
        if q > qcut[k]:
            continue
        u = min(pk[k] * np.exp(-q), 1.0 - 1e-12)
        c = -np.log1p(-u)
        if worst:
            worst_J = max(worst_J, c)
            if J + worst_J > cap:
                return np.inf
        else:
            J += c
            if J > cap:
                return np.inf
    return J + worst_J


@numba.njit(cache=True, nogil=True)
def _lazy_dijkstra(
    nx, ny, ptr, nbr, jlen, jedge, max_join, tptr, tidx, start, goal, tx, ty, kappa, pk, qcut, worst, lam
):
    """Dijkstra from ``start`` over the joins nbr[ptr[u]:ptr[u+1]] of each node u (those no
    longer than ``max_join`` km, and the roadmap's edges ``jedge``), priced when reached (over
    its threats tidx[tptr[u]:tptr[u+1]]); stops at ``goal``. Returns the predecessors (-1: not
    reached)."""
    n = nx.shape[0]
    dist = np.full(n, np.inf)
    pred = np.full(n, -1, dtype=np.int64)
    done = np.zeros(n, dtype=np.bool_)
    dist[start] = 0.0
    while True:
        u = -1
        best = np.inf
        for i in range(n):
            if not done[i] and dist[i] < best:
                best = dist[i]
                u = i
        if u < 0 or u == goal:
            break
        done[u] = True
        for m in range(ptr[u], ptr[u + 1]):
            v = nbr[m]
            if done[v] or (jlen[m] > max_join and not jedge[m]):
                continue
            cap = min(dist[v], dist[goal]) - dist[u]
            if cap <= 0.0:
                continue
            c = _join_cost(
                nx[u], ny[u], nx[v], ny[v], tx, ty, kappa, pk, qcut, tidx, tptr[u], tptr[u + 1], worst, lam, cap
            )
            if dist[u] + c < dist[v]:
                dist[v] = dist[u] + c
                pred[v] = u
    return pred


class SegmentGraph:
    """The joins of a roadmap's nodes and the threats each node's joins can meet, built once;
    :meth:`route` for any length weight."""

    def __init__(self, roadmap: Roadmap, field: ThreatField, lower_km, upper_km, worst: bool = False):
        self.roadmap, self.field, self.worst = roadmap, field, bool(worst)
        N = np.ascontiguousarray(roadmap.nodes_km, dtype=float)
        n = len(N)
        area = float(np.prod(np.asarray(upper_km, dtype=float) - np.asarray(lower_km, dtype=float)))
        self.reach_km = REACH_SPACINGS * np.sqrt(max(area, 0.0) / max(n, 1))
        self._ptr, self._nbr, self._jlen, self._jedge, longest = _joins(
            N, roadmap.edges.astype(np.int64), self.reach_km
        )
        self._qcut = np.log(np.maximum(field.pk_max / GRAPH_PK_CUTOFF, 1.0))
        rcut = np.sqrt(self._qcut / field.kappa)
        self._tptr, self._tidx = _threat_lists(N, longest, np.ascontiguousarray(field.xy_km, dtype=float), rcut)
        self._N = N
        self._nx, self._ny = np.ascontiguousarray(N[:, 0]), np.ascontiguousarray(N[:, 1])

    def route(self, length_weight: float = 0.0, reach: float = 1.0) -> np.ndarray:
        """The lowest-cost route (J plus ``length_weight`` per km, plus :data:`TIE_LENGTH_WEIGHT`)
        from start to goal: (k, 2) km, start and goal included. ``reach``: joins only up to that
        fraction of :attr:`reach_km` (the roadmap's edges always)."""
        rm, f, N = self.roadmap, self.field, self._N
        pred = _lazy_dijkstra(
            self._nx, self._ny, self._ptr, self._nbr, self._jlen, self._jedge,
            float(reach) * self.reach_km, self._tptr, self._tidx, int(rm.start),
            int(rm.goal), *f.sites_km, f.kappa, f.pk_max, self._qcut, self.worst,
            float(length_weight) + TIE_LENGTH_WEIGHT,
        )  # fmt: skip
        if rm.goal != rm.start and pred[rm.goal] < 0:
            raise RuntimeError("the segment graph does not connect start and goal")
        ids = [int(rm.goal)]
        while ids[-1] != rm.start:
            ids.append(int(pred[ids[-1]]))
        return N[ids[::-1]].copy()


@numba.njit(cache=True, nogil=True)
def _joins(nodes_km, edges, reach_km):
    """CSR lists (ptr, nbr) of each node's joins: the nodes within ``reach_km`` and its roadmap
    edges, with each join's length (km) and whether it is a roadmap edge; and each node's
    longest join (km). (Every pair tested: MAX_NODES nodes at most.)"""
    n = nodes_km.shape[0]
    edge = np.zeros((n, n), dtype=np.bool_)
    for e in range(edges.shape[0]):
        edge[edges[e, 0], edges[e, 1]] = True
        edge[edges[e, 1], edges[e, 0]] = True
    ptr = np.zeros(n + 1, dtype=np.int64)
    longest = np.zeros(n)
    r2 = reach_km * reach_km
    for sweep in range(2):
        if sweep == 1:
            nbr = np.empty(ptr[n], dtype=np.int64)
            jlen = np.empty(ptr[n])
            jedge = np.empty(ptr[n], dtype=np.bool_)
        for u in range(n):
            c = 0
            for v in range(n):
                dx = nodes_km[v, 0] - nodes_km[u, 0]
                dy = nodes_km[v, 1] - nodes_km[u, 1]
                d2 = dx * dx + dy * dy
                if v != u and (d2 <= r2 or edge[u, v]):
                    if sweep == 1:
                        nbr[ptr[u] + c] = v
                        jlen[ptr[u] + c] = np.sqrt(d2)
                        jedge[ptr[u] + c] = edge[u, v]
                        longest[u] = max(longest[u], np.sqrt(d2))
                    c += 1
            if sweep == 0:
                ptr[u + 1] = ptr[u] + c
    return ptr, nbr, jlen, jedge, longest


@numba.njit(cache=True, nogil=True)
def _threat_lists(nodes_km, reach_km, xy_km, rcut_km):
    """CSR lists (ptr, idx) of the threats within ``reach_km[u] + rcut_km[k]`` of node u: every
    threat that can count on a join from u (no longer than reach_km[u]), in increasing order.
    (Every pair tested: the graph is built for MAX_NODES nodes at most.)"""
    n = nodes_km.shape[0]
    m = xy_km.shape[0]
    ptr = np.zeros(n + 1, dtype=np.int64)
    for sweep in range(2):
        if sweep == 1:
            idx = np.empty(ptr[n], dtype=np.int64)
        for u in range(n):
            c = 0
            for k in range(m):
                dx = xy_km[k, 0] - nodes_km[u, 0]
                dy = xy_km[k, 1] - nodes_km[u, 1]
                r = reach_km[u] + rcut_km[k]
                if dx * dx + dy * dy <= r * r:
                    if sweep == 1:
                        idx[ptr[u] + c] = k
                    c += 1
            if sweep == 0:
                ptr[u + 1] = ptr[u] + c
    return ptr, idx
