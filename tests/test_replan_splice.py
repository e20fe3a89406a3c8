"""The pure parts of replanning: splicing a new route into the mission, comparing routes,
reducing a flown track to its legs."""

from __future__ import annotations

import numpy as np
import pytest

from mavplan.mission.builder import build_mission, route_from_mission
from mavplan.planning.polyline import route_distance_km, same_route
from mavplan.planning.scenario import Threat, scenario_from_dict
from mavplan.replan.splice import initial_plan, splice
from mavplan.replan.track import Track, field_of, simplify_km, track_survivability

S = scenario_from_dict(
    {
        "origin": {"lat_deg": 36.0, "lon_deg": 127.0},
        "area": {"x_km": [0, 30], "y_km": [0, 30]},
        "route": {"start_km": [2, 2], "goal_km": [28, 28], "altitude_m": 500, "speed_m_s": 25, "takeoff_alt_m": 80},
        "threats": [],
    }
)
ROUTE = np.array([[2, 2], [10, 4], [16, 12], [22, 20], [28, 28]], dtype=float)


@pytest.mark.parametrize("flavour, first", [("ardupilot", 3), ("px4", 2)])
def test_initial_plan_knows_where_each_route_waypoint_is(flavour, first):
    p = initial_plan(ROUTE, S, flavour)
    assert p.first_wp_seq == first and list(p.wp_seq) == list(range(first, first + 4))
    assert all(p.mission.items[q].command == 16 for q in p.wp_seq)
    assert p.goal_seq == len(p.mission) - 2 and p.mission.items[-1].command == 20
    assert p.mission == build_mission(ROUTE, S, flavour)


@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_splice_keeps_what_was_flown_and_puts_the_new_first_waypoint_at_the_current_index(flavour):
    p = initial_plan(ROUTE, S, flavour)
    cur = int(p.wp_seq[2])  # flying to route point 3, (22, 20)
    pos = np.array([17.0, 13.5])
    new = np.array([pos, [14, 20], [20, 26], [28, 28]])
    q, first = splice(p, new, cur, S, flavour)
    assert first == cur
    assert q.mission.items[:cur] == p.mission.items[:cur]  # home, takeoff, speed, flown waypoints
    n = len(q.mission)
    assert n == cur + 3 + 1 and q.mission.items[-1].command == 20
    assert [it.seq for it in q.mission.items] == list(range(n))
    back = route_from_mission(q.mission, S.origin, has_home=flavour == "ardupilot")
    want = np.vstack([ROUTE[:3], new[1:]]) if flavour == "ardupilot" else np.vstack([ROUTE[1:3], new[1:]])
    assert np.abs(back - want).max() < 1e-4
    assert np.allclose(q.route_km, np.vstack([ROUTE[:3], new[1:]]))
    assert list(q.wp_seq) == [int(p.wp_seq[0]), int(p.wp_seq[1]), cur, cur + 1, cur + 2]
    # the remaining route of the spliced plan is the position and the new waypoints
    assert np.allclose(q.remaining_km(pos, first), new)


def test_splice_before_the_route_keeps_the_takeoff():
    p = initial_plan(ROUTE, S, "ardupilot")
    new = np.array([[2, 2], [5, 15], [28, 28]], dtype=float)
    q, first = splice(p, new, 1, S, "ardupilot")  # still at the takeoff (seq 1)
    assert first == p.first_wp_seq == 3
    assert [it.command for it in q.mission.items] == [16, 22, 178, 16, 16, 20]
    assert np.allclose(q.remaining_km([2, 2], 1), new)


def test_remaining_route_from_the_current_item():
    p = initial_plan(ROUTE, S, "ardupilot")
    r = p.remaining_km([12, 7], int(p.wp_seq[2]))
    assert np.allclose(r, [[12, 7], [22, 20], [28, 28]])


def test_route_distance_and_sameness():
    a = np.array([[0, 0], [10, 0], [20, 0]], dtype=float)
    assert route_distance_km(a, a) == pytest.approx(0.0, abs=1e-12)
    assert route_distance_km(a, [[0, 0], [20, 0]]) == pytest.approx(0.0, abs=1e-12)  # same line
    b = np.array([[0, 0], [10, 3], [20, 0]], dtype=float)
    assert route_distance_km(a, b) == pytest.approx(3.0, abs=0.01)
    assert same_route(a, [[0, 0], [10, 0.05], [20, 0]], tol_km=0.1)
    assert not same_route(a, b, tol_km=0.1)


def test_simplify_keeps_the_corners_and_scores_a_sampled_track_as_its_legs():
    legs = np.array([[0, 0], [10, 0], [10, 10]], dtype=float)
    t = np.linspace(0, 1, 50)[:, None]
    sampled = np.vstack([legs[0] + t * (legs[1] - legs[0]), legs[1] + t[1:] * (legs[2] - legs[1])])
    sampled = sampled + np.random.default_rng(0).normal(0, 0.001, sampled.shape)
    got = simplify_km(sampled, 0.05)
    assert len(got) == 3 and np.abs(got - legs).max() < 0.01
    fld = field_of((Threat(5.0, 1.0, 1.0, 0.8, 1),))
    s_legs = track_survivability(legs, fld)
    assert track_survivability(sampled, fld, tol_km=0.05) == pytest.approx(s_legs, rel=1e-2)
    assert track_survivability(legs[:1], fld) == 1.0


def test_track_drops_repeats_and_stays_bounded():
    tr = Track(max_points=100)
    tr.add(36.0, 127.0)
    tr.add(36.0, 127.0)
    assert len(tr) == 1
    for i in range(1000):
        tr.add(36.0 + i * 1e-4, 127.0)
    assert len(tr) <= 100
    km = tr.km(S.origin)
    assert km.shape[1] == 2 and np.all(np.diff(km[:, 1]) > 0)  # still in flown order
