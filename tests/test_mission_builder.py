"""The mission layout of docs/conventions.md, built from a planned route."""

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mav

from mavplan import geo
from mavplan.errors import InputError
from mavplan.mission.builder import build_mission, drop_home, fence_from_scenario, route_from_mission
from mavplan.mission.items import FENCE, MISSION
from mavplan.planning.scenario import scenario_from_dict
from mavplan.planning.threat_model import DEFAULT_FENCE_PK, exclusion_radius_km

ROUTE = np.array([[20.0, 20.0], [95.5, 160.25], [210.0, 230.0], [310.75, 300.5], [380.0, 380.0]])


def scenario(lat=36.0, lon=127.0, alt=42.0, **route):
    r = {"start_km": [20.0, 20.0], "goal_km": [380.0, 380.0], "altitude_m": 1000.0}
    r.update(route)
    return scenario_from_dict(
        {
            "origin": {"lat_deg": lat, "lon_deg": lon, "alt_m": alt},
            "area": {"x_km": [0.0, 400.0], "y_km": [0.0, 400.0]},
            "route": r,
            "threats": [
                {"x_km": 120.0, "y_km": 85.0, "sigma_km": 12.0, "pk_max": 0.9, "id": 7},
                {"x_km": 300.0, "y_km": 250.0, "sigma_km": 5.0},
                {"x_km": 200.0, "y_km": 200.0, "sigma_km": 9.0, "pk_max": 0.04},
            ],
        },
        name="t",
    )


def commands(m):
    return [it.command for it in m]


def test_ardupilot_layout_with_every_option():
    s = scenario(speed_m_s=100.0, takeoff_alt_m=150.0, acceptance_radius_m=80.0, final_action="RTL")
    m = build_mission(ROUTE, s, "ardupilot")
    assert m.mission_type == MISSION
    assert commands(m) == [
        mav.MAV_CMD_NAV_WAYPOINT,
        mav.MAV_CMD_NAV_TAKEOFF,
        mav.MAV_CMD_DO_CHANGE_SPEED,
        *[mav.MAV_CMD_NAV_WAYPOINT] * 4,
        mav.MAV_CMD_NAV_RETURN_TO_LAUNCH,
    ]
    assert [it.seq for it in m] == list(range(len(m)))
    assert [it.current for it in m] == [1] + [0] * (len(m) - 1)
    assert all(it.autocontinue == 1 for it in m)
    lat, lon = geo.enu_km_to_geodetic(ROUTE[:, 0], ROUTE[:, 1], s.origin)
    home, takeoff, speed = m[0], m[1], m[2]
    assert home.frame == mav.MAV_FRAME_GLOBAL and home.z == 42.0
    assert (home.x, home.y) == (round(lat[0] * 1e7), round(lon[0] * 1e7))
    assert takeoff.frame == mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT and takeoff.z == 150.0
    assert (takeoff.x, takeoff.y) == (home.x, home.y)
    assert speed.frame == mav.MAV_FRAME_MISSION
    assert (speed.param1, speed.param2, speed.param3) == (0.0, 100.0, -1.0)
    wps = m.items[3:7]
    for k, it in enumerate(wps, start=1):
        assert it.frame == mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
        assert it.z == 1000.0 and it.param2 == 80.0
        assert (it.x, it.y) == (round(lat[k] * 1e7), round(lon[k] * 1e7))
        assert isinstance(it.x, int) and isinstance(it.y, int)
    assert m[-1].frame == mav.MAV_FRAME_MISSION and (m[-1].x, m[-1].y) == (0, 0)


def test_minimal_layout_takes_off_at_the_default_altitude_without_speed():
    """A route on the ground gets a NAV_TAKEOFF even when the scenario names no altitude:
    ArduCopter refuses AUTO on the ground without one ("Auto: Missing Takeoff Cmd",
    ArduCopter/mode_auto.cpp ModeAuto::init) and ArduPlane does not leave the runway."""
    s = scenario()
    m = build_mission(ROUTE, s)
    assert commands(m) == [mav.MAV_CMD_NAV_WAYPOINT, mav.MAV_CMD_NAV_TAKEOFF] + [mav.MAV_CMD_NAV_WAYPOINT] * 4 + [
        mav.MAV_CMD_NAV_RETURN_TO_LAUNCH
    ]
    assert m[1].z == 30.0 and (m[1].x, m[1].y) == (m[0].x, m[0].y)
    assert [it.param2 for it in m.items[2:6]] == [50.0] * 4  # the default acceptance radius
    assert build_mission(ROUTE, scenario(altitude_m=20.0))[1].z == 20.0  # never above the cruise altitude


def test_an_airborne_route_has_no_takeoff():
    m = build_mission(ROUTE, scenario(airborne=True))
    assert commands(m) == [mav.MAV_CMD_NAV_WAYPOINT] * 5 + [mav.MAV_CMD_NAV_RETURN_TO_LAUNCH]


