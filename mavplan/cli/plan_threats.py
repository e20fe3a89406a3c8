"""``mavplan plan --threats-from FILE --from LAT,LON --to LAT,LON`` (or ``--ends-of MISSION``): a plan
without a scenario file. The scenario is made here: the threats of FILE
(:mod:`mavplan.threats.fromfile`), the area their circles and the route's ends span plus a margin
(:func:`mavplan.replan.score.area_for`, said in the output), the route's altitude ``--altitude-m``.
The rest is ``mavplan plan``'s (``docs/existing-missions.md``)."""

from __future__ import annotations

import math

from ..errors import InputError
from .threats_from import add_threats_from


def add_arguments(p) -> None:
    p.set_defaults(plan_parser=p)  # for a usage error when neither SCENARIO nor --threats-from is given
    add_threats_from(p, required=False)
    p.add_argument(
        "--from",
        dest="from_deg",
        metavar="LAT,LON",
        help="with --threats-from: the route's start (--from=-35.1,149.2 for a negative latitude)",
    )
    p.add_argument("--to", dest="to_deg", metavar="LAT,LON", help="with --threats-from: the route's goal")
    p.add_argument(
        "--ends-of",
        metavar="MISSION",
        help="with --threats-from: start at the mission's home, end at its last position",
    )
    p.add_argument(
        "--altitude-m",
        type=float,
        default=100.0,
        metavar="M",
        help="with --threats-from: altitude above home (default 100)",
    )


def _latlon(text: str, option: str) -> tuple[float, float]:
    try:
        lat, lon = (float(v) for v in text.split(","))
    except (ValueError, AttributeError):
        raise InputError(option, text, "must be LAT,LON in degrees (e.g. 36.1,127.2)") from None
    if not (math.isfinite(lat) and math.isfinite(lon) and abs(lat) <= 90 and abs(lon) <= 180):
        raise InputError(option, text, "latitude must be within [-90, 90] and longitude within [-180, 180]")
    return lat, lon


def _ends(args) -> tuple[tuple[float, float], tuple[float, float]]:
    if args.ends_of is not None:
        if args.from_deg or args.to_deg:
            raise InputError("--ends-of", args.ends_of, "give either --ends-of or --from and --to")
        from ..mission.legs import mission_route
        from ..missionfiles import read_mission
        from ..planning.scenario import Origin

        m = read_mission(args.ends_of)
        at = next((it for it in m.items if it.is_global and (it.x or it.y)), None)
        near = Origin(at.lat_deg, at.lon_deg) if at is not None else Origin(0.0, 0.0)
        route = mission_route(m, near)  # checks the mission; only its seqs are used
        first, last = m[int(route.seqs[0])], m[int(route.seqs[-1])]
        return (first.lat_deg, first.lon_deg), (last.lat_deg, last.lon_deg)
    for opt, v in (("--from", args.from_deg), ("--to", args.to_deg)):
        if v is None:
            raise InputError(opt, None, "is required with --threats-from (or give --ends-of MISSION)")
    return _latlon(args.from_deg, "--from"), _latlon(args.to_deg, "--to")


def scenario_from_threats(args):
    """The scenario of ``--threats-from FILE --from --to`` (or ``--ends-of``): ``(scenario,
    lines, extra)``: the lines the table starts with (where the threats came from, the area
    made) and the keys the JSON report adds (``area``, ``threats_from``)."""
    from ..geo import geodetic_to_enu_km
    from ..planning.scenario import Origin
    from ..replan.score import scenario_for
    from ..threats.fromfile import load_threat_set

    if args.scenario is not None:
        raise InputError("--threats-from", args.threats_from, f"give a SCENARIO ({args.scenario}) or --threats-from")
    if args.threats_from is None:  # as argparse says it (usage, exit 2)
        args.plan_parser.error("the following arguments are required: SCENARIO (or --threats-from FILE --from --to)")
    if not (math.isfinite(args.altitude_m) and args.altitude_m > 0):
        raise InputError("--altitude-m", args.altitude_m, "must be a finite number > 0")
    a, b = _ends(args)
    ts = load_threat_set(args.threats_from, args.fence_pk, origin=Origin(a[0], a[1], 0.0))
    start = geodetic_to_enu_km(a[0], a[1], ts.origin)
    goal = geodetic_to_enu_km(b[0], b[1], ts.origin)
    if math.hypot(goal[0] - start[0], goal[1] - start[1]) < 0.001:
        raise InputError("--to", args.to_deg or args.ends_of, "must be at least 1 m from the start")
    scenario = scenario_for(ts, start, goal, args.altitude_m, name="threats-from")
    o, ar = scenario.origin, scenario.area
    area = {"x_km": list(ar.x_km), "y_km": list(ar.y_km), "origin": {"lat_deg": o.lat_deg, "lon_deg": o.lon_deg}}
    lines = [
        f"threats from {ts.source}: {'; '.join(ts.notes)}",
        f"area: x_km [{ar.x_km[0]:.3f}, {ar.x_km[1]:.3f}], y_km [{ar.y_km[0]:.3f}, {ar.y_km[1]:.3f}] about "
        f"{o.lat_deg:.7f}, {o.lon_deg:.7f} (the threats' circles and the route's ends, plus 10 %, at least 1 km)",
    ]
    return scenario, lines, {"area": area, "threats_from": ts.source}
