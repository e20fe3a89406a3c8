"""``mavplan show FILE``: print a mission file as a table (seq, command, frame, lat, lon, alt).

Commands and frames are shown by their MAVLink names (``NAV_WAYPOINT``,
``GLOBAL_RELATIVE_ALT_INT``); latitude and longitude in degrees (7 decimals, the degE7
resolution) for items in a global frame, ``-`` otherwise; alt is the item's z in m, in its
frame. A summary of the fence (exclusion circles) follows when the file has one.
"""

from __future__ import annotations

import argparse

from ..mission.items import Mission, command_name, frame_name
from ..missionfiles import read_mission_file


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "show",
        help="print a mission file as a table",
        description="Print the items of a mission file (.waypoints, .plan, .geojson).",
    )
    p.add_argument("file", metavar="FILE", help="mission file (.waypoints, .plan, .geojson)")
    p.set_defaults(func=run)


def format_table(mission: Mission) -> str:
    """The mission as a fixed-width text table, one item a line."""
    rows = [("seq", "command", "frame", "lat_deg", "lon_deg", "alt_m")]
    for it in mission.items:
        if it.is_global:
            lat, lon = f"{it.x / 1e7:.7f}", f"{it.y / 1e7:.7f}"
        else:
            lat = lon = "-"
        rows.append((str(it.seq), command_name(it.command), frame_name(it.frame), lat, lon, f"{it.z:.2f}"))
    widths = [max(len(r[i]) for r in rows) for i in range(6)]
    align = ("r", "l", "l", "r", "r", "r")
    out = []
    for r in rows:
        out.append("  ".join(c.rjust(w) if a == "r" else c.ljust(w) for c, w, a in zip(r, widths, align)).rstrip())
    return "\n".join(out)


def run(args: argparse.Namespace) -> int:
    mf = read_mission_file(args.file)
    flavour = f", {mf.flavour}" if mf.flavour else ""
    print(f"{args.file}: {len(mf.mission)} mission items{flavour}")
    print(format_table(mf.mission))
    if mf.circles or mf.polygons:
        excl = sum(1 for c in mf.circles if not c.inclusion)
        print(f"fence: {len(mf.circles)} circles ({excl} exclusion), {len(mf.polygons)} polygons")
    if mf.rally:
        print(f"rally points: {len(mf.rally)}")
    return 0