@pytest.mark.parametrize(
    "route, field",
    [
        ({"airborne": True, "takeoff_alt_m": 50.0}, "route.takeoff_alt_m"),
        ({"airborne": "yes"}, "route.airborne"),
        ({"altitude_m": 0.0}, "route.altitude_m"),
        ({"altitude_m": -800.0}, "route.altitude_m"),
    ],
)
def test_contradictory_or_impossible_routes_are_refused(route, field):
    with pytest.raises(InputError) as e:
        scenario(**route)
    assert e.value.field == field


@pytest.mark.parametrize(
    "action, command, z", [("LAND", mav.MAV_CMD_NAV_LAND, 0.0), ("LOITER", mav.MAV_CMD_NAV_LOITER_UNLIM, 1000.0)]
)
def test_final_action_at_the_goal(action, command, z):
    m = build_mission(ROUTE, scenario(final_action=action))
    last, goal = m[-1], m[-2]
    assert last.command == command and last.z == z
    assert (last.x, last.y) == (goal.x, goal.y)
    assert last.frame == mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT


def test_px4_is_ardupilot_without_home():
    s = scenario(speed_m_s=30.0, takeoff_alt_m=100.0)
    ap = build_mission(ROUTE, s, "ardupilot")
    px = build_mission(ROUTE, s, "PX4")
    assert len(px) == len(ap) - 1
    assert px[0].command == mav.MAV_CMD_NAV_TAKEOFF and px[0].current == 1
    assert px == drop_home(ap)
    for a, b in zip(ap.items[1:], px.items):
        assert (a.command, a.frame, a.x, a.y, a.z, a.param2) == (b.command, b.frame, b.x, b.y, b.z, b.param2)


def test_positions_are_rounded_not_truncated():
    # southern and western hemisphere: truncation toward zero and rounding differ in sign too
    s = scenario(lat=-33.87, lon=-70.65, airborne=True)  # one item per route point: home, waypoints
    rng = np.random.default_rng(5)
    route = np.vstack([[20, 20], rng.uniform(0, 400, (60, 2)), [380, 380]])
    m = build_mission(route, s)
    lat, lon = geo.enu_km_to_geodetic(route[:, 0], route[:, 1], s.origin)
    xs = np.array([it.x for it in m.items[:-1]])
    ys = np.array([it.y for it in m.items[:-1]])
    assert np.array_equal(xs, np.rint(lat * 1e7).astype(int))
    assert np.array_equal(ys, np.rint(lon * 1e7).astype(int))
    # the check above means something: truncation would differ on many of these points
    assert np.sum(np.trunc(lat * 1e7).astype(int) != xs) > 10


def test_route_back_from_the_mission_within_1cm():
    s = scenario(speed_m_s=50.0, takeoff_alt_m=100.0, final_action="LAND")
    m = build_mission(ROUTE, s)
    back = route_from_mission(m, s.origin)
    assert back.shape == ROUTE.shape
    assert np.max(np.hypot(*(back - ROUTE).T)) * 1e5 < 1.0  # cm
    back_px4 = route_from_mission(build_mission(ROUTE, s, "px4"), s.origin, has_home=False)
    assert np.max(np.hypot(*(back_px4 - ROUTE[1:]).T)) * 1e5 < 1.0


@pytest.mark.parametrize("route", [np.zeros((1, 2)), np.zeros((3, 3)), [[0, 0], [1, float("nan")]], "abc"])
def test_bad_route_is_an_input_error(route):
    with pytest.raises(InputError, match="route_km"):
        build_mission(route, scenario())


def test_bad_flavour_is_an_input_error():
    with pytest.raises(InputError, match="flavour"):
        build_mission(ROUTE, scenario(), "inav")


def test_fence_from_scenario():
    s = scenario()
    f = fence_from_scenario(s)
    assert f.mission_type == FENCE
    # the third threat (pk_max 0.04) never reaches the 0.05 level: no circle
    assert len(f) == 2
    assert all(it.command == mav.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION and it.frame == mav.MAV_FRAME_GLOBAL for it in f)
    r_expected = exclusion_radius_km(np.array([12.0, 5.0]), np.array([0.9, 1.0]), DEFAULT_FENCE_PK) * 1000.0
    assert np.allclose([it.param1 for it in f], r_expected)
    # pk at the circle's edge is the fence level
    assert math.isclose(0.9 * math.exp(-((f[0].param1 / 1000.0) ** 2) / (2 * 12.0**2)), DEFAULT_FENCE_PK)
    e, n = geo.geodetic_to_enu_km(np.array([it.x for it in f]) / 1e7, np.array([it.y for it in f]) / 1e7, s.origin)
    assert np.max(np.hypot(e - [120.0, 300.0], n - [85.0, 250.0])) * 1e5 < 1.0
