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

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import Voronoi, cKDTree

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
    sites = np.unique(np.asarray(sites_km, dtype=float).reshape(-1, 2), axis=0)
    m = len(sites)
    nodes = _NodeSet()
    edges: list[tuple[int, int]] = []
    edge_sites: list[tuple[int, int]] = []
    node_cells: dict[int, set[int]] = {}

    def add_edge(i, j, s1, s2, cells):
        if i == j:
            return
        edges.append((i, j))
        edge_sites.append((s1, s2))
        for n in (i, j):
            node_cells.setdefault(n, set()).update(cells)

    border_points = [lo.copy(), np.array([hi[0], lo[1]]), hi.copy(), np.array([lo[0], hi[1]])]
    if m >= 1:
        center = 0.5 * (lo + hi)
        span = float(np.max(hi - lo))
        extent = max(span, float(np.max(np.abs(sites - center))) * 2.0)
        ang = np.linspace(0.0, 2.0 * np.pi, 16, endpoint=False)
        ghosts = center + 10.0 * extent * np.c_[np.cos(ang), np.sin(ang)]
        vor = Voronoi(np.vstack([sites, ghosts]))
        verts = vor.vertices
        for (p, q), rv in zip(vor.ridge_points, vor.ridge_vertices):
            if p >= m and q >= m:
                continue  # between two ghosts
            if rv[0] < 0 or rv[1] < 0:
                continue  # only ghost-ghost ridges are infinite, by construction
            seg = _clip_segment(verts[rv[0]], verts[rv[1]], lo, hi)
            if seg is None:
                continue
            a, b = seg
            cells = {c for c in (p, q) if c < m}
            ia, ib = nodes.add(a), nodes.add(b)
            s1, s2 = (p, q) if (p < m and q < m) else (-1, -1)
            add_edge(ia, ib, s1, s2, cells)
            for pt in (a, b):
                if _on_border(pt, lo, hi):
                    border_points.append(pt)
    # border stretches between consecutive border points, each in the cell of its midpoint
    tree = cKDTree(sites) if m else None
    perim = np.array([_perimeter_param(p, lo, hi) for p in border_points])
    order = np.argsort(perim, kind="stable")
    ring = [border_points[i] for i in order]
    for k in range(len(ring)):
        a, b = ring[k], ring[(k + 1) % len(ring)]
        if np.allclose(a, b, atol=_MERGE_KM):
            continue
        mid = _border_midpoint(perim[order[k]], perim[order[(k + 1) % len(ring)]], lo, hi)
        cell = int(tree.query(mid)[1]) if tree is not None else 0
        # the corners are on the ring, so consecutive points share a side
        add_edge(nodes.add(a), nodes.add(b), -1, -1, {cell})
    # join start and goal to their cells
    n_before = nodes.count
    i_start = nodes.add(start)
    i_goal = nodes.add(goal)
    cell_s = int(tree.query(start)[1]) if tree is not None else 0
    cell_g = int(tree.query(goal)[1]) if tree is not None else 0
    for ip, cell in ((i_start, cell_s), (i_goal, cell_g)):
        for n in range(n_before):
            if cell in node_cells.get(n, ()):
                add_edge(ip, n, -1, -1, set())
    if cell_s == cell_g:
        add_edge(i_start, i_goal, -1, -1, set())
    E = np.array(edges, dtype=np.int64).reshape(-1, 2)
    return Roadmap(nodes.array(), E, np.array(edge_sites, dtype=np.int64).reshape(-1, 2), sites,
                   i_start, i_goal)


def edge_costs(roadmap: Roadmap, field: ThreatField, cost: str = "exposure", worst: bool = False,
               length_weight: float = EXPOSURE_LENGTH_WEIGHT) -> np.ndarray:
    """Cost of every roadmap edge: its length (km) or its J plus ``length_weight`` per km."""
    a = roadmap.nodes_km[roadmap.edges[:, 0]]
    b = roadmap.nodes_km[roadmap.edges[:, 1]]
    length = np.hypot(*(b - a).T)
    if cost == "length":
        return length
    if cost != "exposure":
        raise ValueError(f"cost must be one of {EDGE_COSTS}, got {cost!r}")
    return segments_cost(a, b, field, worst)[0] + length_weight * length


