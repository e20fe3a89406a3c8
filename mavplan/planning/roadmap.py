"""Step 1 of the paper: a Voronoi roadmap of the threat sites and Dijkstra's shortest route.

The roadmap's edges are the Voronoi ridges (every point of one is equidistant from the two
sites it separates), clipped to the area, plus the stretches of the area's border between
the points where ridges meet it. Far "ghost" sites on a ring around the area close every
threat's cell, so no ridge is infinite. The start and the goal are joined to every node on
the boundary of the cell they lie in (a cell is convex, so those joins cross no ridge), and
to each other when they share a cell.

Edge costs: ``length`` (km, the paper's) or ``exposure``: the edge's J = -ln S plus
``length_weight`` per km, so a route's Dijkstra cost is its -ln S (independent threats).
Pure: arrays in, arrays out. Units: km.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import Voronoi, cKDTree

from ..errors import PlanningError
from .survivability import ThreatField, segments_cost

EDGE_COSTS = ("exposure", "length")
#: Length weight (1/km) of the exposure cost: breaks ties between equally safe routes.
EXPOSURE_LENGTH_WEIGHT = 1e-5
_MERGE_KM = 1e-9


@dataclass(frozen=True)
class Roadmap:
    """Nodes (k, 2) km and undirected edges (e, 2) node indices; ``start``/``goal`` are node ids.

    ``edge_sites[e]`` holds the two threat sites (indices into the site array) a ridge edge
    separates, or (-1, -1) for border edges and the start/goal joins.
    """

    nodes_km: np.ndarray
    edges: np.ndarray
    edge_sites: np.ndarray
    sites_km: np.ndarray
    start: int
    goal: int

    @property
    def ridge_mask(self) -> np.ndarray:
        return self.edge_sites[:, 0] >= 0


def build_roadmap(sites_km, lower_km, upper_km, start_km, goal_km) -> Roadmap:
    """Voronoi roadmap of ``sites_km`` ((m, 2), km) clipped to the box, with start and goal joined."""
    lo = np.asarray(lower_km, dtype=float)
    hi = np.asarray(upper_km, dtype=float)
    start = np.asarray(start_km, dtype=float)
    goal = np.asarray(goal_km, dtype=float)
    sites = _unique_rows(np.asarray(sites_km, dtype=float).reshape(-1, 2))
    m = len(sites)
    corners = np.array([lo, [hi[0], lo[1]], hi, [lo[0], hi[1]]], dtype=float)
    # ridge segments clipped to the area, with the two cells each separates
    seg_a = np.zeros((0, 2))
    seg_b = np.zeros((0, 2))
    seg_cells = np.zeros((0, 2), dtype=np.int64)
    if m >= 1:
        center = 0.5 * (lo + hi)
        extent = max(float(np.max(hi - lo)), 2.0 * float(np.max(np.abs(sites - center))))
        ang = np.linspace(0.0, 2.0 * np.pi, 16, endpoint=False)
        ghosts = center + 10.0 * extent * np.c_[np.cos(ang), np.sin(ang)]
        vor = Voronoi(np.vstack([sites, ghosts]))
        rp = vor.ridge_points
        rv = np.array(vor.ridge_vertices, dtype=np.int64)
        keep = ((rp[:, 0] < m) | (rp[:, 1] < m)) & (rv[:, 0] >= 0) & (rv[:, 1] >= 0)
        rp, rv = rp[keep], rv[keep]
        a, b, inside = _clip_segments(vor.vertices[rv[:, 0]], vor.vertices[rv[:, 1]], lo, hi)
        seg_a, seg_b = a[inside], b[inside]
        # a ghost cell is no threat's cell: mark it -1
        seg_cells = np.where(rp[inside] < m, rp[inside], -1)
    # border stretches between the points where ridges meet the border, and the corners
    ends = np.vstack([seg_a, seg_b])
    on_border = _on_border(ends, lo, hi)
    ring = np.vstack([corners, ends[on_border]])
    s_ring = _perimeter_param(ring, lo, hi)
    order = np.argsort(s_ring, kind="stable")
    ring, s_ring = ring[order], s_ring[order]
    nxt = np.roll(np.arange(len(ring)), -1)
    total = 2.0 * float(np.sum(hi - lo))
    s_next = np.where(nxt == 0, s_ring[0] + total, s_ring[nxt])
    long_enough = s_next - s_ring > _MERGE_KM
    border_a, border_b = ring[long_enough], ring[nxt][long_enough]
    tree = cKDTree(sites) if m else None
    mids = _point_at(0.5 * (s_ring + s_next)[long_enough], lo, hi)
    border_cell = tree.query(mids)[1].astype(np.int64) if tree is not None else np.zeros(len(mids), np.int64)
    # nodes: all end points, near-duplicates merged
    all_a = np.vstack([seg_a, border_a])
    all_b = np.vstack([seg_b, border_b])
    pts = np.vstack([all_a, all_b, start[None], goal[None]])
    first, inv = _group_rows(np.round(pts / _MERGE_KM).astype(np.int64))
    # renumber nodes in order of first appearance (deterministic, independent of key order)
    rank = np.empty(len(first), dtype=np.int64)
    rank[np.argsort(first, kind="stable")] = np.arange(len(first))
    node_of = rank[inv]
    nodes = np.empty((len(first), 2))
    nodes[node_of] = pts
    ne = len(all_a)
    ia, ib = node_of[:ne], node_of[ne : 2 * ne]
    i_start, i_goal = int(node_of[2 * ne]), int(node_of[2 * ne + 1])
    cells_ab = np.vstack([seg_cells, np.c_[border_cell, border_cell]])
    # which node bounds which cell: (node, cell) pairs
    nc_node = np.r_[ia, ia, ib, ib]
    nc_cell = np.r_[cells_ab[:, 0], cells_ab[:, 1], cells_ab[:, 0], cells_ab[:, 1]]
    cell_s = int(tree.query(start)[1]) if tree is not None else 0
    cell_g = int(tree.query(goal)[1]) if tree is not None else 0
    join_s = np.unique(nc_node[nc_cell == cell_s])
    join_g = np.unique(nc_node[nc_cell == cell_g])
    edges = [np.c_[ia, ib], np.c_[np.full(len(join_s), i_start), join_s], np.c_[np.full(len(join_g), i_goal), join_g]]
    sites_of = [
        np.where((seg_cells >= 0).all(axis=1)[:, None], seg_cells, -1),
        np.full((len(border_a) + len(join_s) + len(join_g), 2), -1),
    ]
    if cell_s == cell_g:
        edges.append(np.array([[i_start, i_goal]]))
        sites_of.append(np.array([[-1, -1]]))
    E = np.vstack(edges).astype(np.int64)
    ES = np.vstack(sites_of).astype(np.int64)
    ok = E[:, 0] != E[:, 1]
    return Roadmap(nodes, E[ok], ES[ok], sites, i_start, i_goal)


def edge_costs(
    roadmap: Roadmap,
    field: ThreatField,
    cost: str = "exposure",
    worst: bool = False,
    length_weight: float = EXPOSURE_LENGTH_WEIGHT,
) -> np.ndarray:
    """Cost of every roadmap edge: its length (km) or its J plus ``length_weight`` per km."""
    a = roadmap.nodes_km[roadmap.edges[:, 0]]
    b = roadmap.nodes_km[roadmap.edges[:, 1]]
    length = np.hypot(*(b - a).T)
    if cost == "length":
        return length
    if cost != "exposure":
        raise PlanningError(f"cost must be one of {EDGE_COSTS}, got {cost!r}")
    return segments_cost(a, b, field, worst)[0] + length_weight * length


def shortest_route(roadmap: Roadmap, weights: np.ndarray) -> np.ndarray:
    """Dijkstra from start to goal over the roadmap; the route's nodes as (n, 2) km, start and goal included."""
    return roadmap.nodes_km[shortest_path_nodes(roadmap, weights)]


