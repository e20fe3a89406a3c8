"""A range limit in flight: the first plan is within it, and each replan within what is left of
it after the track flown (mavplan/replan/loop.py ``_plan_options``; issue 12). The embedded
simulated vehicle on real UDP sockets on 127.0.0.1, a THREAT sent on the threats link."""

from __future__ import annotations

import math

import numpy as np
import pytest
import test_replan as tr
from test_replan import ADD, SCENARIO, SITE_KM, e7, fly_until, sender, uploaded_replans, x_km

from mavplan.planning.pipeline import PlanOptions
from mavplan.planning.polyline import length_km
from mavplan.replan import FlyOptions

session = tr.session  # the fixture: FlySessions with the embedded vehicle, closed after
DIRECT_KM = math.dist(SCENARIO.route.start_km, SCENARIO.route.goal_km)  # 24 km


def fly_with_a_threat(session, limit_km):
    fs = session(options=FlyOptions(timeout_s=30.0, plan=PlanOptions(max_length_km=limit_km)))
    rp = fs.replanner
    rp.start()
    tx = sender(fs)
    try:
        fly_until(fs, lambda: x_km(fs) > 5.0, check=False)
        tx.mav.threat_send(0, 0, 0, 77, ADD, *e7(*SITE_KM), 1500.0, 0.9)
        fly_until(fs, lambda: len(fs.events.of("replan")) >= 1, check=False)
    finally:
        tx.close()
    while not rp._done():
        rp.step()
    return fs, rp.finish("test")


@pytest.mark.timeout(60)
def test_each_replan_is_within_the_range_left_and_the_flight_within_the_limit(session):
    limit = 1.04 * DIRECT_KM
    fs, res = fly_with_a_threat(session, limit)
    first = fs.events.of("mission_uploaded")[0]
    assert first["length_limit_km"] == limit and first["length_km"] <= limit
    rep = uploaded_replans(fs)[0]
    flown_before = rep["position_km"][0] - SCENARIO.route.start_km[0]  # along y = 15
    assert flown_before > 2.0
    # the range left: the limit less the track flown (within the track's sampling)
    assert rep["length_limit_km"] == pytest.approx(limit - flown_before, abs=0.3)
    assert length_km(rep["route_km"]) <= rep["length_limit_km"] + 1e-3  # route_km is rounded to 0.1 m
    assert rep["survivability_after"] > rep["survivability_before"]
    assert res.goal_reached
    assert length_km(np.asarray(res.summary["track_km"])) <= limit + 0.2  # corners cut, not added


@pytest.mark.timeout(60)
def test_without_range_left_for_a_detour_the_replan_is_the_straight_line(session):
    fs, res = fly_with_a_threat(session, 1.0001 * DIRECT_KM)
    rep = uploaded_replans(fs) or fs.events.of("replan")
    # nothing but the straight line fits: the replan keeps it (same route) or flies it
    assert rep[0]["length_limit_km"] == pytest.approx(math.dist(rep[0]["position_km"], SCENARIO.route.goal_km), abs=0.3)
    assert res.goal_reached