def shortest_route(roadmap: Roadmap, weights: np.ndarray) -> np.ndarray:
    """Dijkstra from start to goal over the roadmap; the route's nodes as (n, 2) km, start and goal included."""
    n = len(roadmap.nodes_km)
    # strictly positive weights: csgraph treats explicit zeros as missing edges
    w = np.maximum(np.asarray(weights, dtype=float), 1e-300)
    i, j = roadmap.edges[:, 0], roadmap.edges[:, 1]
    g = csr_matrix((np.r_[w, w], (np.r_[i, j], np.r_[j, i])), shape=(n, n))
    g.sum_duplicates()
    dist, pred = dijkstra(g, directed=True, indices=roadmap.start, return_predecessors=True,
                          min_only=False)
    if not np.isfinite(dist[roadmap.goal]):
        raise RuntimeError("the roadmap does not connect start and goal")
    route = [roadmap.goal]
    while route[-1] != roadmap.start:
        route.append(int(pred[route[-1]]))
    return roadmap.nodes_km[np.array(route[::-1])]


# --------------------------------------------------------------------------- geometry helpers


class _NodeSet:
    """Points with near-duplicates merged (ridges meet at shared Voronoi vertices)."""

    def __init__(self):
        self._pts: list[np.ndarray] = []
        self._index: dict[tuple[int, int], int] = {}

    def add(self, p) -> int:
        key = (round(float(p[0]) / _MERGE_KM), round(float(p[1]) / _MERGE_KM))
        i = self._index.get(key)
        if i is None:
            i = len(self._pts)
            self._index[key] = i
            self._pts.append(np.array(p, dtype=float))
        return i

    @property
    def count(self) -> int:
        return len(self._pts)

    def array(self) -> np.ndarray:
        return np.array(self._pts, dtype=float).reshape(-1, 2)


def _clip_segment(a, b, lo, hi):
    """Liang-Barsky clip of segment a-b to the box; None when nothing of it is inside."""
    d = b - a
    t0, t1 = 0.0, 1.0
    for p, q in ((-d[0], a[0] - lo[0]), (d[0], hi[0] - a[0]), (-d[1], a[1] - lo[1]), (d[1], hi[1] - a[1])):
        if p == 0.0:
            if q < 0.0:
                return None
            continue
        r = q / p
        if p < 0.0:
            t0 = max(t0, r)
        else:
            t1 = min(t1, r)
        if t0 > t1:
            return None
    if t1 - t0 <= 0.0:
        return None
    pa, pb = a + t0 * d, a + t1 * d
    return np.clip(pa, lo, hi), np.clip(pb, lo, hi)


def _on_border(p, lo, hi, tol=1e-9) -> bool:
    return bool(np.any(np.abs(p - lo) <= tol) or np.any(np.abs(p - hi) <= tol))


def _perimeter_param(p, lo, hi, tol=1e-9) -> float:
    """Position along the border, counter-clockwise from the lower-left corner, in km."""
    w, h = hi - lo
    x, y = p - lo
    if abs(y) <= tol:
        return float(x)
    if abs(x - w) <= tol:
        return float(w + y)
    if abs(y - h) <= tol:
        return float(2 * w + h - x)
    return float(2 * w + 2 * h - y)


def _point_at(s, lo, hi):
    w, h = hi - lo
    s = s % (2 * (w + h))
    if s <= w:
        return lo + np.array([s, 0.0])
    if s <= w + h:
        return lo + np.array([w, s - w])
    if s <= 2 * w + h:
        return lo + np.array([2 * w + h - s, h])
    return lo + np.array([0.0, 2 * w + 2 * h - s])


def _border_midpoint(s0, s1, lo, hi):
    total = 2 * float(np.sum(hi - lo))
    if s1 < s0:
        s1 += total
    return _point_at(0.5 * (s0 + s1), lo, hi)
