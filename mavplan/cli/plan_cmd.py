"""``mavplan plan SCENARIO``: plan a route and print it as a table or JSON, optionally plot or export it."""

from __future__ import annotations

import argparse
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
    p.add_argument(
        "--max-length-km",
        type=float,
        metavar="KM",
        help="range limit: the most survivable route no longer than KM (overrides the scenario's "
        "route.max_length_km / endurance_s)",
    )
    p.add_argument(
        "--pareto",
        type=int,
        metavar="N",
        help="N (2-32) routes along the survivability-length front: a table, a JSON list, and with "
        "--plot S against length beside the routes on the field",
    )
    p.add_argument(
        "--starts",
        type=int,
        metavar="N",
        help="plan through N Voronoi routes round the threats besides the segment graph's, and keep the best "
        "(default 1, Dijkstra's)",
    )
    p.add_argument(
        "--hops",
        type=int,
        metavar="N",
        help="basin hops on the final route: N times every waypoint shaken at random and the route "
        "optimised again, kept when better (default 5; 0: none; the same route each run; none with "
        "--paper or --no-prune)",
    )
    p.add_argument(
        "--paper-start",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="make --paper's plan too (the shortest Voronoi route, VVCO on every waypoint) and keep it when it "
        "ends lower, so that the plan is never worse than --paper; some 13 ms more CPU a plan, on a second core "
        "where a helper process runs (default on; --no-paper-start leaves it out; none with --paper or --no-prune)",
    )
    p.add_argument(
        "--robust",
        action="store_true",
        help="plan for expected survivability under the threats' errors (position_sigma_km, "
        "pk_max_sigma): in the expected kill-probability field, judged over sampled fields",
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


def check_args(args) -> None:
    """The numeric options, before any work (exit 2 naming the option and the value)."""
    from ..errors import InputError

    if not (math.isfinite(args.length_weight) and args.length_weight >= 0.0):
        raise InputError("--length-weight", args.length_weight, "must be a finite number >= 0")
    if args.max_length_km is not None and not (math.isfinite(args.max_length_km) and args.max_length_km > 0):
        raise InputError("--max-length-km", args.max_length_km, "must be a finite number > 0")
    if args.pareto is not None and not 2 <= args.pareto <= 32:
        raise InputError("--pareto", args.pareto, "must be from 2 to 32 routes")
    if args.pareto is not None and args.output:
        raise InputError("--output", args.output[0], "--pareto gives several routes: write one with --max-length-km")
    if args.starts is not None and not 1 <= args.starts <= 64:
        raise InputError("--starts", args.starts, "must be from 1 to 64")
    if args.hops is not None and not 0 <= args.hops <= 100:
        raise InputError("--hops", args.hops, "must be from 0 to 100")


def check_limit(scenario, max_length_km) -> None:
    """``--max-length-km`` must leave the straight line from start to goal (both numbers named)."""
    from ..errors import InputError

    direct_km = math.dist(scenario.route.start_km, scenario.route.goal_km)
    if max_length_km is not None and max_length_km < direct_km:
        raise InputError(
            "--max-length-km",
            max_length_km,
            f"is shorter than the straight line from start to goal ({direct_km:.3f} km)",
        )


def report(result, speed_m_s) -> dict:
    """The JSON report of one plan: the planner's, with the route's length, its flight time at
    the scenario's speed (None without one) and its legs (:func:`mavplan.planning.report.legs`)."""
    from ..planning.report import flight_time_s, legs

    d = result.to_dict()
    d["length_km"] = result.optimized.length_km
    d["speed_m_s"] = speed_m_s
    d["flight_time_s"] = flight_time_s(result.optimized.length_km, speed_m_s)
    d["legs"] = legs(result.optimized, speed_m_s)
    return d


def uncertainty_report(scenario, options, result, expected_s) -> dict | None:
    """The ``uncertainty`` object of the JSON report: the planned route's S over the sampled
    threat fields (:func:`mavplan.planning.uncertainty.judge`); after ``--robust``, ``robust``,
    the route's S in the expected field, and the nominal plan judged by the same samples. None
    when the threats carry no errors and the scenario asks for no samples."""
    from ..planning.uncertainty import has_uncertainty, judge, threat_arrays

    if scenario.uncertainty is None and not has_uncertainty(*threat_arrays(scenario)[3:]):
        return None
    unc = judge(scenario, result.optimized.waypoints_km)
    unc["robust"] = expected_s is not None
    if expected_s is not None:
        from ..planning.pipeline import plan

        nominal = plan(scenario, options).optimized
        unc["expected_field_survivability"] = expected_s
        unc["nominal_plan"] = {"survivability": nominal.survivability, "length_km": nominal.length_km}
        unc["nominal_plan"].update(judge(scenario, nominal.waypoints_km))
    return unc


def uncertainty_lines(unc: dict) -> str:
    """The table's lines for the uncertainty report."""
    from ..planning.report import format_survivability as f

    def dist(d):
        return f"mean {f(d['mean'])}, p5 {f(d['p5'])}, p50 {f(d['p50'])}, p95 {f(d['p95'])}"

    lines = ["", f"over {unc['samples']} sampled threat fields (seed {unc['seed']}):"]
    lines.append(f"  {'robust route' if unc['robust'] else 'planned route'}  S {dist(unc)}")
    if unc["robust"]:
        n = unc["nominal_plan"]
        lines.append(f"  nominal plan  S {dist(n)}")
        lines.append(
            f"  p5 gained by the robust plan: {unc['p5'] - n['p5']:+.4g} ({unc['p5'] / max(n['p5'], 1e-300):.2f}x)"
        )
    return "\n".join(lines)


def run(args) -> int:
    from ..errors import InputError
    from ..missionfiles import SUFFIXES
    from ..planning.options import PlanOptions
    from ..planning.pipeline import plan, warm_up
    from ..planning.report import plan_table
    from ..planning.scenario import load_scenario

    check_args(args)
    check_outputs((path, "--output", SUFFIXES) for path in args.output)  # every one, before any work
    if args.plot:
        check_plot(args.plot)
    if args.threats_from is not None or args.scenario is None:  # a plan without a scenario file
        from .plan_threats import scenario_from_threats

        scenario, notes, extra = scenario_from_threats(args)
    else:
        scenario, notes, extra = load_scenario(args.scenario), [], {}
    check_limit(scenario, args.max_length_km)
    if args.robust:
        from ..planning.uncertainty import has_uncertainty, threat_arrays

        if not has_uncertainty(*threat_arrays(scenario)[3:]):
            raise InputError(
                "--robust", None, "the scenario's threats carry no errors (threats[].position_sigma_km, pk_max_sigma)"
            )
    options = PlanOptions(
        method=args.method,
        paper=args.paper,
        length_weight=args.length_weight,
        search=args.search,
        prune=False if args.no_prune else None,
        starts=args.starts,
        hops=args.hops,
        max_length_km=args.max_length_km,
        paper_start=args.paper_start,
    )
    speed = scenario.route.speed_m_s
    warm_up()  # timings in the report are of the planning, not of loading compiled code
    if args.pareto is not None:
        return run_pareto(args, scenario, options, speed)
    if args.robust:
        from ..planning.uncertainty import plan_robust

        result, expected_s = plan_robust(scenario, options)
    else:
        result, expected_s = plan(scenario, options), None
    unc = uncertainty_report(scenario, options, result, expected_s)
    if args.output:
        from ..missionfiles import export_route

        for path in args.output:
            export_route(path, scenario, result.optimized.waypoints_km, flavour=args.flavour)
    if args.plot:
        from ..plot import plot_plan

        plot_plan(args.plot, scenario, result)
    if args.json:
        d = {**report(result, speed), **extra}
        if unc is not None:
            d["uncertainty"] = unc
        json.dump(d, sys.stdout)
        sys.stdout.write("\n")
    else:
        print("\n".join([*notes, plan_table(result, speed)]))
        if unc is not None:
            print(uncertainty_lines(unc))
        for path in args.output:
            print(f"wrote {path}")
        if args.plot:
            print(f"wrote {args.plot}")
    return 0


def run_pareto(args, scenario, options, speed) -> int:
    """``--pareto N``: the routes along the front, most survivable first (the scenario's or
    ``--max-length-km``'s range limit is marked, not applied: the front shows what it costs)."""
    import time
    from dataclasses import replace

    from ..planning.pipeline import RoutePlanner
    from ..planning.range_limit import pareto_front
    from ..planning.report import pareto_table
    from ..planning.survivability import ThreatField

    limit = options.max_length_km if options.max_length_km is not None else scenario.route.length_limit_km
    t0 = time.perf_counter()
    planner = RoutePlanner(
        ThreatField.from_scenario(scenario),
        scenario.area.lower_km,
        scenario.area.upper_km,
        scenario.route.start_km,
        scenario.route.goal_km,
        worst=scenario.aggregation == "worst",
        options=replace(options, max_length_km=None),
    )
    front = pareto_front(planner, args.pareto, name=scenario.name)
    total_s = time.perf_counter() - t0
    if args.plot:
        from ..plot import plot_pareto

        plot_pareto(args.plot, scenario, front, limit)
    if args.json:
        out = {"scenario": scenario.name, "length_limit_km": limit, "total_s": total_s}
        out["pareto"] = [report(r, speed) for r in front]
        json.dump(out, sys.stdout)
        sys.stdout.write("\n")
    else:
        print(
            f"scenario {scenario.name}: {len(front)} routes along the survivability-length front "
            f"({args.pareto} asked; dominated ones dropped), {total_s * 1e3:.0f} ms"
        )
        print(pareto_table(front, speed, limit))
        if args.plot:
            print(f"wrote {args.plot}")
    return 0
