"""Existing missions: threats from a file (--threats-from), `mavplan score`, `mavplan improve` (issue 13).

Real files in tmp_path, through the CLI where the user meets it."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mav
from test_missionfiles import mavsdk_import, qgc_accepts

from mavplan import geo
from mavplan.cli import main
from mavplan.mission.items import Mission, MissionItem
from mavplan.missionfiles import MissionFile, export_route, read_mission_file, write_mission_file
from mavplan.missionfiles.model import FenceCircle, FencePolygon
from mavplan.planning.pipeline import plan
from mavplan.planning.scenario import load_scenario
from mavplan.planning.survivability import ThreatField, path_cost
from mavplan.planning.threat_model import kill_probability, sigma_from_exclusion_radius_km
from mavplan.threats.fromfile import load_threat_set, polygon_cover_km
from mavplan.threats.intake import ThreatValidator

MISSIONS = Path(__file__).resolve().parent.parent / "missions"
HOME = (36.0, 127.0, 50.0)


def run_json(capsys, argv):
    capsys.readouterr()
    code = main(argv)
    out = capsys.readouterr().out
    assert code == 0, out
    return json.loads(out)


def wp(lat, lon, alt=100.0, cmd=mav.MAV_CMD_NAV_WAYPOINT, frame=mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, **kw):
    return MissionItem(0, frame, cmd, x=round(lat * 1e7), y=round(lon * 1e7), z=alt, **kw)


def home():
    return MissionItem(0, mav.MAV_FRAME_GLOBAL, mav.MAV_CMD_NAV_WAYPOINT, current=1, x=360000000, y=1270000000, z=50.0)


def write_plan(path, items, circles=(), polygons=()):
    mf = MissionFile(mission=Mission.renumbered([home(), *items]), circles=tuple(circles), polygons=tuple(polygons))
    write_mission_file(path, mf)
    return path


# ------------------------------------------------------------------ threats from a fence


def test_a_drawn_circle_is_the_replanners_fence_threat_and_the_level_is_settable(tmp_path):
    p = write_plan(tmp_path / "f.plan", [wp(36.1, 127.1)], circles=[FenceCircle(36.05, 127.05, 2500.0)])
    for level in (0.05, 0.2):
        ts = load_threat_set(p, level)
        (t,) = ts.threats
        # the replanner's mapping of the same circle sent as a FENCE upload
        v = ThreatValidator.for_scenario(_scenario_at(ts.origin), fence_level=level)
        fence = MissionFile(mission=Mission(), circles=(FenceCircle(36.05, 127.05, 2500.0),)).fence_mission()
        (ft,), rejected = v.fence_items(fence.items)
        assert not rejected
        assert t.sigma_km == pytest.approx(ft.threat.sigma_km, rel=1e-12) and t.pk_max == ft.threat.pk_max == 1.0
        assert (t.x_km, t.y_km) == pytest.approx((ft.threat.x_km, ft.threat.y_km), abs=1e-5)
        assert t.sigma_km == pytest.approx(float(sigma_from_exclusion_radius_km(2.5, 1.0, level)))
        assert kill_probability(2.5, t.sigma_km, t.pk_max) == pytest.approx(level)


def _scenario_at(origin):
    from mavplan.planning.scenario import Area, Route, Scenario

    return Scenario("s", origin, Area((-50.0, 50.0), (-50.0, 50.0)), Route((0.0, 0.0), (1.0, 1.0), 100.0))


def test_an_exclusion_polygon_is_covered_at_the_fence_level():
    rng = np.random.default_rng(3)
    for ring in (np.array([[0, 0], [4, 0], [4, 4], [0, 4.0]]), np.array([[0, 0], [12, 1], [11, 3], [1, 2.0]])):
        cover = polygon_cover_km(ring)
        assert 1 <= len(cover) <= 64
        if len(ring) == 4 and np.ptp(ring[:, 0]) == np.ptp(ring[:, 1]):
            assert len(cover) == 1 and cover[0][2] == pytest.approx(math.hypot(2, 2))  # the circumcircle
        # every point inside the polygon lies in some circle: Pk >= the level there
        lo, hi = ring.min(0), ring.max(0)
        pts = lo + rng.random((4000, 2)) * (hi - lo)
        from mavplan.threats.fromfile import _inside

        inside = [q for q in pts if _inside(q, ring)]
        assert inside
        for q in inside:
            assert any(math.hypot(q[0] - x, q[1] - y) <= r + 1e-12 for x, y, r in cover)


def test_polygon_in_a_plan_becomes_threats(tmp_path):
    poly = FencePolygon(((36.05, 127.05), (36.05, 127.07), (36.07, 127.07), (36.07, 127.05)), inclusion=False)
    keep = FencePolygon(((35.0, 126.0), (35.1, 126.0), (35.1, 126.1)), inclusion=True)
    ts = load_threat_set(write_plan(tmp_path / "p.plan", [wp(36.1, 127.1)], polygons=[poly, keep]))
    assert len(ts.threats) >= 1 and all(t.pk_max == 1.0 for t in ts.threats)
    assert any("inclusion" in n for n in ts.notes)


@pytest.mark.parametrize(
    "kind, text",
    [
        ("no zones", "holds no exclusion zones"),
        ("inclusion only", "holds no exclusion zones"),
        ("two vertices", "does not close"),
        ("short run", "does not close"),
        ("open ring", "does not close"),
    ],
)
def test_bad_fences_exit_2_naming_the_zone(tmp_path, capsys, kind, text):
    mission = write_plan(tmp_path / "m.plan", [wp(36.1, 127.1)])
    if kind == "no zones":
        fence = mission
    elif kind == "inclusion only":
        fence = write_plan(tmp_path / "f.plan", [wp(36.1, 127.1)], circles=[FenceCircle(36.0, 127.0, 900.0, True)])
    elif kind == "two vertices":
        fence = write_plan(
            tmp_path / "f.plan", [], polygons=[FencePolygon(((36.0, 127.0), (36.1, 127.0)), inclusion=False)]
        )
    elif kind == "short run":  # MAVProxy-style fence file: 4 vertices announced, 3 given
        fence = tmp_path / "fence.waypoints"
        v = mav.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION
        lines = ["QGC WPL 110", "0\t1\t0\t16\t0\t0\t0\t0\t36.0\t127.0\t0\t1"]
        for i, (la, lo) in enumerate([(36.0, 127.0), (36.1, 127.0), (36.1, 127.1)], start=1):
            lines.append(f"{i}\t0\t0\t{v}\t4\t0\t0\t0\t{la}\t{lo}\t0\t1")
        fence.write_text("\n".join(lines) + "\n")
    else:
        fence = tmp_path / "f.geojson"
        export_route(fence, load_scenario(MISSIONS / "sitl-2km.toml"), [[0.2, 0.2], [1.8, 1.8]])
        root = json.loads(fence.read_text())
        ring = [[149.0, -35.0], [149.01, -35.0], [149.01, -35.01]]  # not closed
        root["features"].append(
            {"type": "Feature", "geometry": {"type": "Polygon", "coordinates": [ring]},
             "properties": {"kind": "fence_polygon", "inclusion": False}}
        )  # fmt: skip
        fence.write_text(json.dumps(root))
    capsys.readouterr()
    assert main(["score", str(mission), "--threats-from", str(fence)]) == 2
    err = capsys.readouterr().err
    assert text in err and str(fence.name) in err


def test_fence_items_of_a_waypoints_file_are_threats(tmp_path):
    fence = tmp_path / "fence.waypoints"
    c, v = mav.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, mav.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION
    lines = [
        "QGC WPL 110",
        "0\t1\t0\t16\t0\t0\t0\t0\t36.0\t127.0\t0\t1",
        f"1\t0\t0\t{c}\t1500\t0\t0\t0\t36.05\t127.05\t0\t1",
    ]
    for i, (la, lo) in enumerate([(36.0, 127.1), (36.02, 127.1), (36.02, 127.12)], start=2):
        lines.append(f"{i}\t0\t0\t{v}\t3\t0\t0\t0\t{la}\t{lo}\t0\t1")
    fence.write_text("\n".join(lines) + "\n")
    ts = load_threat_set(fence)
    assert len(ts.threats) >= 2
    assert ts.threats[0].sigma_km == pytest.approx(float(sigma_from_exclusion_radius_km(1.5, 1.0, 0.05)))


# ------------------------------------------------------------------ score


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    """paper-400km planned, exported as a .plan (the format MAVSDK's importer is checked on)."""
    sc = load_scenario(MISSIONS / "paper-400km.toml")
    res = plan(sc)
    p = export_route(tmp_path_factory.mktemp("s") / "paper-400km.plan", sc, res.optimized.waypoints_km)
    return sc, res, p


def test_score_agrees_with_the_planner_to_1e9_on_a_mavsdk_checked_plan(planned, capsys):
    sc, res, path = planned
    root = json.loads(path.read_text())
    qgc_accepts(root)
    items, _fence = mavsdk_import(root)  # what MAVSDK's importer builds, home first
    # the route as MAVSDK has it: home, then the NAV items with a position (the takeoff at home adds no leg)
    pos = [(x, y) for frame, cmd, _ac, *_p, x, y, _z in items if frame != mav.MAV_FRAME_MISSION and cmd < 95]
    pts = [pos[0]] + [q for a, q in zip(pos, pos[1:]) if q != a]
    lat, lon = np.array(pts, dtype=float).T / 1e7
    e, n = geo.geodetic_to_enu_km(lat, lon, sc.origin)
    j_planner = path_cost(np.column_stack([e, n]), ThreatField.from_scenario(sc))
    out = run_json(capsys, ["score", str(path), "--threats-from", str(MISSIONS / "paper-400km.toml"), "--json"])
    assert abs(-out["ln_survivability"] - j_planner) <= 1e-9
    assert math.isclose(out["survivability"], math.exp(-j_planner), rel_tol=1e-9)
    assert math.isclose(out["survivability"], res.optimized.survivability, rel_tol=1e-6)  # degE7 rounding only
    assert len(out["legs"]) == len(pts) - 1
    assert math.isclose(sum(leg["length_km"] for leg in out["legs"]), out["length_km"])
    assert math.isclose(out["legs"][-1]["cumulative_survivability"], out["survivability"], rel_tol=1e-12)
    assert {s["command"] for s in out["skipped"]} == {"DO_CHANGE_SPEED", "NAV_RETURN_TO_LAUNCH"}
    for leg in out["legs"]:
        assert {"from_seq", "to_seq", "length_km", "survivability", "threat", "closest_approach_km"} <= set(leg)


def test_score_against_the_plans_own_fence_is_the_scenarios(planned, capsys):
    sc, res, path = planned
    out = run_json(capsys, ["score", str(path), "--threats-from", str(path), "--json"])
    assert out["threats"] == len(sc.threats)
    # the same threats, placed in the tangent plane at home instead of the scenario's origin
    assert math.isclose(out["survivability"], res.optimized.survivability, rel_tol=2e-2)


def test_score_table_plot_and_min_s(planned, tmp_path, capsys):
    _sc, _res, path = planned
    toml = str(MISSIONS / "paper-400km.toml")
    png = tmp_path / "score.png"
    capsys.readouterr()
    assert main(["score", str(path), "--threats-from", toml, "--plot", str(png), "--min-s", "0.01"]) == 0
    out = capsys.readouterr().out
    assert "total: S = " in out and "closest_km" in out and png.stat().st_size > 10_000
    assert main(["score", str(path), "--threats-from", toml, "--min-s", "0.99"]) == 1
    assert "below --min-s" in capsys.readouterr().err


@pytest.mark.parametrize(
    "items, field",
    [
        ([MissionItem(0, mav.MAV_FRAME_MISSION, mav.MAV_CMD_DO_CHANGE_SPEED, param2=10.0)], "mission.items"),
        ([wp(36.1, 127.1), MissionItem(0, mav.MAV_FRAME_MISSION, mav.MAV_CMD_DO_JUMP, param1=1, param2=3)], "DO_JUMP"),
        ([wp(36.1, 127.1), wp(0.001, 0.002, frame=mav.MAV_FRAME_LOCAL_NED)], "mission item 2.frame"),
    ],
)
def test_bad_missions_exit_2_naming_the_item(tmp_path, capsys, items, field):
    m = write_plan(tmp_path / "m.waypoints", items)
    capsys.readouterr()
    assert main(["score", str(m), "--threats-from", str(MISSIONS / "paper-30km.toml")]) == 2
    assert field in capsys.readouterr().err


# ------------------------------------------------------------------ improve


def _non_waypoints(mission):
    return [
        (it.command, it.frame, it.autocontinue, it.param1, it.param2, it.param3, it.param4, it.x, it.y, it.z)
        for it in mission.items
        if it.command != mav.MAV_CMD_NAV_WAYPOINT or it.seq == 0
    ]


def _with_threat_on_route(tmp_path, name):
    """The scenario of a shipped mission, with one more threat on the middle of its route."""
    sc = load_scenario(MISSIONS / f"{name}.toml")
    mf = read_mission_file(MISSIONS / f"{name}.plan")
    pts = np.array([(it.lat_deg, it.lon_deg) for it in mf.mission.items if it.command == 16 and it.is_global])
    e, n = geo.geodetic_to_enu_km(pts[:, 0], pts[:, 1], sc.origin)
    k = len(e) // 2
    side = np.ptp(sc.area.x_km)
    d = sc.to_dict()
    d["threats"].append(
        {"x_km": (e[k] + e[k - 1]) / 2, "y_km": (n[k] + n[k - 1]) / 2, "sigma_km": side / 30, "pk_max": 0.9}
    )
    p = tmp_path / f"{name}-more.json"
    p.write_text(json.dumps(d))
    return p


@pytest.mark.timeout(120)
@pytest.mark.parametrize("name", ["paper-30km", "paper-400km", "sitl-2km"])
@pytest.mark.parametrize("suffix", [".plan", ".waypoints"])
def test_improve_raises_s_on_the_shipped_missions_and_keeps_every_other_item(tmp_path, capsys, name, suffix):
    threats = _with_threat_on_route(tmp_path, name)
    src = MISSIONS / f"{name}{suffix}"
    out = tmp_path / f"better{suffix}"
    capsys.readouterr()
    assert main(["improve", str(src), "--threats-from", str(threats), "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "before: S = " in printed and "after: S = " in printed
    before = run_json(capsys, ["score", str(src), "--threats-from", str(threats), "--json"])
    after = run_json(capsys, ["score", str(out), "--threats-from", str(threats), "--json"])
    assert after["survivability"] > before["survivability"]
    old, new = read_mission_file(src).mission, read_mission_file(out).mission
    assert _non_waypoints(new) == _non_waypoints(old)  # item for item, params and all
    old_frames = {it.frame for it in old.items if it.command == 16 and it.seq > 0}
    assert {it.frame for it in new.items if it.command == 16 and it.seq > 0} == old_frames


def test_improve_keeps_items_in_place_interpolates_altitude_and_honours_seqs(tmp_path, capsys):
    sc = load_scenario(MISSIONS / "paper-30km.toml")
    to_deg = lambda e, n: geo.enu_km_to_geodetic(e, n, sc.origin)
    cam = MissionItem(0, mav.MAV_FRAME_MISSION, mav.MAV_CMD_DO_SET_CAM_TRIGG_DIST, param1=25.0)
    items = [
        wp(*to_deg(2.0, 2.0), alt=30.0, cmd=mav.MAV_CMD_NAV_TAKEOFF),
        wp(*to_deg(5.0, 5.0), alt=200.0, param2=40.0),
        cam,
        wp(*to_deg(15.0, 15.0), alt=400.0, param2=40.0),
        wp(*to_deg(28.0, 28.0), alt=400.0, param2=40.0),
        wp(*to_deg(28.0, 28.0), alt=0.0, cmd=mav.MAV_CMD_NAV_LAND),
    ]
    src = write_plan(tmp_path / "m.plan", items)
    out = tmp_path / "o.plan"
    threats = str(MISSIONS / "paper-30km.toml")
    assert main(["improve", str(src), "--threats-from", threats, "-o", str(out), "--to-seq", "5"]) == 0
    new = read_mission_file(out).mission
    assert _non_waypoints(new) == _non_waypoints(read_mission_file(src).mission)
    assert new[-1].command == mav.MAV_CMD_NAV_LAND and new[-2].x == new[-1].x  # after --to-seq: unchanged
    for it in new.items:
        if it.command == 16 and it.seq > 0:
            assert 30.0 <= it.z <= 400.0 and it.param2 == 40.0
    capsys.readouterr()
    assert main(["improve", str(src), "--threats-from", threats, "-o", str(out), "--from-seq", "3"]) == 2
    assert "--from-seq" in capsys.readouterr().err


# ------------------------------------------------------------------ plan --threats-from


def test_plan_from_a_fence_without_a_scenario(tmp_path, capsys):
    fence = write_plan(tmp_path / "f.plan", [wp(36.1, 127.1)], circles=[FenceCircle(36.05, 127.05, 2500.0)])
    out = tmp_path / "p.waypoints"
    argv = ["plan", "--threats-from", str(fence), "--from=36.0,127.0", "--to", "36.1,127.1", "-o", str(out), "--json"]
    r = run_json(capsys, argv)
    assert r["area"]["origin"] == {"lat_deg": 36.0, "lon_deg": 127.0}
    lo, hi = r["area"]["x_km"]
    assert lo < 0.0 and hi > 9.0  # the circle and both ends, with a margin
    assert r["optimized"]["survivability"] > 0.99  # round the drawn zone, which the straight line crosses
    straight = run_json(capsys, ["score", str(out), "--threats-from", str(fence), "--json"])
    assert math.isclose(straight["survivability"], r["optimized"]["survivability"], rel_tol=1e-6)
    capsys.readouterr()
    assert main(["plan", "--threats-from", str(fence), "--from", "36.0,127.0", "--to", "36.1,127.1"]) == 0
    assert "area: x_km [" in capsys.readouterr().out


@pytest.mark.parametrize(
    "argv, named",
    [
        (["plan", str(MISSIONS / "paper-30km.toml"), "--threats-from", str(MISSIONS / "paper-30km.toml")], "SCENARIO"),
        (
            ["plan", "--threats-from", str(MISSIONS / "paper-30km.toml"), "--from", "36.0", "--to", "36.1,127.1"],
            "--from",
        ),
        (["plan", "--threats-from", str(MISSIONS / "paper-30km.toml"), "--from", "36.0,127.0"], "--to"),
        (
            [
                "plan",
                "--threats-from",
                str(MISSIONS / "paper-30km.toml"),
                "--ends-of",
                str(MISSIONS / "paper-30km.toml"),
            ],
            "suffix",
        ),
    ],
)
def test_plan_from_threats_bad_input_exits_2(capsys, argv, named):
    with pytest.raises(SystemExit) as e:  # argparse's usage error
        main(["plan"])
    assert e.value.code == 2 and "SCENARIO" in capsys.readouterr().err
    capsys.readouterr()
    assert main(argv) == 2
    assert named in capsys.readouterr().err


def test_improve_refuses_terrain_altitudes_mixed_with_others_naming_the_item(tmp_path, capsys):
    sc = load_scenario(MISSIONS / "paper-30km.toml")
    to_deg = lambda e, n: geo.enu_km_to_geodetic(e, n, sc.origin)
    items = [
        wp(*to_deg(2.0, 2.0), alt=30.0, cmd=mav.MAV_CMD_NAV_TAKEOFF),
        wp(*to_deg(15.0, 15.0), alt=120.0, frame=mav.MAV_FRAME_GLOBAL_TERRAIN_ALT),
        wp(*to_deg(28.0, 28.0), alt=400.0),
    ]
    src = write_plan(tmp_path / "m.plan", items)
    capsys.readouterr()
    rc = main(
        ["improve", str(src), "--threats-from", str(MISSIONS / "paper-30km.toml"), "-o", str(tmp_path / "o.plan")]
    )
    assert rc == 2
    err = capsys.readouterr().err
    assert "mission item 2.frame" in err and "GLOBAL_TERRAIN_ALT" in err
    assert not (tmp_path / "o.plan").exists()
