"""The planning pipeline: roadmap geometry, VVCO monotonicity and bounds, determinism, pruning."""

from pathlib import Path

import numpy as np
import pytest

from mavplan.planning.pipeline import PlanOptions, plan, plan_route
from mavplan.planning.prune import prune
from mavplan.planning.roadmap import build_roadmap, edge_costs, shortest_route
from mavplan.planning.scenario import load_scenario, scenario_from_dict
from mavplan.planning.simultaneous import simultaneous
from mavplan.planning.survivability import ThreatField, path_cost
from mavplan.planning.vvco import vvco

MISSIONS = Path(__file__).resolve().parent.parent / "missions"


def field_scenario(m, seed=0, size=100.0):
    rng = np.random.default_rng(seed)
    xy = rng.uniform(0, size, (m, 2))
    return scenario_from_dict(
        {
            "origin": {"lat_deg": 36.0, "lon_deg": 127.0},
            "area": {"x_km": [0, size], "y_km": [0, size]},
            "route": {"start_km": [5, 5], "goal_km": [size - 5, size - 5], "altitude_m": 500},
            "threats": [
                {"x_km": float(x), "y_km": float(y), "sigma_km": float(s), "pk_max": float(p)}
                for (x, y), s, p in zip(xy, rng.uniform(2, 8, m), rng.uniform(0.3, 1.0, m))
            ],
        }
    )


def test_every_ridge_lies_on_the_bisector_of_its_sites():
    s = field_scenario(40)
    rm = build_roadmap(s.threat_xy_km, s.area.lower_km, s.area.upper_km, s.route.start_km, s.route.goal_km)
    ridges = rm.edges[rm.ridge_mask]
    sites = rm.edge_sites[rm.ridge_mask]
    assert len(ridges) > 50
    for (i, j), (p, q) in zip(ridges, sites):
        for t in (0.0, 0.37, 1.0):
            x = rm.nodes_km[i] + t * (rm.nodes_km[j] - rm.nodes_km[i])
            dp = np.hypot(*(x - rm.sites_km[p]))
            dq = np.hypot(*(x - rm.sites_km[q]))
            assert dp == pytest.approx(dq, rel=1e-7, abs=1e-7)
            # and no other site is closer: the point is on the Voronoi diagram
            assert np.hypot(*(rm.sites_km - x).T).min() >= dp - 1e-7
    assert np.all(rm.nodes_km >= s.area.lower_km - 1e-9) and np.all(rm.nodes_km <= s.area.upper_km + 1e-9)


@pytest.mark.parametrize("m", [0, 1, 2, 3])
def test_few_threats_give_a_route(m):
    s = field_scenario(m, seed=3)
    r = plan(s)
    P = r.optimized.waypoints_km
    assert np.allclose(P[0], s.route.start_km) and np.allclose(P[-1], s.route.goal_km)
    assert r.optimized.survivability >= r.initial.survivability - 1e-12
    if m == 0:
        assert len(P) == 2  # the straight line


def test_vvco_monotone_bounded_and_endpoints_fixed():
    s = field_scenario(60, seed=4)
    f = ThreatField.from_scenario(s)
    rm = build_roadmap(f.xy_km, s.area.lower_km, s.area.upper_km, s.route.start_km, s.route.goal_km)
    P0 = shortest_route(rm, edge_costs(rm, f, "length"))
    res = vvco(P0, f, s.area.lower_km, s.area.upper_km, rel_tol=1e-9)
    h = np.array(res.history)
    assert np.all(np.diff(h) <= 1e-12), "J rose during a sweep"
    assert h[-1] < h[0]
    assert np.all(res.path_km >= s.area.lower_km) and np.all(res.path_km <= s.area.upper_km)
    assert np.array_equal(res.path_km[0], P0[0]) and np.array_equal(res.path_km[-1], P0[-1])
    assert res.cost == pytest.approx(path_cost(res.path_km, f), rel=1e-9)


def test_vvco_respects_tight_bounds():
    f = ThreatField.from_arrays([[50.0, 55.0]], [10.0], [0.9])
    P0 = np.array([[10.0, 50.0], [50.0, 50.0], [90.0, 50.0]])
    res = vvco(P0, f, [0, 40], [100, 52])
    assert res.path_km[1, 1] == pytest.approx(40.0)  # pushed away from the threat to the bound


def test_plan_is_deterministic():
    s = load_scenario(MISSIONS / "paper-400km.toml")
    a, b = plan(s), plan(s)
    assert np.array_equal(a.initial.waypoints_km, b.initial.waypoints_km)
    assert np.array_equal(a.optimized.waypoints_km, b.optimized.waypoints_km)


@pytest.mark.parametrize("name", ["paper-30km", "paper-400km"])
def test_paper_scenarios_improve(name):
    s = load_scenario(MISSIONS / f"{name}.toml")
    for opts in (PlanOptions(), PlanOptions(paper=True)):
        r = plan(s, opts)
        assert r.optimized.survivability >= r.initial.survivability
        assert r.optimized.cost <= r.initial.cost