def diverse_routes(roadmap: Roadmap, weights: np.ndarray, k: int, penalty: float = 1.0) -> list[np.ndarray]:
    """``k`` routes from start to goal: Dijkstra's, then each next one Dijkstra's with every edge
    the earlier routes used costing ``1 + penalty`` times more per use, so that they take other
    ways round the threats (other basins for step 2). Routes as (n, 2) km; repeats dropped."""
    return RouteGraph(roadmap).diverse_routes(weights, k, penalty)


def shortest_path_nodes(roadmap: Roadmap, weights: np.ndarray) -> np.ndarray:
    """Dijkstra from start to goal over the roadmap; the route's node ids, start and goal included."""
    return RouteGraph(roadmap).route_nodes(weights)


class RouteGraph:
    """A roadmap's graph, its sparse structure built once: Dijkstra's route for any edge
    weights, and :meth:`diverse_routes`, the routes of
    :func:`diverse_routes`, without rebuilding the graph for each."""

    def __init__(self, roadmap: Roadmap):
        self.roadmap = roadmap
        n = len(roadmap.nodes_km)
        i, j = roadmap.edges[:, 0], roadmap.edges[:, 1]
        key = np.r_[i, j] * n + np.r_[j, i]
        uniq, self._slot = np.unique(key, return_inverse=True)  # parallel edges share a slot (summed)
        self._slot = self._slot.reshape(-1)
        self._indices = (uniq % n).astype(np.int32)
        self._indptr = np.searchsorted(uniq // n, np.arange(n + 1)).astype(np.int32)
        self._n_slots = len(uniq)
        # the edge a step between two nodes counts as used: the last edge joining them
        ukey = np.minimum(i, j) * n + np.maximum(i, j)
        order = np.argsort(ukey, kind="stable")
        last = np.r_[ukey[order][1:] != ukey[order][:-1], True]
        self._ukeys, self._uedge = ukey[order][last], order[last]
        self._n = n

    def route_nodes(self, weights) -> np.ndarray:
        """Dijkstra from start to goal with these edge weights: the route's node ids."""
        rm, n = self.roadmap, self._n
        w = np.maximum(np.asarray(weights, dtype=float), 1e-300)
        data = np.bincount(self._slot, weights=np.r_[w, w], minlength=self._n_slots)
        g = csr_matrix((data, self._indices, self._indptr), shape=(n, n))
        dist, pred = dijkstra(g, directed=True, indices=rm.start, return_predecessors=True, min_only=False)
        if not np.isfinite(dist[rm.goal]):
            raise RuntimeError("the roadmap does not connect start and goal")
        route = [rm.goal]
        while route[-1] != rm.start:
            route.append(int(pred[route[-1]]))
        return np.array(route[::-1], dtype=np.int64)

    def diverse_routes(self, weights, k: int, penalty: float = 1.0) -> list[np.ndarray]:
        """``k`` routes: Dijkstra's, then each next one with the edges the earlier ones used
        costing ``1 + penalty`` times more per use; repeats dropped. Routes as (n, 2) km."""
        w = np.asarray(weights, dtype=float)
        used = np.zeros(len(w))
        routes, seen = [], set()
        for _ in range(int(k)):
            ids = self.route_nodes(w * (1.0 + penalty * used))
            a, b = ids[:-1], ids[1:]
            e = self._uedge[np.searchsorted(self._ukeys, np.minimum(a, b) * self._n + np.maximum(a, b))]
            np.add.at(used, e, 1.0)
            t = tuple(int(x) for x in ids)
            if t not in seen:
                seen.add(t)
                routes.append(self.roadmap.nodes_km[ids])
        return routes


# --------------------------------------------------------------------------- geometry helpers


def _unique_rows(x):
    """The distinct rows of ``x`` ((n, 2)) in lexicographic order: ``np.unique(x, axis=0)``
    without its structured-array sort (5x faster on 100,000 sites)."""
    x = x[np.lexsort((x[:, 1], x[:, 0]))]
    keep = np.ones(len(x), dtype=bool)
    keep[1:] = (x[1:] != x[:-1]).any(axis=1)
    return x[keep]


def _group_rows(key):
    """Groups of equal rows of ``key`` ((n, 2) int): (first index of each group, group of each
    row), the groups in lexicographic order, as ``np.unique(key, axis=0, return_index=True,
    return_inverse=True)`` gives them."""
    order = np.lexsort((key[:, 1], key[:, 0]))
    k = key[order]
    new = np.ones(len(k), dtype=bool)
    new[1:] = (k[1:] != k[:-1]).any(axis=1)
    inv = np.empty(len(k), dtype=np.int64)
    inv[order] = np.cumsum(new) - 1
    return np.minimum.reduceat(order, np.flatnonzero(new)), inv


def _clip_segments(a, b, lo, hi):
    """Liang-Barsky clip of segments a[k]-b[k] to the box: (a', b', inside)."""
    a = np.ascontiguousarray(a, dtype=float).reshape(-1, 2)
    b = np.ascontiguousarray(b, dtype=float).reshape(-1, 2)
    return _clip_kernel(a, b, float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))


