"""The flown track and its survivability (mavplan/replan/track.py): a reached waypoint reported
after a position already past it, and the goal, go where the vehicle turned, never as a spike
back; a flight without threats scores what was planned."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mavplan.cli import main
from mavplan.geo import enu_km_to_geodetic
from mavplan.planning.scenario import load_scenario
from mavplan.replan.track import Track, flown_km

ROOT = Path(__file__).resolve().parent.parent


def _track(points):
    t = Track()
    for lat, lon in points:
        t.add(lat, lon)
    return t


def test_a_corner_reported_after_a_position_past_it_goes_before_that_position():
    # east along lat 0 to the corner (0, 1), then north; the last sample is already on the new leg
    t = _track([(0.0, 0.0), (0.0, 0.5), (0.0, 0.9), (0.3, 1.0)])
    t.add_corner(0.0, 1.0)
    assert t._pts == [(0.0, 0.0), (0.0, 0.5), (0.0, 0.9), (0.0, 1.0), (0.3, 1.0)]


def test_a_corner_reported_in_time_is_appended():
    t = _track([(0.0, 0.0), (0.0, 0.5), (0.0, 0.9)])
    t.add_corner(0.0, 1.0)
    assert t._pts[-1] == (0.0, 1.0) and len(t) == 4


def test_the_goal_ends_the_track_and_what_was_flown_after_it_is_dropped():
    # past the goal (0, 1) the vehicle turned back towards home; two samples came before the end
    t = _track([(0.0, 0.0), (0.0, 0.6), (0.0, 1.1), (0.0, 0.8)])
    t.end_at(0.0, 1.0)
    assert t._pts == [(0.0, 0.0), (0.0, 0.6), (0.0, 1.0)]


def test_flown_km_ends_at_the_goal_in_enu_km():
    s = load_scenario(ROOT / "missions" / "paper-30km.toml")
    pts = [(2.0, 2.0), (10.0, 10.0), (29.0, 29.0), (27.0, 29.5)]  # the last two past the goal (28, 28)
    t = _track([tuple(map(float, enu_km_to_geodetic(x, y, s.origin))) for x, y in pts])
    got = flown_km(t, s.origin, s.route.goal_km)
    assert got.shape == (3, 2) and np.allclose(got[-1], s.route.goal_km, atol=1e-6)


@pytest.mark.timeout(90)
def test_a_flight_without_threats_scores_the_planned_route(tmp_path):
    """Before the fix, 2 of 9 such flights at x1000 scored S 0.43-0.48 with 6 legs against the
    plan's 0.7774 and 4: a reached corner appended after a sample past it made a spike."""
    for run in range(4):
        ev = tmp_path / f"fly{run}.jsonl"
        argv = ["fly", str(ROOT / "missions" / "paper-30km.toml"), "--speedup", "1000", "--quiet", "--events", str(ev)]
        assert main(argv) == 0
        lines = [json.loads(x) for x in ev.read_text().splitlines()]
        summary, route = lines[-1], next(e for e in lines if e["event"] == "mission_uploaded")["route_km"]
        assert summary["event"] == "summary" and summary["goal_reached"]
        assert summary["flown_survivability"] == pytest.approx(summary["initial_route_survivability"], rel=2e-3)
        # the points scored are the planned route's turns: no spike, nothing after the goal
        legs = np.asarray(summary["track_km"])
        assert len(legs) - 1 == summary["track_legs"] and legs.shape == np.shape(route), legs
        assert np.allclose(legs, route, atol=0.1), legs
