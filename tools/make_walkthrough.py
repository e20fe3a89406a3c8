"""Regenerate the walk-through of ``docs/existing-missions.md``: a mission with a geofence as
QGroundControl saves it, its score, the improved mission and its score, with their figures.

Writes ``docs/walkthrough/field.plan`` (the input: a survey-style line with a takeoff, a speed
change, a camera trigger on and off and RTL; a fence of three exclusion circles, one exclusion
polygon and an inclusion polygon, drawn without any mavplan key, ``groundStation``
"QGroundControl"), then runs the commands of the page in-process::

    mavplan score docs/walkthrough/field.plan --threats-from docs/walkthrough/field.plan \
        --plot docs/walkthrough/score-before.png
    mavplan improve docs/walkthrough/field.plan --threats-from docs/walkthrough/field.plan \
        --length-weight 0.001 -o docs/walkthrough/improved.plan --plot docs/walkthrough/improved.png
    mavplan score docs/walkthrough/improved.plan --threats-from docs/walkthrough/field.plan --json

and prints their output. Deterministic: rerunning it gives the same files.

Usage (from the repository root): ``python tools/make_walkthrough.py``
"""

from __future__ import annotations

import contextlib
import io
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from pymavlink.dialects.v20 import common as mav  # noqa: E402

from mavplan.cli import main as mavplan  # noqa: E402
from mavplan.geo import enu_km_to_geodetic  # noqa: E402
from mavplan.mission.items import Mission, MissionItem  # noqa: E402
from mavplan.missionfiles import MissionFile, write_mission_file  # noqa: E402
from mavplan.missionfiles.model import FenceCircle, FencePolygon  # noqa: E402

OUT = ROOT / "docs" / "walkthrough"
HOME = (-35.3632621, 149.1652374, 584.0)  # ArduPilot SITL's default home (CMAC)


def deg(e_km, n_km):
    lat, lon = enu_km_to_geodetic(e_km, n_km, HOME)
    return float(lat), float(lon)


def item(cmd, frame=mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, at=None, z=0.0, **params):
    x = y = 0
    if at is not None:
        lat, lon = deg(*at)
        x, y = round(lat * 1e7), round(lon * 1e7)
    return MissionItem(0, frame, cmd, x=x, y=y, z=z, **params)


def field_plan() -> MissionFile:
    home = MissionItem(0, mav.MAV_FRAME_GLOBAL, mav.MAV_CMD_NAV_WAYPOINT, current=1, z=HOME[2],
                       x=round(HOME[0] * 1e7), y=round(HOME[1] * 1e7))  # fmt: skip
    items = [
        home,
        item(mav.MAV_CMD_NAV_TAKEOFF, at=(0.0, 0.0), z=40.0),
        item(mav.MAV_CMD_DO_CHANGE_SPEED, frame=mav.MAV_FRAME_MISSION, param1=1.0, param2=15.0, param3=-1.0),
        item(mav.MAV_CMD_NAV_WAYPOINT, at=(0.5, 0.2), z=80.0, param2=20.0),
        item(mav.MAV_CMD_DO_SET_CAM_TRIGG_DIST, frame=mav.MAV_FRAME_MISSION, param1=50.0, param3=1.0),
        item(mav.MAV_CMD_NAV_WAYPOINT, at=(2.5, 0.6), z=80.0, param2=20.0),
        item(mav.MAV_CMD_NAV_WAYPOINT, at=(4.5, 1.0), z=100.0, param2=20.0),
        item(mav.MAV_CMD_NAV_WAYPOINT, at=(6.5, 1.4), z=100.0, param2=20.0),
        item(mav.MAV_CMD_DO_SET_CAM_TRIGG_DIST, frame=mav.MAV_FRAME_MISSION, param1=0.0),
        item(mav.MAV_CMD_NAV_LOITER_TIME, at=(7.0, 1.5), z=100.0, param1=30.0),
        item(mav.MAV_CMD_NAV_RETURN_TO_LAUNCH, frame=mav.MAV_FRAME_MISSION),
    ]
    zones = (((1.6, 0.5), 450.0), ((3.6, 0.7), 400.0), ((5.4, 1.4), 350.0))
    circles = tuple(FenceCircle(*deg(*c), r) for c, r in zones)
    polygons = (
        FencePolygon(tuple(deg(*v) for v in ((2.3, 1.0), (3.0, 1.0), (3.0, 1.6), (2.3, 1.6))), inclusion=False),
        FencePolygon(tuple(deg(*v) for v in ((-1.0, -2.0), (9.0, -2.0), (9.0, 4.0), (-1.0, 4.0))), inclusion=True),
    )
    return MissionFile(Mission.renumbered(items), flavour="ardupilot", circles=circles, polygons=polygons,
                       cruise_speed_m_s=15.0, vehicle_type=mav.MAV_TYPE_QUADROTOR)  # fmt: skip


def run(argv) -> str:
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = mavplan(argv)
    if code != 0:
        raise SystemExit(f"mavplan {' '.join(argv)}: exit {code}")
    return buf.getvalue()


def main() -> int:
    OUT.mkdir(parents=True, exist_ok=True)
    src = OUT / "field.plan"
    write_mission_file(src, field_plan())
    root = json.loads(src.read_text())
    root["groundStation"] = "QGroundControl"  # as QGroundControl saves it
    src.write_text(json.dumps(root, indent=4) + "\n")
    rel = lambda p: str(p.relative_to(ROOT))
    f = rel(src)
    for argv in (
        ["score", f, "--threats-from", f, "--plot", rel(OUT / "score-before.png")],
        [
            "improve",
            f,
            "--threats-from",
            f,
            "--length-weight",
            "0.001",
            "-o",
            rel(OUT / "improved.plan"),
            "--plot",
            rel(OUT / "improved.png"),
        ],  # fmt: skip
        ["score", rel(OUT / "improved.plan"), "--threats-from", f],
    ):
        print("$ mavplan " + " ".join(argv))
        print(run(argv))
    return 0


if __name__ == "__main__":
    sys.exit(main())