def test_exposure_roadmap_beats_length_roadmap():
    s = load_scenario(MISSIONS / "paper-400km.toml")
    assert plan(s).optimized.cost < plan(s, paper=True).optimized.cost


def test_simultaneous_baseline_reaches_a_similar_optimum():
    s = load_scenario(MISSIONS / "paper-30km.toml")
    f = ThreatField.from_scenario(s)
    rm = build_roadmap(f.xy_km, s.area.lower_km, s.area.upper_km, s.route.start_km, s.route.goal_km)
    P0 = shortest_route(rm, edge_costs(rm, f, "length"))
    a = vvco(P0, f, s.area.lower_km, s.area.upper_km)
    b = simultaneous(P0, f, s.area.lower_km, s.area.upper_km)
    J0 = path_cost(P0, f)
    assert a.cost < J0 and b.cost < J0
    assert abs(a.cost - b.cost) <= 0.05 * max(a.cost, b.cost)


def test_pruning_removes_collinear_and_coincident_waypoints():
    f = ThreatField.from_arrays([[50.0, 80.0]], [5.0], [0.9])
    P = np.array([[0, 0], [10, 0], [10, 0], [20, 0], [30, 0], [100, 0]], dtype=float)
    r = prune(P, f, [0, -10], [100, 100])
    assert r.removed == 4
    assert np.array_equal(r.path_km, [[0, 0], [100, 0]])


def test_pruning_cuts_a_loop():
    f = ThreatField.from_arrays(np.zeros((0, 2)), np.zeros(0))
    # a route that crosses itself: (0,0)->(10,10)->(10,0)->(0,10)->(20,20)
    P = np.array([[0, 0], [10, 10], [10, 0], [0, 10], [20, 20]], dtype=float)
    r = prune(P, f, [0, 0], [20, 20])
    assert r.removed >= 2
    assert len(r.path_km) < len(P)


def test_plan_route_from_a_new_start():
    s = load_scenario(MISSIONS / "paper-400km.toml")
    f = ThreatField.from_scenario(s)
    r = plan_route(f, s.area.lower_km, s.area.upper_km, (200.0, 100.0), s.route.goal_km)
    assert np.allclose(r.optimized.waypoints_km[0], (200.0, 100.0))


def _two_basin_case():
    """One waypoint starting just north of a threat on the straight line; a second threat
    north of it makes the northern detour (where the nearest local minimum is) the worse one."""
    f = ThreatField.from_arrays([[50.0, 50.0], [50.0, 72.0]], [10.0, 10.0], [0.9, 0.9])
    P0 = np.array([[0.0, 50.0], [50.0, 52.0], [100.0, 50.0]])
    return f, P0


def test_nearest_search_stays_in_the_basin_it_starts_in():
    f, P0 = _two_basin_case()
    res = vvco(P0, f, [0, 0], [100, 100], search="nearest")
    assert 52.0 < res.path_km[1, 1] < 72.0  # pushed north, between the two threats


def test_global_search_moves_the_waypoint_to_the_better_basin():
    f, P0 = _two_basin_case()
    near = vvco(P0, f, [0, 0], [100, 100], search="nearest")
    glob = vvco(P0, f, [0, 0], [100, 100], search="global")
    assert glob.path_km[1, 1] < 50.0  # south of the line, away from both threats
    assert glob.cost < near.cost - 0.1
    assert np.all(np.diff(glob.history) <= 1e-12)
    assert glob.cost == pytest.approx(path_cost(glob.path_km, f), rel=1e-9)


@pytest.mark.parametrize("worst,lam", [(False, 0.0), (True, 0.0), (False, 2e-3)])
def test_global_search_never_ends_above_nearest_and_keeps_the_contract(worst, lam):
    s = field_scenario(60, seed=5)
    f = ThreatField.from_scenario(s)
    lo, hi = s.area.lower_km, s.area.upper_km
    rm = build_roadmap(f.xy_km, lo, hi, s.route.start_km, s.route.goal_km)
    P0 = shortest_route(rm, edge_costs(rm, f, "length"))
    near = vvco(P0, f, lo, hi, worst=worst, length_weight=lam, search="nearest")
    glob = vvco(P0, f, lo, hi, worst=worst, length_weight=lam, search="global")
    # the global search starts where the local one ends (true costs, not the reported ones)
    assert path_cost(glob.path_km, f, worst, lam) <= path_cost(near.path_km, f, worst, lam) + 1e-12
    assert np.all(np.diff(glob.history) <= 1e-12)
    assert np.all(glob.path_km >= lo) and np.all(glob.path_km <= hi)
    assert np.array_equal(glob.path_km[[0, -1]], P0[[0, -1]])
    assert glob.cost == pytest.approx(path_cost(glob.path_km, f, worst, lam), rel=1e-9)


