"""Range limits and the survivability-length front (mavplan/planning/range_limit.py): a plan is
never longer than its limit, a limit below the straight line is refused naming both numbers, and
the front trades survivability for length monotonically."""

from __future__ import annotations

import numpy as np
import pytest

from mavplan.errors import PlanningError, ScenarioError
from mavplan.planning.pipeline import RoutePlanner, plan
from mavplan.planning.range_limit import pareto_front, plan_within
from mavplan.planning.scenario import scenario_from_dict
from mavplan.planning.survivability import ThreatField


def field(seed: int, m: int = 40, size: float = 100.0):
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


def planner(s):
    f = ThreatField.from_scenario(s)
    return RoutePlanner(f, s.area.lower_km, s.area.upper_km, s.route.start_km, s.route.goal_km)


def direct_km(s):
    return float(np.hypot(*np.subtract(s.route.goal_km, s.route.start_km)))


@pytest.mark.timeout(120)
@pytest.mark.parametrize("seed", range(12))
def test_a_plan_is_never_longer_than_its_limit(seed):
    s = field(seed)
    free = plan(s).optimized
    for factor in (1.02, 1.1, 1.3):
        limit = factor * direct_km(s)
        r, tried = plan_within(planner(s), limit)
        assert r.optimized.length_km <= limit + 1e-9, (factor, r.optimized.length_km, limit)
        assert r.length_limit_km == limit and r.refined == sum(not t.shrunk for t in tried) >= 1
        # the most survivable route the search met within the limit
        ok = [t.survivability for t in tried if t.length_km <= limit]
        assert r.optimized.survivability == pytest.approx(max(ok))
        if free.length_km <= limit:
            assert len(tried) == 1  # the plan within the limit is the plan


@pytest.mark.timeout(120)
@pytest.mark.parametrize("seed", range(20, 26))
def test_a_range_plan_is_no_worse_than_a_full_plan_from_dijkstras_route_at_its_weight(seed):
    # the search's plans start from the segment graph's routes without moves; its last step is
    # a full plan (drop-and-rescan moves) from Dijkstra's route at the weight of the best route
    # within the limit, which the answer, the best route met within it, is never worse than
    s = field(seed)
    limit = 1.15 * direct_km(s)
    r, tried = plan_within(planner(s), limit)
    assert r.optimized.length_km <= limit + 1e-9
    if r.length_weight > 0:  # (the limit was binding: a search was made)
        assert any(t.full and t.length_weight == r.length_weight for t in tried)
        full = planner(s).plan(r.length_weight, hops=0, screen=1, segment_graph=False, paper_start=False)
        assert full.starts == 1  # Dijkstra's route alone
        if full.optimized.length_km <= limit:
            assert r.optimized.survivability >= full.optimized.survivability * (1 - 1e-9)


def test_a_limit_the_plan_meets_changes_nothing():
    s = field(3)
    free = plan(s)
    r, tried = plan_within(planner(s), free.optimized.length_km + 1.0)
    assert len(tried) == 1 and np.array_equal(r.optimized.waypoints_km, free.optimized.waypoints_km)


def test_a_limit_below_the_straight_line_is_refused_naming_both():
    s = field(1)
    with pytest.raises(PlanningError) as e:
        plan_within(planner(s), 0.9 * direct_km(s))
    msg = str(e.value)
    assert "max_length_km" in msg and f"{0.9 * direct_km(s):g}" in msg and f"{direct_km(s):.3f}" in msg


@pytest.mark.timeout(60)
@pytest.mark.parametrize("seed", [0, 5])
def test_the_front_trades_survivability_for_length(seed):
    s = field(seed)
    front = pareto_front(planner(s), 6)
    L = [r.optimized.length_km for r in front]
    S = [r.optimized.survivability for r in front]
    w = [r.length_weight for r in front]
    assert 2 <= len(front) <= 6
    assert all(a > b for a, b in zip(L, L[1:])), L  # shorter along the front ...
    assert all(a >= b for a, b in zip(S, S[1:])), S  # ... and never more survivable
    assert w == sorted(w)
    assert L[-1] <= 1.02 * direct_km(s) + 1e-9  # it reaches (nearly) the straight line


def limited(**route):
    s = field(2)
    d = s.to_dict()
    d["route"].update(route)
    return scenario_from_dict(d)


def test_the_scenario_limit_is_planned_within_and_reported():
    free = plan(field(2)).optimized
    limit = round(0.97 * free.length_km, 3)  # the free route is over it
    assert limit > direct_km(field(2))
    r = plan(limited(max_length_km=limit))
    assert r.length_limit_km == limit and r.optimized.length_km <= limit
    assert r.length_weight > 0 and r.refined > 1
    d = r.to_dict()
    assert d["length_limit_km"] == limit and d["optimized"]["length_km"] <= limit
    # an option given overrides the scenario's limit
    r2 = plan(limited(max_length_km=limit), max_length_km=free.length_km + 5)
    assert r2.length_limit_km == free.length_km + 5 and r2.length_weight == 0.0


def test_endurance_at_speed_less_the_reserve_is_the_limit():
    s = limited(endurance_s=1200.0, speed_m_s=150.0, reserve_fraction=0.25)
    assert s.route.length_limit_km == pytest.approx(1200 * 0.150 * 0.75)
    s = limited(endurance_s=1200.0, speed_m_s=150.0, max_length_km=150.0)
    assert s.route.length_limit_km == 150.0  # the shorter of the two
    again = scenario_from_dict(s.to_dict())  # the fields survive a round trip
    assert (again.route.max_length_km, again.route.endurance_s) == (150.0, 1200.0)


def test_range_fields_are_checked_naming_the_field_and_both_numbers():
    with pytest.raises(ScenarioError) as e:
        limited(endurance_s=600.0)
    assert "route.endurance_s" in str(e.value) and "speed_m_s" in str(e.value)
    d = direct_km(field(2))
    with pytest.raises(ScenarioError) as e:
        limited(max_length_km=100.0)
    msg = str(e.value)
    assert "route.max_length_km" in msg and "100" in msg and f"{d:.3f}" in msg
    with pytest.raises(ScenarioError) as e:
        limited(endurance_s=600.0, speed_m_s=100.0, reserve_fraction=0.5)  # 30 km
    assert "route.endurance_s" in str(e.value) and "30.000 km" in str(e.value)
    for bad in ({"max_length_km": -1}, {"max_length_km": 0}, {"reserve_fraction": 0.95}, {"endurance_s": "x"}):
        with pytest.raises(ScenarioError) as e:
            limited(speed_m_s=100.0, **bad)
        assert f"route.{next(iter(bad))}" in str(e.value)
