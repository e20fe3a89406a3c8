"""Mission files: round trips item by item, what other tools need, bad input, the CLI."""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavwp
from pymavlink.dialects.v20 import common as mav

from mavplan import geo
from mavplan.cli import main
from mavplan.errors import InputError, MissionFileError
from mavplan.mission.builder import build_mission, route_from_mission
from mavplan.mission.items import Mission, MissionItem
from mavplan.missionfiles import (
    MissionFile,
    export_route,
    read_mission,
    read_mission_file,
    write_mission,
    write_mission_file,
)
from mavplan.missionfiles.model import circles_from_scenario
from mavplan.planning.scenario import scenario_from_dict
from mavplan.planning.threat_model import exclusion_radius_km

ROUTE = np.array([[20.0, 20.0], [95.123456, 160.25], [210.0, 230.987654], [310.75, 300.5], [380.0, 380.0]])
SUFFIXES = [".waypoints", ".plan", ".geojson"]


def make_scenario(**route):
    r = {
        "start_km": [20.0, 20.0],
        "goal_km": [380.0, 380.0],
        "altitude_m": 1000.0,
        "speed_m_s": 100.0,
        "takeoff_alt_m": 150.0,
        "final_action": "LOITER",
    }
    r.update(route)
    return scenario_from_dict(
        {
            "origin": {"lat_deg": 36.0, "lon_deg": 127.0, "alt_m": 35.5},
            "area": {"x_km": [0.0, 400.0], "y_km": [0.0, 400.0]},
            "route": r,
            "threats": [
                {"x_km": 120.0, "y_km": 85.0, "sigma_km": 12.0, "pk_max": 0.9, "id": 7},
                {"x_km": 300.0, "y_km": 250.0, "sigma_km": 5.0},
                {"x_km": 200.0, "y_km": 330.0, "sigma_km": 20.0, "pk_max": 0.5},
            ],
        },
        name="files-test",
    )


@pytest.fixture
def sc():
    return make_scenario()


def odd_mission():
    """Items with awkward values: tiny and negative params, a NaN param, a local-frame item."""
    items = [
        MissionItem(0, mav.MAV_FRAME_GLOBAL, mav.MAV_CMD_NAV_WAYPOINT, current=1, x=-338700001, y=-706499999, z=512.25),
        MissionItem(
            1,
            mav.MAV_FRAME_GLOBAL_RELATIVE_ALT,
            mav.MAV_CMD_NAV_WAYPOINT,
            param1=1e-05,
            param2=-3.5,
            param4=float("nan"),
            x=-338712345,
            y=-706512345,
            z=0.1,
        ),
        MissionItem(2, mav.MAV_FRAME_MISSION, mav.MAV_CMD_DO_JUMP, param1=1.0, param2=3.0),
        MissionItem(3, mav.MAV_FRAME_LOCAL_NED, mav.MAV_CMD_NAV_WAYPOINT, x=123456, y=-98765, z=-10.0),
        MissionItem(
            4,
            mav.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
            mav.MAV_CMD_NAV_LOITER_TIME,
            autocontinue=0,
            param1=30.0,
            param3=-75.0,
            x=1799999999 // 20,
            y=1799999999,
            z=60.0,
        ),
    ]
    return Mission(tuple(items))


def same_items(a: Mission, b: Mission):
    assert len(a) == len(b)
    for x, y in zip(a, b):
        for f in ("seq", "frame", "command", "current", "autocontinue", "x", "y", "mission_type"):
            assert getattr(x, f) == getattr(y, f), (x.seq, f)
        for f in ("param1", "param2", "param3", "param4", "z"):
            u, v = getattr(x, f), getattr(y, f)
            assert (math.isnan(u) and math.isnan(v)) or u == v, (x.seq, f, u, v)


# ------------------------------------------------------------------------------ round trips