def test_paper_procedure_with_global_search_is_no_worse_than_slsqp_on_paper_400km():
    # the case where the paper's nearest-minimum rule ends 31% above SLSQP (docs/benchmarks.md)
    s = load_scenario(MISSIONS / "paper-400km.toml")
    glob = plan(s, PlanOptions(paper=True)).optimized.cost
    near = plan(s, PlanOptions(paper=True, search="nearest")).optimized.cost
    sqp = plan(s, PlanOptions(paper=True, method="simultaneous")).optimized.cost
    assert glob <= 1.05 * sqp
    assert glob < near


def test_unknown_search_is_refused():
    with pytest.raises(ValueError, match="search"):
        PlanOptions(search="everywhere").resolved()
    f, P0 = _two_basin_case()
    with pytest.raises(ValueError, match="search"):
        vvco(P0, f, [0, 0], [100, 100], search="everywhere")
    with pytest.raises(ValueError, match="scan_step_km"):
        vvco(P0, f, [0, 0], [100, 100], search="global", scan_step_km=0.0)
    with pytest.raises(ValueError, match="waypoints"):
        vvco(P0, f, [0, 0], [100, 100], waypoints=[0])  # the start never moves


def test_global_search_reports_the_true_cost_and_never_raises_it_on_random_cases():
    # a scan move changes the neighbours of the next waypoint: its candidate list must follow
    rng = np.random.default_rng(11)
    for _ in range(150):
        m = int(rng.integers(1, 60))
        f = ThreatField.from_arrays(rng.uniform(0, 100, (m, 2)), rng.uniform(0.5, 8, m), rng.uniform(0.2, 1, m))
        P0 = rng.uniform(0, 100, (int(rng.integers(4, 12)), 2))
        worst, lam = bool(rng.random() < 0.3), float(rng.choice([0.0, 0.0, 1e-3, 1e-2]))
        glob = vvco(P0, f, [0, 0], [100, 100], search="global", worst=worst, length_weight=lam)
        near = vvco(P0, f, [0, 0], [100, 100], search="nearest", worst=worst, length_weight=lam)
        true = path_cost(glob.path_km, f, worst, lam)
        assert glob.cost == pytest.approx(true, rel=1e-9, abs=1e-12)
        assert np.all(np.diff(glob.history) <= 1e-12)
        assert true <= path_cost(near.path_km, f, worst, lam) + 1e-9


def test_global_search_sees_the_threats_around_a_waypoint_far_from_its_neighbours_segment():
    # a ring of threats about the waypoint, none near the line between its neighbours
    ring = [[50 + 6 * np.cos(a), 95 + 6 * np.sin(a)] for a in np.linspace(0, 2 * np.pi, 12, endpoint=False)]
    f = ThreatField.from_arrays(ring, [1.5] * 12, [0.9] * 12)
    P0 = [[0.0, 50.0], [50.0, 95.0], [100.0, 50.0]]
    assert vvco(P0, f, [0, 0], [100, 100], search="nearest").cost > 1.0  # held inside the ring
    assert vvco(P0, f, [0, 0], [100, 100], search="global").cost < 1e-6


def test_the_default_plan_is_no_worse_than_the_nearest_rule_and_reports_its_true_cost():
    s = field_scenario(120, seed=5)  # a scan here once moved two neighbours on stale threat lists
    f = ThreatField.from_scenario(s)
    glob, near = plan(s), plan(s, search="nearest")
    assert glob.optimized.cost == pytest.approx(path_cost(glob.optimized.waypoints_km, f), rel=1e-9)
    # since issue 12's drop-and-rescan moves both end in the same basin (J 8.438; before, 8.870
    # and 9.867), a few 1e-8 apart: VVCO stops when a sweep gains less than rel_tol * J
    assert glob.optimized.cost <= near.optimized.cost + 1e-6 * max(1.0, near.optimized.cost)
    single = plan(s, screen=1, rescan=False)
    assert glob.optimized.cost <= single.optimized.cost + 1e-12


def test_the_length_weight_is_one_objective_from_step_1_on():
    """J = -ln S + w * length_km in Dijkstra's edge costs too: the first route shortens as w
    grows (it used to keep its 1e-5/km whatever the weight), and each plan's J is its own
    objective's value."""
    s = load_scenario(MISSIONS / "paper-30km.toml")
    lengths, initial = [], []
    for w in (0.0, 0.01, 0.05, 0.5):
        r = plan(s, length_weight=w)
        # Dijkstra's route (the plan's initial route is that of the start it kept, issue 12)
        P0 = plan(s, length_weight=w, screen=1).initial.waypoints_km
        initial.append(float(np.hypot(*np.diff(P0, axis=0).T).sum()))
        P = r.optimized.waypoints_km
        lengths.append(float(np.hypot(*np.diff(P, axis=0).T).sum()))
        assert r.optimized.cost == pytest.approx(-np.log(r.optimized.survivability) + w * lengths[-1])
        assert r.optimized.cost <= r.initial.cost + 1e-12
    assert initial[0] > initial[-1] and all(a >= b - 1e-9 for a, b in zip(initial, initial[1:])), initial
    assert lengths[0] > lengths[-1], lengths