@numba.njit(cache=True, nogil=True)
def _clip_kernel(a, b, lox, loy, hix, hiy):
    """:func:`_clip_segments`, a segment at a time: each side's entry (p < 0) raises t0, its exit
    (p > 0) lowers t1, a segment parallel to a side and outside it (p == 0, q < 0) is out."""
    n = a.shape[0]
    ca = np.empty((n, 2))
    cb = np.empty((n, 2))
    inside = np.ones(n, dtype=np.bool_)
    for k in range(n):
        dx = b[k, 0] - a[k, 0]
        dy = b[k, 1] - a[k, 1]
        t0 = 0.0
        t1 = 1.0
        for p, q in ((-dx, a[k, 0] - lox), (dx, hix - a[k, 0]), (-dy, a[k, 1] - loy), (dy, hiy - a[k, 1])):
            if p == 0.0:
                if q < 0.0:
                    inside[k] = False  # parallel to that side and outside it
            elif p < 0.0:
                t0 = max(t0, q / p)
            else:
                t1 = min(t1, q / p)
        if not t1 - t0 > 0.0:
            inside[k] = False
        ca[k, 0] = min(max(a[k, 0] + t0 * dx, lox), hix)
        ca[k, 1] = min(max(a[k, 1] + t0 * dy, loy), hiy)
        cb[k, 0] = min(max(a[k, 0] + t1 * dx, lox), hix)
        cb[k, 1] = min(max(a[k, 1] + t1 * dy, loy), hiy)
    return ca, cb, inside


def _on_border(p, lo, hi, tol=1e-9):
    return (np.abs(p - lo) <= tol).any(axis=1) | (np.abs(p - hi) <= tol).any(axis=1)


def _perimeter_param(p, lo, hi, tol=1e-9):
    """Position along the border (km), counter-clockwise from the lower-left corner."""
    w, h = hi - lo
    x, y = (p - lo).T
    return np.where(
        np.abs(y) <= tol,
        x,
        np.where(np.abs(x - w) <= tol, w + y, np.where(np.abs(y - h) <= tol, 2 * w + h - x, 2 * w + 2 * h - y)),
    )


def _point_at(s, lo, hi):
    """The border point at perimeter positions s (km), inverse of :func:`_perimeter_param`."""
    w, h = hi - lo
    s = np.mod(s, 2 * (w + h))
    first, second, third = s <= w, s <= w + h, s <= 2 * w + h
    x = np.where(first, s, np.where(second, w, np.where(third, 2 * w + h - s, 0.0)))
    y = np.where(first, 0.0, np.where(second, s - w, np.where(third, h, 2 * w + 2 * h - s)))
    return lo + np.c_[x, y]
