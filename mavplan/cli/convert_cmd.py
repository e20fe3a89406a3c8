"""``mavplan convert IN OUT``: convert a mission file between .waypoints, .plan and .geojson.

The formats are picked from the suffixes. What both formats can hold is kept: the mission
item for item (in the file layout, home at seq 0), and between .plan and .geojson the fence
circles (threats) too. A .waypoints file says nothing of the autopilot, so a .plan made from
one is marked ArduPilot unless ``--flavour`` says otherwise. Exit 2 on a bad or unknown file.
"""

from __future__ import annotations

import argparse
from dataclasses import replace

from ..mission.flavour import LAYOUT_NAMES
from ..missionfiles import read_mission_file, suffix_of, write_mission_file


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "convert",
        help="convert a mission file (.waypoints, .plan, .geojson) to another format",
        description="Convert a mission file between QGC WPL 110 .waypoints, QGroundControl .plan and "
        "GeoJSON; the formats are picked from the suffixes.",
    )
    p.add_argument("input", metavar="IN", help="mission file to read (.waypoints, .plan, .geojson)")
    p.add_argument("output", metavar="OUT", help="mission file to write (.waypoints, .plan, .geojson)")
    p.add_argument(
        "--flavour",
        choices=LAYOUT_NAMES,
        default=None,
        help="autopilot recorded in the output (.plan firmwareType); default: the input's, else ardupilot",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    suffix_of(args.output, "OUT")  # refuse an unknown output format before reading anything
    suffix_of(args.input, "IN")
    mf = read_mission_file(args.input)
    if args.flavour is not None:
        mf = replace(mf, flavour=args.flavour)
    path = write_mission_file(args.output, mf)
    print(f"{args.input} -> {path}: {len(mf.mission)} mission items, {len(mf.circles)} fence circles")
    return 0