@pytest.mark.parametrize("suffix", SUFFIXES)
@pytest.mark.parametrize("final_action", ["RTL", "LAND", "LOITER"])
def test_export_round_trip_item_by_item(tmp_path, suffix, final_action):
    s = make_scenario(final_action=final_action)
    path = export_route(tmp_path / f"m{suffix}", s, ROUTE)
    assert path == tmp_path / f"m{suffix}"
    same_items(read_mission(path), build_mission(ROUTE, s, "ardupilot"))
    assert [p.name for p in tmp_path.iterdir()] == [path.name]  # atomic write leaves no temp file


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_awkward_items_round_trip(tmp_path, suffix):
    m = odd_mission()
    p = write_mission(tmp_path / f"odd{suffix}", m, flavour="px4")
    mf = read_mission_file(p)
    if suffix == ".plan":
        # .plan keeps only the home position of item 0 (QGC's plannedHomePosition) and not `current`
        assert (mf.mission[0].x, mf.mission[0].y, mf.mission[0].z) == (m[0].x, m[0].y, m[0].z)
        assert mf.flavour == "px4"
    same_items(mf.mission, m)


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_km_to_latlon_to_km_within_1cm_through_files(tmp_path, sc, suffix):
    p = export_route(tmp_path / f"r{suffix}", sc, ROUTE)
    back = route_from_mission(read_mission(p), sc.origin)
    assert back.shape == ROUTE.shape
    assert np.max(np.hypot(*(back - ROUTE).T)) * 1e5 < 1.0  # cm


def test_fence_round_trips_through_plan_and_geojson(tmp_path, sc):
    circles = circles_from_scenario(sc)
    for suffix in (".plan", ".geojson"):
        mf = read_mission_file(export_route(tmp_path / f"f{suffix}", sc, ROUTE))
        assert mf.circles == circles
        assert mf.fence_mission() == MissionFile(build_mission(ROUTE, sc), circles=circles).fence_mission()


def test_convert_chain_reproduces_the_waypoints_file(tmp_path, sc):
    first = export_route(tmp_path / "a.waypoints", sc, ROUTE)
    assert main(["convert", str(first), str(tmp_path / "b.plan")]) == 0
    assert main(["convert", str(tmp_path / "b.plan"), str(tmp_path / "c.geojson")]) == 0
    assert main(["convert", str(tmp_path / "c.geojson"), str(tmp_path / "d.waypoints")]) == 0
    assert (tmp_path / "d.waypoints").read_bytes() == first.read_bytes()
    assert json.loads((tmp_path / "b.plan").read_text())["mission"]["firmwareType"] == mav.MAV_AUTOPILOT_ARDUPILOTMEGA
    assert main(["convert", "--flavour", "px4", str(first), str(tmp_path / "e.plan")]) == 0
    assert json.loads((tmp_path / "e.plan").read_text())["mission"]["firmwareType"] == mav.MAV_AUTOPILOT_PX4


# ------------------------------------------------------------------------------ .waypoints


def test_waypoints_file_layout(tmp_path, sc):
    p = export_route(tmp_path / "m.waypoints", sc, ROUTE)
    lines = p.read_text().splitlines()
    assert lines[0] == "QGC WPL 110"
    m = build_mission(ROUTE, sc)
    assert len(lines) == len(m) + 1
    for line, it in zip(lines[1:], m):
        cols = line.split("\t")
        assert len(cols) == 12
        assert [int(c) for c in cols[:4]] == [it.seq, it.current, it.frame, it.command]
        if it.is_global:
            assert len(cols[8].split(".")[1]) >= 8  # more than mavwp's 6 decimals


def test_mavwp_loads_our_waypoints(tmp_path, sc):
    p = export_route(tmp_path / "m.waypoints", sc, ROUTE)
    m = build_mission(ROUTE, sc)
    loader = mavwp.MAVWPLoader()
    assert loader.load(str(p)) == len(m)
    for i, it in enumerate(m):
        w = loader.wp(i)
        assert (w.seq, w.frame, w.command, w.current, w.autocontinue) == (
            it.seq,
            it.frame,
            it.command,
            it.current,
            it.autocontinue,
        )
        assert (w.param1, w.param2, w.param3, w.param4, w.z) == (it.param1, it.param2, it.param3, it.param4, it.z)
        if it.is_global:
            d_m = geo_distance_m(w.x, w.y, it.x / 1e7, it.y / 1e7)
            assert d_m < 0.01
    # and mavplan reads what mavwp writes (6 decimals: only within ~11 cm)
    loader.save(str(tmp_path / "mavwp.waypoints"))
    back = read_mission(tmp_path / "mavwp.waypoints")
    assert [it.command for it in back] == [it.command for it in m]
    assert max(geo_distance_m(a.x / 1e7, a.y / 1e7, b.x / 1e7, b.y / 1e7) for a, b in zip(back, m)) < 0.12


