"""``mavplan plan SCENARIO``: plan a route and print it as a table or JSON, optionally plot or export it."""

from __future__ import annotations

import json
import math
import sys

from ..mission.flavour import LAYOUT_NAMES
from ..planning.options import METHODS, SEARCHES
from .outputs import check_outputs, check_plot


def register(sub) -> None:
    p = sub.add_parser(
        "plan",
        help="plan a survivable route through a scenario's threats",
        description="Plan a route: Voronoi + Dijkstra (step 1), VVCO (step 2), pruning.",
    )
    p.add_argument("scenario", metavar="SCENARIO", nargs="?", help="scenario file (.toml or .json)")
    p.add_argument(
        "--method",
        choices=METHODS,
        default="vvco",
        help="vvco (one waypoint at a time, default) or simultaneous (SLSQP on all at once)",
    )
    p.add_argument(
        "--paper",
        action="store_true",
        help="the paper's procedure: length-weighted Dijkstra, VVCO, no pruning "
        "(add --search nearest for the paper's waypoint step exactly)",
    )
    p.add_argument(
        "--search",
        choices=SEARCHES,
        default="global",
        help="VVCO's waypoint step: global (default: each waypoint also checks a grid about "
        "its neighbours for a better position, paper section 2.4.2) or nearest (only "
        "the local minimum nearest it, section 2.4.3, as the paper)",
    )
    p.add_argument("--json", action="store_true", help="print the plan as one JSON object")
    p.add_argument(
        "--plot",
        metavar="FILE.png",
        help="draw the threat field, roadmap and routes (.png, .pdf, .svg or .jpg, from the suffix)",
    )
    p.add_argument(
        "--length-weight",
        type=float,
        default=0.0,
        metavar="PER_KM",
        help="weight (1/km) of path length added to -ln S (default 0)",
    )
    p.add_argument("--no-prune", action="store_true", help="keep every waypoint")
    p.add_argument(
        "-o",
        "--output",
        action="append",
        default=[],
        metavar="FILE",
        help="write the mission; the format follows the suffix (.waypoints, .plan, .geojson); repeatable",
    )
    p.add_argument(
        "--flavour",
        choices=LAYOUT_NAMES,
        default="ardupilot",
        help="mission layout for -o files (ArduPilot keeps home at seq 0)",
    )
    from .plan_threats import add_arguments

    add_arguments(p)  # --threats-from FILE --from LAT,LON --to LAT,LON: no scenario file
    p.set_defaults(func=run)


def run(args) -> int:
    if args.threats_from is not None or args.scenario is None:
        from .plan_threats import run_from_threats

        return run_from_threats(args)
    from ..errors import InputError
    from ..missionfiles import SUFFIXES
    from ..planning.options import PlanOptions
    from ..planning.pipeline import plan, warm_up
    from ..planning.report import plan_table
    from ..planning.scenario import load_scenario

    if not (math.isfinite(args.length_weight) and args.length_weight >= 0.0):
        raise InputError("--length-weight", args.length_weight, "must be a finite number >= 0")
    check_outputs((path, "--output", SUFFIXES) for path in args.output)  # every one, before any work
    if args.plot:
        check_plot(args.plot)
    scenario = load_scenario(args.scenario)
    warm_up()  # timings in the report are of the planning, not of loading compiled code
    result = plan(
        scenario,
        PlanOptions(
            method=args.method,
            paper=args.paper,
            length_weight=args.length_weight,
            search=args.search,
            prune=False if args.no_prune else None,
        ),
    )
    if args.output:
        from ..missionfiles import export_route

        for path in args.output:
            export_route(path, scenario, result.optimized.waypoints_km, flavour=args.flavour)
    if args.plot:
        from ..plot import plot_plan

        plot_plan(args.plot, scenario, result)
    if args.json:
        json.dump(result.to_dict(), sys.stdout)
        sys.stdout.write("\n")
    else:
        print(plan_table(result))
        for path in args.output:
            print(f"wrote {path}")
        if args.plot:
            print(f"wrote {args.plot}")
    return 0
