"""Issue 12's basin escape: the default plan plans the segment graph's route through beside
Dijkstra's (or, without the graph, screens other step 1 routes) and makes drop-and-rescan
moves and basin hops; it is never worse than Dijkstra's route alone, it says how many starts
it tried and hops it took, and
``--paper`` is the paper's method unchanged. No timings here (tools/bench_fields.py)."""

from __future__ import annotations

import numpy as np
import pytest

from mavplan.errors import PlanningError
from mavplan.planning.basin import _move_rows, basin_hop, drop_rescan
from mavplan.planning.options import DEFAULT_HOPS, DEFAULT_PRUNE_TOL, PlanOptions
from mavplan.planning.pipeline import RoutePlanner, plan_route
from mavplan.planning.roadmap import RouteGraph
from mavplan.planning.survivability import ThreatField, path_cost
from mavplan.planning.vvco import vvco

LO, HI = (0.0, 0.0), (200.0, 200.0)
SINGLE = PlanOptions(screen=1, rescan=False, segment_graph=False)  # the default before issue 12


def field(seed: int, m: int = 40) -> ThreatField:
    """A paper-like field at half the size: sigma U[3, 10] km, pk_max 1."""
    rng = np.random.default_rng(seed)
    return ThreatField.from_arrays(rng.uniform(0, 200, (m, 2)), rng.uniform(3, 10, m), np.ones(m))


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("lam", [0.0, 0.01])
def test_the_default_is_never_worse_than_a_single_start_and_says_how_many_it_tried(seed, lam):
    f = field(100 + seed)
    a, b = (5.0, 5.0), (195.0, 195.0)
    single = PlanOptions(length_weight=lam, screen=1, rescan=False, segment_graph=False)
    one = plan_route(f, LO, HI, a, b, options=single)
    for opts in (PlanOptions(length_weight=lam), PlanOptions(length_weight=lam, segment_graph=False)):
        r = plan_route(f, LO, HI, a, b, options=opts)
        # (to the pruning tolerance: a route whose pruned form runs beside a lower one's is not
        # polished, and its polish could end a little lower in the same basin)
        assert r.optimized.cost <= one.optimized.cost + DEFAULT_PRUNE_TOL
        assert r.optimized.cost == pytest.approx(path_cost(r.optimized.waypoints_km, f, False, lam), rel=1e-9)
        assert r.optimized.cost <= r.initial.cost + 1e-12
        assert np.array_equal(r.optimized.waypoints_km[[0, -1]], [a, b])
        # (and the paper's start, planned through: one start more)
        if opts.segment_graph is None:  # the graph's route and Dijkstra's, both planned through
            assert r.starts == 3 and 2 <= r.refined <= 3
        else:  # 4 routes round the threats and the shortest screened, repeats dropped
            assert 2 <= r.refined <= 3 <= r.starts <= 6
        d = r.to_dict()
        assert (d["starts"], d["refined"], d["rescans"]) == (r.starts, r.refined, r.rescans)
    assert one.starts == one.refined == 1 and one.rescans == 0


def test_more_starts_planned_through_are_never_worse_and_are_counted():
    f = field(7)
    r4 = RoutePlanner(f, LO, HI, (5, 5), (195, 195), options=PlanOptions(starts=4)).plan()
    one = plan_route(f, LO, HI, (5, 5), (195, 195), options=SINGLE)
    assert r4.optimized.cost <= one.optimized.cost + 1e-12
    assert 2 <= r4.refined <= r4.starts


def test_paper_is_the_papers_method_unchanged():
    f = field(3)
    r = plan_route(f, LO, HI, (5, 5), (195, 195), options=PlanOptions(paper=True))
    assert (r.starts, r.refined, r.rescans, r.pruned) == (1, 1, 0, 0)
    explicit = plan_route(f, LO, HI, (5, 5), (195, 195), options=PlanOptions(paper=True, screen=1, rescan=False))
    assert np.array_equal(r.optimized.waypoints_km, explicit.optimized.waypoints_km)
    many = plan_route(f, LO, HI, (5, 5), (195, 195), options=PlanOptions(paper=True, starts=4))
    assert many.starts == 1 and np.array_equal(many.optimized.waypoints_km, r.optimized.waypoints_km)


def test_a_range_limits_search_plans_start_from_the_segment_graphs_routes_alone():
    from mavplan.planning.pipeline import GRAPH_ONLY_STARTS
    from mavplan.planning.range_limit import SEARCH_PLAN

    p = RoutePlanner(field(5), LO, HI, (5, 5), (195, 195))
    graph = p.segment_routes(0.02, GRAPH_ONLY_STARTS)
    r = p.plan(0.02, **SEARCH_PLAN)
    assert r.starts == len(graph) >= 1 and r.rescans == 0
    assert any(np.array_equal(r.initial.waypoints_km, g) for g in graph)
    off = RoutePlanner(field(5), LO, HI, (5, 5), (195, 195), options=PlanOptions(segment_graph=False))
    r0 = off.plan(0.02, **SEARCH_PLAN)  # without the graph: Dijkstra's route alone
    assert r0.starts == r0.refined == 1 and np.array_equal(r0.initial.waypoints_km, off.step1(0.02))