def geo_distance_m(lat1, lon1, lat2, lon2):
    return math.hypot(
        math.radians(lat1 - lat2) * 6.371e6, math.radians(lon1 - lon2) * 6.371e6 * math.cos(math.radians(lat1))
    )


def test_waypoints_reader_accepts_mission_planner_quirks(tmp_path):
    text = (
        "QGC WPL 110\r\n"
        "0\t1\t0\t0\t0\t0\t0\t0\t-35.3632621\t149.1652374\t584.090000\t1\r\n"
        "# a comment line, as mavwp allows\r\n"
        "\r\n"
        "1 0 3 16 0.000000 0.000000 0.000000 0.000000 -35.36 149.16 100.000000 1\r\n"
    )
    p = tmp_path / "mp.waypoints"
    p.write_bytes(text.encode())
    m = read_mission(p)
    assert [it.command for it in m] == [mav.MAV_CMD_NAV_WAYPOINT, mav.MAV_CMD_NAV_WAYPOINT]
    assert (m[0].x, m[0].y, m[0].z) == (-353632621, 1491652374, 584.09)
    assert (m[1].frame, m[1].x, m[1].y) == (3, -353600000, 1491600000)


@pytest.mark.parametrize(
    "text, where, what",
    [
        ("", "line 1", "QGC WPL 110"),
        ("QGC WPL 120\n", "line 1", "QGC WPL 110"),
        ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t36.0\t127.0\t0\n", "line 2", "12 tab-separated columns"),
        (
            "QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t36.0\t127.0\t0\t1\n1\t0\t3\tX\t0\t0\t0\t0\t36\t127\t1\t1\n",
            "line 3",
            "integers",
        ),
        ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\tlat\t127.0\t0\t1\n", "line 2", "numbers"),
        (
            "QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t36.0\t127.0\t0\t1\n2\t0\t3\t16\t0\t0\t0\t0\t36\t127\t1\t1\n",
            "line 3",
            "sequence number",
        ),
        ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t96.0\t127.0\t0\t1\n", "line 2", "latitude"),
        ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t36.0\tnan\t0\t1\n", "line 2", "finite"),
        ("QGC WPL 110\n0\t7\t0\t16\t0\t0\t0\t0\t36.0\t127.0\t0\t1\n", "line 2", "current"),
    ],
)
def test_bad_waypoints_name_the_line(tmp_path, text, where, what):
    p = tmp_path / "bad.waypoints"
    p.write_text(text)
    with pytest.raises(MissionFileError) as ei:
        read_mission(p)
    msg = str(ei.value)
    assert str(p) in msg and where in msg and what in msg


# ------------------------------------------------------------------------------ .plan


