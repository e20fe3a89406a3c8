"""``mavplan score MISSION --threats-from FILE``: how survivable a mission is, leg by leg
(``docs/existing-missions.md``). Exit 0 with the report; 1 when ``--min-s`` is given and S is below it."""

from __future__ import annotations

import json
import math
import sys

from ..errors import InputError
from .outputs import check_plot
from .threats_from import add_threats_from, load_threats, mission_origin


def register(sub) -> None:
    p = sub.add_parser(
        "score",
        help="score an existing mission's survivability against threats, leg by leg",
        description="Score a mission (.waypoints, .plan, .geojson): each leg between items with a position, "
        "its length, survivability S, the threat that dominates it and its closest approach, and the total.",
    )
    p.add_argument("mission", metavar="MISSION", help="mission file (.waypoints, .plan, .geojson)")
    add_threats_from(p)
    p.add_argument("--json", action="store_true", help="print the score as one JSON object")
    p.add_argument("--plot", metavar="FILE.png", help="draw the legs coloured by S over the kill-probability field")
    p.add_argument("--min-s", type=float, default=None, metavar="X", help="exit 1 when the total S is below X")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..missionfiles import read_mission_file
    from ..replan.score import score_mission, score_table

    if args.min_s is not None and not (math.isfinite(args.min_s) and 0.0 <= args.min_s <= 1.0):
        raise InputError("--min-s", args.min_s, "must be a survivability in [0, 1]")
    if args.plot:
        check_plot(args.plot)
    mf = read_mission_file(args.mission)
    ts = load_threats(args, mission_origin(mf.mission))
    sc = score_mission(mf.mission, ts)
    if args.plot:
        from ..replan.score_plot import plot_score

        plot_score(args.plot, sc, title=f"{args.mission}: S = {sc.survivability:.4g}")
    if args.json:
        json.dump(sc.to_dict(), sys.stdout)
        sys.stdout.write("\n")
    else:
        print(f"{args.mission} against {args.threats_from}: {'; '.join(ts.notes)}")
        print(score_table(sc))
        if args.plot:
            print(f"wrote {args.plot}")
    if args.min_s is not None and sc.survivability < args.min_s:
        print(f"mavplan score: S = {sc.survivability:.6g} is below --min-s {args.min_s:g}", file=sys.stderr)
        return 1
    return 0
