"""What a scenario may ask for: the tangent plane's reach (measured against pyproj's geodesics),
a cruise altitude above 0, start and goal apart, threat ids a THREAT message can carry and no
two alike, and input that nests too deeply or holds integers too long to read. Every refusal
names the field, exits 2 and writes nothing."""

from __future__ import annotations

import json
import math

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

import numpy as np
import pytest
from pyproj import Geod

from mavplan.cli import main
from mavplan.errors import ScenarioError
from mavplan.geo import enu_km_to_geodetic
from mavplan.planning.scenario import load_scenario
from mavplan.planning.scenario_fields import MAX_PLANE_RADIUS_KM

GEOD = Geod(ellps="WGS84")

BASE = """
[origin]
lat_deg = 46.0
lon_deg = 7.0
[area]
x_km = [0.0, 30.0]
y_km = [0.0, 30.0]
[route]
start_km = [3.0, 15.0]
goal_km = [27.0, 15.0]
altitude_m = 500.0
[[threats]]
x_km = 10.0
y_km = 3.0
sigma_km = 1.5
id = 1
"""


def write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def _errors(origin_lat, d_km):
    """The largest relative errors, over bearings every 15 degrees, at planar distance d_km from
    an origin at origin_lat: of the planar distance from the origin against the geodesic, and of
    a 1 km planar step there (radial and across) against its geodesic."""
    far = local = 0.0
    for b in np.radians(np.arange(0.0, 360.0, 15.0)):
        e, n = d_km * math.cos(b), d_km * math.sin(b)
        lat, lon = enu_km_to_geodetic(e, n, (origin_lat, 7.0, 0.0))
        s = GEOD.inv(7.0, origin_lat, lon, lat)[2]
        far = max(far, abs(d_km * 1000.0 - s) / s)
        for de, dn in ((math.cos(b), math.sin(b)), (-math.sin(b), math.cos(b))):
            lat2, lon2 = enu_km_to_geodetic(e + de, n + dn, (origin_lat, 7.0, 0.0))
            s2 = GEOD.inv(lon, lat, lon2, lat2)[2]
            local = max(local, abs(1000.0 - s2) / s2)
    return far, local


@pytest.mark.parametrize("origin_lat", [0.0, 36.0, 46.0, 60.0, 80.0, -45.0])
def test_within_the_limit_planar_distances_are_within_1_percent_of_the_geodesic(origin_lat):
    far, local = _errors(origin_lat, MAX_PLANE_RADIUS_KM)
    assert far < 0.01, far  # 0.83% at 1000 km
    assert local < 0.025, local  # 2.49%: the plane's scale at its edge
    far_400, _ = _errors(origin_lat, 400.0)
    assert far_400 < 0.0015  # the shipped 400 km scenario: 0.13% (its corner at 566 km: 0.27%)


def test_beyond_the_limit_the_error_grows_past_what_the_docs_promise():
    assert _errors(46.0, 1.5 * MAX_PLANE_RADIUS_KM)[0] > 0.015
    assert _errors(46.0, 10_000.0)[0] > 0.3