def mavsdk_import(root, ardupilot=True):
    """What MAVSDK's MissionImport::parse_json requires and builds (mission_import.cpp), in Python:
    returns (mission items as tuples, geofence items as tuples) or raises AssertionError."""
    assert root.get("version") == 1
    mission = root.get("mission")
    assert mission, "No mission found in .plan."
    assert mission.get("version") == 2
    items = []
    for it in mission["items"]:
        assert it.get("type") == "SimpleItem"
        for key in ("command", "autoContinue", "frame", "params"):
            assert key in it and it[key] is not None, key
        assert isinstance(it["params"], list)
        p = [math.nan if v is None else v for v in (it["params"] + [None] * 7)[:7]]
        frame = it["frame"]
        conv = (lambda v: int(v)) if frame == mav.MAV_FRAME_MISSION else (lambda v: int(round(v * 1e7)))
        items.append(
            (
                frame,
                it["command"],
                1 if it["autoContinue"] else 0,
                p[0],
                p[1],
                p[2],
                p[3],
                conv(0 if it["params"][4] is None else it["params"][4]),
                conv(0 if it["params"][5] is None else it["params"][5]),
                p[6],
            )
        )
    if ardupilot and mission.get("plannedHomePosition"):
        h = mission["plannedHomePosition"]
        assert isinstance(h, list) and len(h) == 3
        items.insert(
            0,
            (
                mav.MAV_FRAME_GLOBAL_INT,
                mav.MAV_CMD_NAV_WAYPOINT,
                1,
                0,
                0,
                0,
                0,
                int(round(h[0] * 1e7)),
                int(round(h[1] * 1e7)),
                h[2],
            ),
        )
    fence = root.get("geoFence")
    assert fence, "MAVSDK refuses a .plan without geoFence"
    assert fence.get("version") == 2
    fence_items = []
    for c in fence.get("circles", []):
        fence_items.append(
            (
                mav.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION if c["inclusion"] else mav.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
                c["circle"]["radius"],
                int(round(c["circle"]["center"][0] * 1e7)),
                int(round(c["circle"]["center"][1] * 1e7)),
            )
        )
    rally = root.get("rallyPoints")
    assert rally, "MAVSDK refuses a .plan without rallyPoints"
    assert rally.get("version") == 2
    return items, fence_items


def qgc_accepts(root):
    """The key checks of QGroundControl's PlanMasterController / MissionController::_loadJsonMissionFileV2 /
    MissionItem::load / GeoFenceController::load / QGCFenceCircle / QGCMapCircle / RallyPointController."""
    assert isinstance(root.get("groundStation"), str)
    assert root.get("fileType") == "Plan" and root.get("version") == 1
    for key in ("mission", "geoFence", "rallyPoints"):
        assert isinstance(root.get(key), dict), key
    m = root["mission"]
    assert isinstance(m["plannedHomePosition"], list) and len(m["plannedHomePosition"]) == 3
    assert all(isinstance(v, (int, float)) for v in m["plannedHomePosition"])
    assert isinstance(m["items"], list) and isinstance(m["firmwareType"], int)
    for key in ("vehicleType", "cruiseSpeed", "hoverSpeed"):
        assert isinstance(m[key], (int, float)), key
    for it in m["items"]:
        assert it["type"] == "SimpleItem"
        assert isinstance(it["frame"], int) and isinstance(it["command"], int)
        assert isinstance(it["autoContinue"], bool)
        assert isinstance(it["params"], list) and len(it["params"]) == 7
        assert all(v is None or isinstance(v, (int, float)) for v in it["params"])
        alt_keys = [k in it for k in ("AltitudeMode", "Altitude", "AMSLAltAboveTerrain")]
        assert all(alt_keys) or not any(alt_keys)
    f = root["geoFence"]
    assert f["version"] == 2 and isinstance(f["circles"], list) and isinstance(f["polygons"], list)
    for c in f["circles"]:
        assert c["version"] == 1 and isinstance(c["inclusion"], bool)
        assert len(c["circle"]["center"]) == 2 and isinstance(c["circle"]["radius"], (int, float))
    r = root["rallyPoints"]
    assert r["version"] == 2 and isinstance(r["points"], list)


def test_plan_satisfies_mavsdk_and_qgc(tmp_path, sc):
    p = export_route(tmp_path / "m.plan", sc, ROUTE)
    root = json.loads(p.read_text())
    qgc_accepts(root)
    items, fence_items = mavsdk_import(root)
    m = build_mission(ROUTE, sc)
    assert len(items) == len(m)
    for got, it in zip(items[1:], m.items[1:]):
        assert got == (
            it.frame,
            it.command,
            it.autocontinue,
            it.param1,
            it.param2,
            it.param3,
            it.param4,
            it.x,
            it.y,
            it.z,
        )
    assert items[0][7:] == (m[0].x, m[0].y, m[0].z)
    # geofence: every threat that can reach the 0.05 level, as an exclusion circle
    assert len(fence_items) == 3
    radii = exclusion_radius_km(sc.threat_sigma_km, sc.threat_pk_max, 0.05) * 1000.0
    for (cmd, radius, x, y), r_m, t in zip(fence_items, radii, sc.threats):
        assert cmd == mav.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
        assert math.isclose(radius, r_m)
        e, n = geo.geodetic_to_enu_km(x / 1e7, y / 1e7, sc.origin)
        assert math.hypot(e - t.x_km, n - t.y_km) * 1e5 < 1.0
    assert root["mission"]["cruiseSpeed"] == 100.0
    assert root["mission"]["vehicleType"] == mav.MAV_TYPE_FIXED_WING
    assert root["rallyPoints"]["points"] == []


