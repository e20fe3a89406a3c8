"""The segment graph (issue 12): its route is the shortest path of the graph it describes,
priced by the exact J of each straight join, checked against scipy's Dijkstra on the same graph
built independently (every join priced up front by ``segments_cost``); it is never worse in J
than the Voronoi route (one of its paths); and when a plan has it."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

from mavplan.planning.options import PlanOptions
from mavplan.planning.pipeline import RoutePlanner
from mavplan.planning.roadmap import build_roadmap
from mavplan.planning.segment_graph import GRAPH_PK_CUTOFF, MAX_NODES, TIE_LENGTH_WEIGHT, SegmentGraph
from mavplan.planning.survivability import ThreatField, path_cost, segments_cost

LO, HI = np.array([0.0, 0.0]), np.array([200.0, 200.0])


def field(seed: int, m: int = 40) -> ThreatField:
    rng = np.random.default_rng(seed)
    return ThreatField.from_arrays(rng.uniform(0, 200, (m, 2)), rng.uniform(3, 12, m), rng.uniform(0.3, 1.0, m))


def reference_distance(rm, f, reach_km, worst, lam):
    """Start-to-goal distance in the graph of joins within ``reach_km`` plus the roadmap's
    edges, each priced by segments_cost (the field's own cut-off) and the length terms."""
    N = rm.nodes_km
    pairs = np.vstack([cKDTree(N).query_pairs(reach_km, output_type="ndarray").reshape(-1, 2), rm.edges])
    pairs = np.unique(np.sort(pairs[pairs[:, 0] != pairs[:, 1]], axis=1), axis=0)  # each join once
    a, b = N[pairs[:, 0]], N[pairs[:, 1]]
    w = segments_cost(a, b, f, worst)[0] + (lam + TIE_LENGTH_WEIGHT) * np.hypot(*(b - a).T) + 1e-300
    n = len(N)
    g = coo_matrix((np.r_[w, w], (np.r_[pairs[:, 0], pairs[:, 1]], np.r_[pairs[:, 1], pairs[:, 0]])), shape=(n, n))
    return dijkstra(g.tocsr(), indices=rm.start)[rm.goal]


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("worst,lam", [(False, 0.0), (True, 0.0), (False, 0.02)])
def test_the_route_is_the_shortest_path_of_the_graph_in_true_cost(seed, worst, lam):
    f = field(seed)
    rm = build_roadmap(f.xy_km, LO, HI, (5.0, 5.0), (195.0, 195.0))
    g = SegmentGraph(rm, f, LO, HI, worst)
    P = g.route(lam)
    assert np.array_equal(P[0], [5.0, 5.0]) and np.array_equal(P[-1], [195.0, 195.0])
    legs = np.hypot(*np.diff(P, axis=0).T)
    cost = path_cost(P, f, worst, lam) + TIE_LENGTH_WEIGHT * legs.sum()
    # each join is within the graph's reach or a roadmap edge
    edges = {(min(a, b), max(a, b)) for a, b in rm.edges.tolist()}
    node = {tuple(x): i for i, x in enumerate(rm.nodes_km.tolist())}
    ids = [node[tuple(x)] for x in P.tolist()]
    for (a, b), L in zip(zip(ids[:-1], ids[1:]), legs):
        assert L <= g.reach_km + 1e-9 or (min(a, b), max(a, b)) in edges
    # the graph's cut-off (GRAPH_PK_CUTOFF) can leave out terms below it: at most that per
    # threat and join of the route, in either direction
    slack = len(f) * (len(P) - 1) * 2.0 * GRAPH_PK_CUTOFF
    assert cost == pytest.approx(reference_distance(rm, f, g.reach_km, worst, lam), abs=slack, rel=1e-12)


@pytest.mark.parametrize("seed", range(6))
def test_it_is_never_worse_in_j_than_the_voronoi_route(seed):
    f = field(20 + seed)
    p = RoutePlanner(f, LO, HI, (5.0, 5.0), (195.0, 195.0))
    (G,) = p.segment_routes(0.0)
    D = p.step1(0.0)  # Dijkstra's route: a path of the graph (its edges are kept)
    slack = len(f) * (len(D) + len(G)) * GRAPH_PK_CUTOFF + 2e-5 * np.hypot(190, 190) * 2
    assert path_cost(G, f) <= path_cost(D, f) + slack


def test_shorter_joins_and_a_length_weight_give_routes_of_the_same_graph():
    f = field(40)
    rm = build_roadmap(f.xy_km, LO, HI, (5.0, 5.0), (195.0, 195.0))
    g = SegmentGraph(rm, f, LO, HI)
    full, half = g.route(0.0), g.route(0.0, reach=0.5)
    assert path_cost(full, f) <= path_cost(half, f) + 1e-3  # the half graph is a subgraph
    L = [np.hypot(*np.diff(g.route(w), axis=0).T).sum() for w in (0.0, 0.01, 0.1, 10.0)]
    assert all(b <= a + 1e-9 for a, b in zip(L, L[1:]))  # more weight, never longer
    assert L[-1] == pytest.approx(np.hypot(190.0, 190.0), rel=0.05)


def test_which_plans_have_it():
    f = field(41)
    assert len(RoutePlanner(f, LO, HI, (5, 5), (195, 195)).segment_routes(0.0)) == 1
    for opts in (PlanOptions(paper=True), PlanOptions(edge_cost="length"), PlanOptions(segment_graph=False)):
        p = RoutePlanner(f, LO, HI, (5, 5), (195, 195), options=opts)
        assert not p.has_segment_graph and p.segment_routes(0.0) == []
    # a roadmap of more than MAX_NODES nodes: none, and the plan screens other routes instead
    rng = np.random.default_rng(1)
    m = MAX_NODES // 2 + 200
    big = ThreatField.from_arrays(rng.uniform(0, 2000, (m, 2)), np.full(m, 5.0), np.ones(m))
    p = RoutePlanner(big, (0, 0), (2000, 2000), (5, 5), (1995, 1995))
    assert len(p.roadmap.nodes_km) > MAX_NODES and not p.has_segment_graph