@pytest.mark.timeout(20)
def test_an_area_too_large_for_the_plane_is_refused_naming_area_and_the_limit(tmp_path, capsys):
    big = BASE.replace("x_km = [0.0, 30.0]", "x_km = [0.0, 10000.0]").replace(
        "y_km = [0.0, 30.0]", "y_km = [0.0, 10000.0]"
    )
    p = write(tmp_path, big)
    with pytest.raises(ScenarioError) as e:
        load_scenario(p)
    assert e.value.field == "area"
    out = tmp_path / "m.waypoints"
    assert main(["plan", str(p), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "area:" in err and "14142 km from the origin" in err and "within 1000 km" in err
    assert not out.exists()
    # the corner decides, wherever the area lies: 800 x 800 km about the origin passes, offset it does not
    load_scenario(write(tmp_path, BASE.replace("x_km = [0.0, 30.0]", "x_km = [-700.0, 700.0]")))
    with pytest.raises(ScenarioError, match="area"):
        load_scenario(write(tmp_path, BASE.replace("x_km = [0.0, 30.0]", "x_km = [0.0, 1000.0]")))


def test_the_shipped_scenarios_are_within_the_plane():
    from pathlib import Path

    for p in sorted((Path(__file__).resolve().parent.parent / "missions").glob("*.toml")):
        load_scenario(p)


@pytest.mark.parametrize(
    "old, new, field, words",
    [
        ("x_km = 10.0", "x_km = 1500.0", "threats[0]", "1500 km from the origin"),
        ("altitude_m = 500.0", "altitude_m = -800", "route.altitude_m", "must be > 0"),
        ("altitude_m = 500.0", "altitude_m = 0", "route.altitude_m", "must be > 0"),
        ("goal_km = [27.0, 15.0]", "goal_km = [3.0, 15.0]", "route.goal_km", "from route.start_km"),
        ("id = 1", "id = 4294967296", "threats[0].id", "uint32"),
        ("id = 1", "id = -1", "threats[0].id", "0 .. 4294967295"),
        (
            "id = 1",
            "id = 1\n[[threats]]\nx_km = 1.0\ny_km = 1.0\nsigma_km = 1.0\nid = 1",
            "threats[1].id",
            "threats[0]",
        ),
        ("sigma_km = 1.5", "sigma_km = 1e30", "threats[0].sigma_km", "<= 10000"),
        ("lon_deg = 7.0", "lon_deg = 7.0\nalt_m = 1e39", "origin.alt_m", "<= 100000"),
        ("altitude_m = 500.0", "altitude_m = " + "9" * 400, "route.altitude_m", "finite"),
    ],
)
@pytest.mark.timeout(20)
def test_bad_values_are_refused_naming_the_field(tmp_path, capsys, old, new, field, words):
    assert old in BASE
    p = write(tmp_path, BASE.replace(old, new))
    with pytest.raises(ScenarioError) as e:
        load_scenario(p)
    assert e.value.field == field
    for argv in (["plan", str(p)], ["upload", str(p), "--connect", "udpout:127.0.0.1:9"], ["fly", str(p)]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert f"{field}:" in err and words in err and "Traceback" not in err
        assert "route_km" not in err


def _deep(tmp_path, suffix, depth=100_000):
    p = tmp_path / f"deep{suffix}"
    p.write_text(("a = " if suffix == ".toml" else "") + "[" * depth)
    return p


@pytest.mark.parametrize("suffix", [".toml", ".json"])
@pytest.mark.timeout(30)
def test_nesting_too_deep_in_a_scenario_is_malformed_input(tmp_path, capsys, suffix):
    for depth in (100_000, 900):
        p = _deep(tmp_path, suffix, depth)
        words = "nesting too deep" if depth > 1000 else "malformed"
        if suffix == ".json" and depth == 900:  # parses: a value too deep to be anything, shown cut
            d = tomllib.loads(BASE)
            d["route"]["start_km"] = json.loads("[" * depth + "]" * depth)
            p.write_text(json.dumps(d))
            words = "route.start_km: must be a pair of numbers"
        for argv in (["plan", str(p)], ["upload", str(p)], ["fly", str(p)]):
            assert main(argv) == 2, argv
            err = capsys.readouterr().err
            assert "Traceback" not in err and "RecursionError" not in err
            assert words in err and len(err) < 500, err


@pytest.mark.parametrize("suffix", [".plan", ".geojson"])
@pytest.mark.timeout(30)
def test_nesting_too_deep_in_a_mission_file_is_malformed_input(tmp_path, capsys, suffix):
    p = _deep(tmp_path, suffix)
    for argv in (["show", str(p)], ["convert", str(p), str(tmp_path / "o.waypoints")], ["upload", str(p)]):
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert "malformed JSON (nesting too deep)" in err and "Traceback" not in err
    assert not (tmp_path / "o.waypoints").exists()


@pytest.mark.timeout(20)
def test_integers_too_long_to_read_are_malformed_input(tmp_path, capsys):
    p = write(tmp_path, '{"origin": {"lat_deg": ' + "9" * 5000 + "}}", "s.json")
    assert main(["plan", str(p)]) == 2
    plan = write(tmp_path, '{"fileType": "Plan", "version": ' + "9" * 5000 + "}", "m.plan")
    assert main(["show", str(plan)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "unexpected" not in err and "version: must be an integer" in err