def test_plan_flavours(tmp_path, sc):
    ap = json.loads(export_route(tmp_path / "a.plan", sc, ROUTE).read_text())
    px = json.loads(export_route(tmp_path / "p.plan", sc, ROUTE, flavour="px4").read_text())
    assert ap["mission"]["firmwareType"] == mav.MAV_AUTOPILOT_ARDUPILOTMEGA
    assert px["mission"]["firmwareType"] == mav.MAV_AUTOPILOT_PX4
    # a .plan never lists home among its items: QGC and MAVSDK add it for ArduPilot only
    items_px4, _ = mavsdk_import(px, ardupilot=False)
    assert len(items_px4) == len(build_mission(ROUTE, sc, "px4"))
    assert ap["mission"]["items"] == px["mission"]["items"]


def plan_text(**changes):
    root = {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "x",
        "mission": {
            "version": 2,
            "firmwareType": 3,
            "plannedHomePosition": [36.0, 127.0, 0.0],
            "items": [
                {
                    "type": "SimpleItem",
                    "command": 16,
                    "frame": 3,
                    "autoContinue": True,
                    "params": [0, 0, 0, 0, 36.1, 127.1, 100],
                }
            ],
        },
        "geoFence": {"version": 2, "circles": [], "polygons": []},
        "rallyPoints": {"version": 2, "points": []},
    }
    for path, value in changes.items():
        obj = root
        keys = path.split("__")
        for k in keys[:-1]:
            obj = obj[int(k)] if k.isdigit() else obj[k]
        last = keys[-1]
        if value is KeyError:
            del obj[last]
        elif last.isdigit():
            obj[int(last)] = value
        else:
            obj[last] = value
    return json.dumps(root, indent=2)


@pytest.mark.parametrize(
    "text, key",
    [
        ('{"fileType": "Plan",\n "version": 1,\n "mission": {', "line 3"),
        (plan_text(fileType="Mission"), "fileType"),
        (plan_text(version=2), "version"),
        (plan_text(mission=KeyError), "mission"),
        (plan_text(mission__version=1), "mission.version"),
        (plan_text(mission__plannedHomePosition=[36.0]), "mission.plannedHomePosition"),
        (plan_text(mission__items__0__type="ComplexItem"), "mission.items[0]"),
        (plan_text(mission__items__0__params=[0, 0, 0]), "mission.items[0].params"),
        (plan_text(mission__items__0__autoContinue=KeyError), "mission.items[0].autoContinue"),
        (plan_text(mission__items__0__command="16"), "mission.items[0].command"),
        (plan_text(mission__items__0__params=[0, 0, 0, 0, 95.0, 127.0, 0]), "mission.items[0].params"),
        (plan_text(geoFence__version=3), "geoFence.version"),
        (
            plan_text(geoFence__circles=[{"circle": {"center": [36.0, 127.0]}, "inclusion": False, "version": 1}]),
            "geoFence.circles[0].circle.radius",
        ),
    ],
)
def test_bad_plan_names_the_key(tmp_path, text, key):
    p = tmp_path / "bad.plan"
    p.write_text(text)
    with pytest.raises(MissionFileError) as ei:
        read_mission(p)
    assert key in str(ei.value) and str(p) in str(ei.value)


def test_minimal_plan_reads(tmp_path):
    p = tmp_path / "ok.plan"
    p.write_text(plan_text())
    m = read_mission(p)
    assert [(it.command, it.frame, it.x, it.y, it.z) for it in m] == [
        (16, 0, 360000000, 1270000000, 0.0),
        (16, 3, 361000000, 1271000000, 100.0),
    ]


# ------------------------------------------------------------------------------ .geojson


