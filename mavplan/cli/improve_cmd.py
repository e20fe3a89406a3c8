"""``mavplan improve MISSION --threats-from FILE -o OUT``: re-plan an existing mission's route
through the threats, keeping every other item (``docs/existing-missions.md``)."""

from __future__ import annotations

import sys

from .outputs import check_outputs, check_plot
from .threats_from import add_threats_from, load_threats, mission_origin


def register(sub) -> None:
    p = sub.add_parser(
        "improve",
        help="re-plan an existing mission's waypoints through threats, keeping its other items",
        description="Re-plan the route of a mission (.waypoints, .plan, .geojson) between its first and last "
        "items with a position (or --from-seq/--to-seq); every item but the plain waypoints between them is "
        "kept, item for item. Prints the score before and after.",
    )
    p.add_argument("mission", metavar="MISSION", help="mission file (.waypoints, .plan, .geojson)")
    add_threats_from(p)
    p.add_argument(
        "-o", "--output", required=True, action="append", metavar="OUT",
        help="the improved mission (.waypoints, .plan, .geojson, from the suffix); repeatable",
    )  # fmt: skip
    p.add_argument(
        "--from-seq",
        type=int,
        default=None,
        metavar="SEQ",
        help="re-plan from this item (default: the first with a position)",
    )
    p.add_argument(
        "--to-seq",
        type=int,
        default=None,
        metavar="SEQ",
        help="re-plan up to this item (default: the last with a position)",
    )
    p.add_argument(
        "--length-weight",
        type=float,
        default=0.0,
        metavar="PER_KM",
        help="weight (1/km) of path length added to -ln S, as in `mavplan plan` (default 0: among routes "
        "equally clear of the threats, a small weight such as 0.001 keeps the shortest)",
    )
    p.add_argument("--plot", metavar="FILE.png", help="draw the route before and the improved legs coloured by S")
    p.set_defaults(func=run)


def run(args) -> int:
    import math
    from dataclasses import replace

    from ..errors import InputError
    from ..missionfiles import SUFFIXES, read_mission_file, write_mission_file
    from ..planning.options import PlanOptions
    from ..planning.pipeline import warm_up
    from ..replan.improve import improve_mission

    if not (math.isfinite(args.length_weight) and args.length_weight >= 0.0):
        raise InputError("--length-weight", args.length_weight, "must be a finite number >= 0")
    check_outputs((path, "--output", SUFFIXES) for path in args.output)
    if args.plot:
        check_plot(args.plot)
    mf = read_mission_file(args.mission)
    ts = load_threats(args, mission_origin(mf.mission))
    warm_up()
    res = improve_mission(mf.mission, ts, args.from_seq, args.to_seq, PlanOptions(length_weight=args.length_weight))
    for path in args.output:
        write_mission_file(path, replace(mf, mission=res.mission))
    if args.plot:
        from ..replan.score_plot import plot_score

        plot_score(args.plot, res.after, title=f"{args.mission} improved", before=res.before)
    b, a = res.before, res.after
    print(f"{args.mission} against {args.threats_from}: {'; '.join(ts.notes)}")
    for s in res.sections:
        what = (
            f"re-planned: {s.waypoints_before} -> {s.waypoints_after} waypoints"
            if s.replaced
            else f"kept ({s.waypoints_before} waypoints; no better route found)"
        )
        print(f"  items {s.from_seq} -> {s.to_seq}: S {_s(s.cost_before):.6g} -> {_s(s.cost_after):.6g}, {what}")
    print(
        f"before: S = {b.survivability:.6g}, {b.length_km:.3f} km, {len(mf.mission)} items; "
        f"after: S = {a.survivability:.6g}, {a.length_km:.3f} km, {len(res.mission)} items"
    )
    for path in args.output + ([args.plot] if args.plot else []):
        print(f"wrote {path}")
    sys.stdout.flush()
    return 0


def _s(cost: float) -> float:
    import math

    return math.exp(-cost)
