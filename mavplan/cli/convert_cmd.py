"""``mavplan convert IN OUT``: convert a mission file between .waypoints, .plan and .geojson.

The formats are picked from the suffixes. What both formats can hold is kept: the mission
item for item (in the file layout, home at seq 0), and between .plan and .geojson the fence
(circles, the threats, and polygons) too. A .waypoints file holds the mission only and a
.geojson no rally points: a conversion that would lose a fence or rally points is refused
(exit 2, saying what the output cannot hold) unless ``--drop-fence`` / ``--drop-rally`` says to
leave them out. A .waypoints file says nothing of the autopilot, so a .plan made from one is
marked ArduPilot unless ``--flavour`` says otherwise. OUT is checked (suffix, folder) before IN
is read. Exit 2 on a bad or unknown file.
"""

from __future__ import annotations

import argparse
from dataclasses import replace

from ..errors import InputError
from ..mission.flavour import LAYOUT_NAMES
from ..missionfiles import SUFFIXES, read_mission_file, suffix_of, write_mission_file
from .outputs import check_output

#: What each format holds besides the mission.
HOLDS = {".waypoints": (), ".plan": ("fence", "rally"), ".geojson": ("fence",)}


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
    p.add_argument(
        "--drop-fence",
        action="store_true",
        help="write OUT without IN's fence when OUT's format cannot hold one (.waypoints); refused otherwise",
    )
    p.add_argument(
        "--drop-rally",
        action="store_true",
        help="write OUT without IN's rally points when OUT's format cannot hold them (.waypoints, .geojson); "
        "refused otherwise",
    )
    p.set_defaults(func=run)


def _fence_text(mf) -> str:
    parts = [f"{len(mf.circles)} fence circles"]
    if mf.polygons:
        parts.append(f"{len(mf.polygons)} fence polygons")
    return ", ".join(parts)


def run(args: argparse.Namespace) -> int:
    out_suffix = check_output(args.output, "OUT", SUFFIXES, "a mission file").suffix.lower()  # before reading
    suffix_of(args.input, "IN")
    mf = read_mission_file(args.input)
    if args.flavour is not None:
        mf = replace(mf, flavour=args.flavour)
    holds, kept, dropped = HOLDS[out_suffix], [], []
    if mf.circles or mf.polygons:
        if "fence" in holds:
            kept.append(_fence_text(mf))
        elif not args.drop_fence:
            raise InputError(
                "OUT",
                args.output,
                f"a {out_suffix} file cannot hold the fence of {args.input} ({_fence_text(mf)}); "
                "give --drop-fence to write the mission without it",
            )
        else:
            dropped.append(_fence_text(mf))
            mf = replace(mf, circles=(), polygons=())
    if mf.rally:
        if "rally" in holds:
            kept.append(f"{len(mf.rally)} rally points")
        elif not args.drop_rally:
            raise InputError(
                "OUT",
                args.output,
                f"a {out_suffix} file cannot hold the rally points of {args.input} ({len(mf.rally)}); "
                "give --drop-rally to write it without them",
            )
        else:
            dropped.append(f"{len(mf.rally)} rally points")
            mf = replace(mf, rally=())
    path = write_mission_file(args.output, mf)
    line = ", ".join([f"{len(mf.mission)} mission items", *kept])
    if dropped:
        line += f"; left out ({out_suffix} cannot hold them): {', '.join(dropped)}"
    print(f"{args.input} -> {path}: {line}")
    return 0