def test_geojson_contents(tmp_path, sc):
    p = export_route(tmp_path / "m.geojson", sc, ROUTE)
    root = json.loads(p.read_text())
    assert root["type"] == "FeatureCollection"
    kinds = [f["properties"]["kind"] for f in root["features"]]
    m = build_mission(ROUTE, sc)
    assert kinds.count("route") == 1 and kinds.count("mission_item") == len(m) and kinds.count("threat") == 3
    route = next(f for f in root["features"] if f["properties"]["kind"] == "route")
    assert route["geometry"]["type"] == "LineString" and len(route["geometry"]["coordinates"]) == len(ROUTE)
    lat, lon = geo.enu_km_to_geodetic(ROUTE[:, 0], ROUTE[:, 1], sc.origin)
    for (x, y), la, lo in zip(route["geometry"]["coordinates"], lat, lon):
        assert geo_distance_m(y, x, la, lo) < 0.01  # [lon, lat] order
    points = [f for f in root["features"] if f["properties"]["kind"] == "mission_item"]
    for f, it in zip(points, m):
        assert f["properties"]["seq"] == it.seq and f["properties"]["altitude_m"] == it.z
        assert f["properties"]["command_name"] == mav.enums["MAV_CMD"][it.command].name.removeprefix("MAV_CMD_")
        assert (f["geometry"] is None) == (not it.is_global)
    threats = [f for f in root["features"] if f["properties"]["kind"] == "threat"]
    for f, t in zip(threats, sc.threats):
        props = f["properties"]
        assert props["sigma_km"] == t.sigma_km and props["pk_max"] == t.pk_max and props["id"] == t.id
        ring = np.array(f["geometry"]["coordinates"][0])
        assert f["geometry"]["type"] == "Polygon" and np.array_equal(ring[0], ring[-1])
        e, n = geo.geodetic_to_enu_km(ring[:, 1], ring[:, 0], sc.origin)
        d_km = np.hypot(e - t.x_km, n - t.y_km)
        r_km = float(exclusion_radius_km(t.sigma_km, t.pk_max))
        assert np.allclose(d_km, r_km, rtol=3e-6)  # the planner's circle, in the scenario's frame
        assert np.sum(np.diff(e) * (n[:-1] + n[1:])) < 0  # counter-clockwise (RFC 7946 right-hand rule)
    # without the scenario's origin (a fence read from a .plan) the circle is drawn around its centre
    mf = read_mission_file(export_route(tmp_path / "m.plan", sc, ROUTE))
    write_mission_file(tmp_path / "from-plan.geojson", mf)
    c = mf.circles[1]
    f = [
        f
        for f in json.loads((tmp_path / "from-plan.geojson").read_text())["features"]
        if f["properties"]["kind"] == "threat"
    ][1]
    ring = np.array(f["geometry"]["coordinates"][0])
    e, n = geo.geodetic_to_enu_km(ring[:, 1], ring[:, 0], (c.lat_deg, c.lon_deg, 0.0))
    assert np.allclose(np.hypot(e, n) * 1000.0, c.radius_m, rtol=3e-6)


def test_foreign_geojson_is_refused(tmp_path):
    p = tmp_path / "other.geojson"
    p.write_text(
        json.dumps(
            {
                "type": "FeatureCollection",
                "features": [
                    {
                        "type": "Feature",
                        "geometry": {"type": "Point", "coordinates": [127.0, 36.0]},
                        "properties": {"name": "x"},
                    }
                ],
            }
        )
    )
    with pytest.raises(MissionFileError, match="no mission items"):
        read_mission(p)
    p.write_text('{"type": "Feature"}')
    with pytest.raises(MissionFileError, match="FeatureCollection"):
        read_mission(p)


# ------------------------------------------------------------------------------ dispatch and CLI


def test_unknown_suffix_is_an_input_error(tmp_path, sc):
    with pytest.raises(InputError, match=r"'\.kml'"):
        export_route(tmp_path / "m.kml", sc, ROUTE)
    with pytest.raises(InputError, match="unknown mission file suffix"):
        read_mission(tmp_path / "m.txt")
    assert not list(tmp_path.iterdir())


def test_write_mission_file_needs_home(tmp_path):
    empty = MissionFile(Mission(()))
    with pytest.raises(MissionFileError, match="home"):
        write_mission_file(tmp_path / "e.plan", empty)
    assert not (tmp_path / "e.plan").exists()