@pytest.mark.parametrize("seed", range(4))
def test_each_diverse_route_is_a_shortest_path_for_its_penalised_weights(seed):
    """RouteGraph's Dijkstra against Bellman-Ford on the same graph built edge by edge (an
    independent algorithm): every route's length under the weights of its turn is the shortest
    distance, the first is Dijkstra's plain route, and routes are not repeated."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import shortest_path

    f = field(200 + seed)
    p = RoutePlanner(f, LO, HI, (5, 5), (195, 195))
    rm, w = p.roadmap, p._step1_weights(0.0)
    routes = RouteGraph(rm).diverse_routes(w, 5)
    node = {tuple(x): i for i, x in enumerate(rm.nodes_km.tolist())}
    edge = {}
    for e, (a, b) in enumerate(rm.edges):
        edge[(min(a, b), max(a, b))] = e  # the last edge joining two nodes counts as used
    used = np.zeros(len(w))
    n = len(rm.nodes_km)
    for r in routes:
        ww = np.maximum(w * (1.0 + used), 1e-300)
        i, j = rm.edges[:, 0], rm.edges[:, 1]
        g = coo_matrix((np.r_[ww, ww], (np.r_[i, j], np.r_[j, i])), shape=(n, n)).tocsr()
        best = shortest_path(g, method="BF", directed=True, indices=rm.start)[rm.goal]
        ids = [node[tuple(x)] for x in r.tolist()]
        assert ids[0] == rm.start and ids[-1] == rm.goal
        legs = [edge[(min(a, b), max(a, b))] for a, b in zip(ids[:-1], ids[1:])]
        assert sum(g[a, b] for a, b in zip(ids[:-1], ids[1:])) == pytest.approx(best, rel=1e-12)
        for e in legs:
            used[e] += 1.0
    assert len({tuple(map(tuple, r.tolist())) for r in routes}) == len(routes)


@pytest.mark.parametrize("seed", range(8))
def test_drop_and_rescan_never_raises_j_and_reports_its_true_cost(seed):
    rng = np.random.default_rng(300 + seed)
    f = field(300 + seed, m=int(rng.integers(1, 30)))
    P = np.vstack([[5.0, 5.0], rng.uniform(0, 200, (int(rng.integers(2, 8)), 2)), [195.0, 195.0]])
    worst, lam = bool(seed % 3 == 0), [0.0, 0.005][seed % 2]
    r = drop_rescan(P, f, LO, HI, worst=worst, length_weight=lam, max_drop=1 + seed % 3)
    assert r.cost == pytest.approx(path_cost(r.path_km, f, worst, lam), rel=1e-9, abs=1e-12)
    assert r.cost <= path_cost(P, f, worst, lam) + 1e-12
    assert np.array_equal(r.path_km[[0, -1]], P[[0, -1]])
    assert len(r.path_km) <= len(P)  # drops only (no insertions by default)
    assert (r.moves == 0) == np.array_equal(r.path_km, P)


@pytest.mark.parametrize("n", range(2, 12))
@pytest.mark.parametrize("max_drop", [1, 2, 3])
def test_a_round_of_moves_scans_each_pair_of_neighbours_once(n, max_drop):
    """A move is the pair (a, b) it joins (the route after it is P[:a + 1], w, P[b:]): each pair
    that drops 1 .. max_drop interior waypoints comes once, and its row says what it drops."""
    R = _move_rows(n, max_drop, insert=False)
    pairs = [(int(a), int(b)) for a, b in R[:, 3:5]]
    assert len(set(pairs)) == len(pairs)
    assert set(pairs) == {(a, a + d + 2) for d in range(1, max_drop + 1) for a in range(n - d - 2)}
    for k0, k1, j, a, b in R:
        assert 1 <= k0 < k1 <= n - 2 and j == k1 and a == k0 - 1 and b == k1 + 1  # k0 .. k1 - 1 go, k1 moves
    rows = _move_rows(n, max_drop, insert=True)
    assert [tuple(r) for r in rows[len(R) :]] == [(i + 1, i + 1, -1, i, i + 1) for i in range(n - 1)]


def test_one_long_segment_across_replaces_a_way_round_by_the_border():
    """The trap's shape (issue 12): a route round by the border past threats on it; one move
    drops a corner and gives the other the best place: a segment across between the threats."""
    f = ThreatField.from_arrays([[0.0, 100.0], [100.0, 200.0], [70.0, 130.0], [130.0, 70.0]], [12, 12, 10, 10], [1] * 4)
    round_by_border = np.array([[5.0, 5.0], [0.0, 200.0], [200.0, 200.0], [195.0, 195.0]])
    r = drop_rescan(round_by_border, f, LO, HI)
    assert r.moves >= 1 and len(r.path_km) == 3
    assert path_cost(round_by_border, f) > 30.0 and r.cost < 1e-3


@pytest.mark.parametrize("seed", range(8))
def test_basin_hops_never_raise_j_report_their_true_cost_and_repeat_exactly(seed):
    rng = np.random.default_rng(400 + seed)
    f = field(400 + seed, m=int(rng.integers(1, 40)))
    P = np.vstack([[5.0, 5.0], rng.uniform(0, 200, (int(rng.integers(1, 8)), 2)), [195.0, 195.0]])
    worst, lam = bool(seed % 3 == 0), [0.0, 0.005][seed % 2]
    r = basin_hop(P, f, LO, HI, worst=worst, length_weight=lam, hops=4, seed=seed)
    assert r.cost == pytest.approx(path_cost(r.path_km, f, worst, lam), rel=1e-9, abs=1e-12)
    assert r.cost <= path_cost(P, f, worst, lam) + 1e-12
    assert np.array_equal(r.path_km[[0, -1]], P[[0, -1]])
    assert np.all((r.path_km >= LO) & (r.path_km <= HI))
    assert (r.hops == 0) == np.array_equal(r.path_km, P)
    again = basin_hop(P, f, LO, HI, worst=worst, length_weight=lam, hops=4, seed=seed)
    assert np.array_equal(again.path_km, r.path_km) and again.hops == r.hops
    none = basin_hop(P, f, LO, HI, worst=worst, length_weight=lam, hops=0)
    assert none.hops == 0 and np.array_equal(none.path_km, P)


@pytest.mark.parametrize("seed", range(4))
def test_the_default_plans_hops_are_counted_and_only_ever_lower_j(seed):
    f = field(500 + seed)
    without = plan_route(f, LO, HI, (5, 5), (195, 195), options=PlanOptions(hops=0))
    r = plan_route(f, LO, HI, (5, 5), (195, 195))
    assert PlanOptions().resolved().hops == DEFAULT_HOPS and without.hops == 0
    assert r.optimized.cost <= without.optimized.cost + 1e-12
    assert (r.hops == 0) == np.array_equal(r.optimized.waypoints_km, without.optimized.waypoints_km)
    assert r.to_dict()["hops"] == r.hops <= DEFAULT_HOPS
    assert PlanOptions(paper=True).resolved().hops == 0
    with pytest.raises(PlanningError, match="hops must be at least 0, got -1"):
        PlanOptions(hops=-1).resolved()


def test_a_hop_leaves_a_basin_no_local_move_leaves():
    """A 400 km / 100-threat field (sigma U[5, 20] km, pk_max 1; seed 536, of none of the
    benchmarks' seed sets) where the plan without hops ends in a basin that neither VVCO's global
    scan nor a drop-and-rescan move leaves, 0.2 above the route a hop finds."""
    rng = np.random.default_rng(536)
    f = ThreatField.from_arrays(rng.uniform(0, 400, (100, 2)), rng.uniform(5, 20, 100), np.ones(100))
    lo, hi, a, b = (0, 0), (400, 400), (10, 10), (390, 390)
    trapped = plan_route(f, lo, hi, a, b, options=PlanOptions(hops=0)).optimized
    P = trapped.waypoints_km
    assert vvco(P, f, lo, hi, search="global").cost >= trapped.cost - 1e-3
    assert drop_rescan(P, f, lo, hi, max_drop=3).cost >= trapped.cost - 1e-3
    r = plan_route(f, lo, hi, a, b)
    assert r.hops >= 1 and r.optimized.cost < trapped.cost - 0.2


@pytest.mark.parametrize("seed", range(4))
def test_hops_within_a_range_limit_take_no_route_over_it(seed):
    from mavplan.planning.polyline import length_km

    f = field(600 + seed)
    p = RoutePlanner(f, LO, HI, (5, 5), (195, 195))
    free = p.plan(0.0, hops=0).optimized.waypoints_km
    limit = 0.5 * (length_km(free) + float(np.hypot(190, 190)))  # half way down to the straight line
    start = p.plan(0.02, hops=0).optimized.waypoints_km
    if length_km(start) > limit:
        start = np.array([[5.0, 5.0], [195.0, 195.0]])
    r = basin_hop(start, f, LO, HI, length_weight=0.02, hops=6, max_length_km=limit)
    assert length_km(r.path_km) <= limit and r.cost <= path_cost(start, f, False, 0.02) + 1e-12
    path, hops = p.hops_within(start, 0.02, limit)
    assert length_km(path) <= limit