def test_cli_show(tmp_path, sc, capsys):
    p = export_route(tmp_path / "m.plan", sc, ROUTE)
    assert main(["show", str(p)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[1].split() == ["seq", "command", "frame", "lat_deg", "lon_deg", "alt_m"]
    rows = [line.split() for line in out[2 : 2 + len(build_mission(ROUTE, sc))]]
    assert rows[0][:3] == ["0", "NAV_WAYPOINT", "GLOBAL"]
    assert rows[1][:3] == ["1", "NAV_TAKEOFF", "GLOBAL_RELATIVE_ALT_INT"]
    assert rows[2][:5] == ["2", "DO_CHANGE_SPEED", "MISSION", "-", "-"]
    assert rows[-1][1] == "NAV_LOITER_UNLIM" and rows[-1][-1] == "1000.00"
    lat, lon = geo.enu_km_to_geodetic(ROUTE[1, 0], ROUTE[1, 1], sc.origin)
    assert rows[3][3:5] == [f"{lat:.7f}", f"{lon:.7f}"]
    assert "3 circles" in out[-1]


def test_cli_bad_file_exit_2(tmp_path, capsys):
    p = tmp_path / "bad.waypoints"
    p.write_text("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\n")
    assert main(["show", str(p)]) == 2
    err = capsys.readouterr().err
    assert "line 2" in err and "Traceback" not in err
    assert main(["convert", str(p), str(tmp_path / "out.plan")]) == 2
    assert not (tmp_path / "out.plan").exists()
    assert main(["convert", str(tmp_path / "missing.plan"), str(tmp_path / "o.geojson")]) == 2
    assert "cannot read" in capsys.readouterr().err
    assert main(["convert", str(p), str(tmp_path / "o.kml")]) == 2
    assert "'.kml'" in capsys.readouterr().err


def test_cli_subprocess_exit_codes(tmp_path, sc):
    bad = tmp_path / "bad.plan"
    bad.write_text(plan_text(mission__items__0__params=[0, 0, 0]))
    r = subprocess.run([sys.executable, "-m", "mavplan", "show", str(bad)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert "mission.items[0].params" in r.stderr and "Traceback" not in r.stderr
    good = export_route(tmp_path / "m.waypoints", sc, ROUTE)
    r = subprocess.run(
        [sys.executable, "-m", "mavplan", "convert", str(good), str(tmp_path / "m.plan")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 0, r.stderr
    assert read_mission(tmp_path / "m.plan") == read_mission(good)


def test_exported_files_get_ordinary_permissions(tmp_path, sc):
    import os
    import stat

    mask = os.umask(0o022)
    os.umask(mask)
    for suffix in SUFFIXES:
        p = export_route(tmp_path / f"perm{suffix}", sc, ROUTE)
        assert stat.S_IMODE(p.stat().st_mode) == 0o666 & ~mask  # not mkstemp's 0600
    os.chmod(p, 0o640)
    export_route(p, sc, ROUTE)  # replacing a file keeps its mode
    assert stat.S_IMODE(p.stat().st_mode) == 0o640


@pytest.mark.parametrize(
    "toml", sorted((Path(__file__).resolve().parent.parent / "missions").glob("*.toml")), ids=lambda p: p.stem
)
def test_shipped_examples_match_their_scenario(toml):
    from mavplan.planning.scenario import load_scenario

    s = load_scenario(toml)
    files = [toml.with_suffix(x) for x in SUFFIXES]
    assert all(f.exists() for f in files), "run: python tools/make_examples.py"
    contents = [read_mission_file(f) for f in files]
    assert contents[0].mission == contents[1].mission == contents[2].mission
    route = route_from_mission(contents[0].mission, s.origin)
    assert np.hypot(*(route[0] - s.route.start_km)) * 1e5 < 1.0
    assert np.hypot(*(route[-1] - s.route.goal_km)) * 1e5 < 1.0
    assert contents[1].circles == contents[2].circles == circles_from_scenario(s)
    assert contents[0].mission == build_mission(route, s)  # the layout of the scenario's route options
