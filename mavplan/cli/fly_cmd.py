"""``mavplan fly SCENARIO``: plan, upload, fly, and replan live on threat messages (docs/fly.md).

Exit codes: 0 the vehicle reached the goal; 1 a link or runtime failure, or the goal not
reached within ``--timeout``; 2 bad input (scenario, options, key, an output path that cannot
be written: ``--plot`` and ``--events`` are checked before anything starts); 130 Ctrl-C and 143
SIGTERM, after the summary, the events and the plot are written.
"""

from __future__ import annotations

import math
import sys

from ..errors import InputError, MavplanError
from ..mission.flavour import LAYOUT_NAMES
from ..planning.options import SEARCHES
from .outputs import check_events, check_plot
from .threats_from import add_threats_from


def register(sub) -> None:
    p = sub.add_parser(
        "fly",
        help="fly a scenario, replanning live on threat messages",
        description="Plan the scenario, upload the mission (verified), fly it and replan from "
        "the vehicle's position whenever threat messages change the threat set. "
        "Without --connect an embedded simulated vehicle flies it.",
    )
    p.add_argument(
        "scenario",
        metavar="SCENARIO",
        help="scenario file (.toml or .json), or a mission file (.plan, .waypoints, .geojson) with --threats-from",
    )
    add_threats_from(p, required=False)
    p.add_argument(
        "--connect",
        metavar="STR",
        help="the vehicle's connection string (udpout:HOST:PORT, tcp:HOST:PORT, udpin:..., serial); "
        "default: an embedded simulated vehicle on a free loopback port",
    )
    p.add_argument(
        "--ardupilot-sitl",
        metavar="BINARY",
        help="start ArduPilot SITL (an arducopter or arduplane binary with default_params/ beside it) at the "
        "route's start, fly it and stop it",
    )
    p.add_argument(
        "--px4-sitl",
        metavar="DIR",
        help="start PX4 SITL with SIH (a folder with bin/px4 and etc/) at the route's start, fly it and stop it",
    )
    p.add_argument(
        "--vehicle",
        choices=("copter", "plane"),
        default=None,
        help="the kind of vehicle: of the embedded simulated vehicle (default plane for ardupilot, copter for "
        "px4) and of PX4 SITL (its SIH model: sihsim_quadx or sihsim_airplane; default copter)",
    )
    p.add_argument(
        "--threats",
        metavar="STR",
        help="a second link where mavplan answers as a vehicle and takes THREAT messages and "
        "FENCE uploads of exclusion circles, e.g. udpin:127.0.0.1:14551",
    )
    p.add_argument(
        "--events", metavar="FILE.jsonl", help="write every event as one JSON object a line (.jsonl or .ndjson)"
    )
    p.add_argument(
        "--speedup",
        type=float,
        default=None,
        metavar="X",
        help="time acceleration of the embedded vehicle (default 100) or of a SITL started here "
        "(default 20 for ArduPilot, 10 for PX4, which reaches about 9x)",
    )
    p.add_argument(
        "--flavour",
        choices=LAYOUT_NAMES,
        default="ardupilot",
        help="the embedded vehicle's autopilot flavour (default ardupilot)",
    )
    p.add_argument(
        "--signing-key",
        metavar="FILE",
        help="MAVLink 2 signing key file (64 hex digits or 32 bytes); default $MAVPLAN_SIGNING_KEY",
    )
    p.add_argument(
        "--plot",
        metavar="FILE.png",
        help="draw the flown track, the routes and the threats (.png, .pdf, .svg or .jpg, from the suffix)",
    )
    p.add_argument(
        "--timeout",
        type=float,
        default=None,
        metavar="S",
        help="give up when the goal is not reached after S seconds (default: from the route)",
    )
    p.add_argument(
        "--length-weight",
        type=float,
        default=0.0,
        metavar="PER_KM",
        help="weight (1/km) of path length added to -ln S, as in `mavplan plan` (default 0)",
    )
    p.add_argument(
        "--max-length-km",
        type=float,
        metavar="KM",
        help="range limit (overrides the scenario's): the first plan within KM, each replan within "
        "what is left of it after the track flown",
    )
    p.add_argument(
        "--search",
        choices=SEARCHES,
        default="global",
        help="VVCO's waypoint step for every plan, as in `mavplan plan` (default global)",
    )
    p.add_argument(
        "--no-replan",
        action="store_true",
        help="take and log threats but fly the first mission as it is (for comparison)",
    )
    p.add_argument(
        "--home-tolerance",
        type=float,
        default=100.0,
        metavar="M",
        help="refuse to fly when the vehicle's home is more than M metres from the route's start (default 100)",
    )
    p.add_argument(
        "--arm-wait",
        type=float,
        default=120.0,
        metavar="S",
        help="keep trying to arm for S seconds while the vehicle's pre-arm checks fail (default 120)",
    )
    p.add_argument("--quiet", action="store_true", help="no status lines, only the summary")
    p.set_defaults(func=run)


def _positive(name: str, v) -> float:
    if v is None or not (isinstance(v, float) and math.isfinite(v) and v > 0):
        raise InputError(name, v, "must be a finite number > 0")
    return v


def _default_timeout_s(scenario, speedup: float) -> float:
    """Three times the flight time of the start-goal rectangle's half perimeter, plus 30 s."""
    r = scenario.route
    dx, dy = abs(r.goal_km[0] - r.start_km[0]), abs(r.goal_km[1] - r.start_km[1])
    speed = r.speed_m_s or 22.0
    return 30.0 + 3.0 * (dx + dy) * 1000.0 / speed / speedup


def _sitl(args, scenario, speedup: float):
    """The SITL to start (not started yet), or None: at the route's start, home altitude the origin's."""
    if not (args.ardupilot_sitl or args.px4_sitl):
        return None
    from ..geo import enu_km_to_geodetic
    from ..sim.sitl import PX4_MODELS, ArduPilotSitl, Px4Sitl

    lat, lon = enu_km_to_geodetic(*scenario.route.start_km, scenario.origin)
    home = (float(lat), float(lon), float(scenario.origin.alt_m), 0.0)
    if args.ardupilot_sitl:
        return ArduPilotSitl(args.ardupilot_sitl, home=home, speedup=speedup)
    return Px4Sitl(args.px4_sitl, home=home[:3], model=PX4_MODELS[args.vehicle or "copter"], speed=speedup)


def run(args) -> int:
    from ..mavlink.signing import load_key
    from ..planning.pipeline import PlanOptions
    from ..replan import EventLog, FlyOptions, FlySession
    from .fly_mission import load_flight
    from .plan_cmd import check_limit

    given = [f for f, v in (("--connect", args.connect), ("--ardupilot-sitl", args.ardupilot_sitl),
                            ("--px4-sitl", args.px4_sitl)) if v is not None]  # fmt: skip
    if len(given) > 1:
        raise InputError(
            given[1], getattr(args, given[1][2:].replace("-", "_")), f"choose one of {' and '.join(given)}"
        )
    if args.speedup is not None:
        _positive("--speedup", args.speedup)
        if args.connect is not None:
            raise InputError("--speedup", args.speedup, "applies to a vehicle started here only (not --connect)")
    default_speedup = 20.0 if args.ardupilot_sitl else 10.0 if args.px4_sitl else 100.0
    speedup = args.speedup or default_speedup
    _positive("--home-tolerance", args.home_tolerance)
    _positive("--arm-wait", args.arm_wait)
    if args.timeout is not None:
        _positive("--timeout", args.timeout)
    if not (math.isfinite(args.length_weight) and args.length_weight >= 0.0):
        raise InputError("--length-weight", args.length_weight, "must be a number >= 0")
    if args.plot:
        check_plot(args.plot)  # now (exit 2), not after the flight
    if args.events:
        check_events(args.events)
    if args.max_length_km is not None and not (math.isfinite(args.max_length_km) and args.max_length_km > 0):
        raise InputError("--max-length-km", args.max_length_km, "must be a finite number > 0")
    scenario, mission_plan = load_flight(args)  # a scenario, or a mission file with --threats-from
    if mission_plan is not None and args.max_length_km is not None:
        raise InputError(
            "--max-length-km",
            args.max_length_km,
            "limits a scenario's route; a mission file is flown as it is laid out",
        )
    check_limit(scenario, args.max_length_km)
    key = load_key(args.signing_key)
    sitl = _sitl(args, scenario, speedup)
    timeout_s = args.timeout or _default_timeout_s(scenario, 1.0 if args.connect else speedup)
    say = (lambda line: None) if args.quiet else (lambda line: print(line, file=sys.stderr, flush=True))
    events = EventLog(args.events)
    options = FlyOptions(
        replan=not args.no_replan,
        timeout_s=timeout_s,
        plan=PlanOptions(length_weight=args.length_weight, search=args.search, max_length_km=args.max_length_km),
        home_tolerance_m=args.home_tolerance,
        arm_wait_s=args.arm_wait,
    )
    session = FlySession(
        scenario,
        connect=args.connect,
        threats=args.threats,
        signing_key=key,
        events=events,
        options=options,
        speedup=speedup,
        flavour=args.flavour,
        status=say,
        sitl=sitl,
        sim_kw={"vehicle": args.vehicle} if args.vehicle and sitl is None else None,
        connect_timeout_s=30.0 if sitl is not None else 10.0,
        mission_plan=mission_plan,
    )
    interrupted = None
    with session:
        e = events.of("connected")[-1]
        say(
            f"mavplan fly: {scenario.name}, vehicle {e['vehicle']} ({e['flavour']}"
            f"{', embedded, x' + format(speedup, 'g') if e['embedded'] else ''}"
            f"{', ' + e['sitl'] + ' x' + format(speedup, 'g') if e['sitl'] else ''})"
            + (f", threats link {args.threats} (senders connect to {e['threats_address']})" if args.threats else "")
            + (", signed" if key is not None else "")
        )
        try:
            result = session.fly()
        except KeyboardInterrupt as stop:  # Ctrl-C or SIGTERM: the flight's summary, events and plot all the same
            result = getattr(session.replanner, "interrupted_result", None)
            if result is None:
                raise
            interrupted = stop
    s = result.summary
    lat = s["latency_s"]
    print(
        f"{scenario.name}: {'goal reached' if s['goal_reached'] else 'goal NOT reached (' + s['reason'] + ')'}; "
        f"flown track S = {s['flown_survivability']:.6g} against the final {s['threats_final']} threats "
        f"(first plan: {s['initial_route_survivability']:.6g}); replans {s['replans_uploaded']} uploaded / "
        f"{s['replans']}; upload failures {s['upload_failures']}"
        + (f"; latency median {lat['median'] * 1000:.0f} ms, p95 {lat['p95'] * 1000:.0f} ms" if lat["n"] else "")
    )
    if args.plot:
        from ..replan.plot import plot_flight

        plot_flight(args.plot, scenario, result)
        print(f"wrote {args.plot}")
    if args.events:
        print(f"wrote {args.events}")
    if interrupted is not None:
        raise interrupted  # exit 130 (Ctrl-C) or 143 (SIGTERM)
    if not s["goal_reached"]:
        failed = "; ".join(f"the {f['link']} link failed: {f['reason']}" for f in s.get("link_failed") or ())
        why = f"{s['reason']} after {timeout_s:g} s" if s["reason"] == "timeout" else failed or s["reason"]
        raise MavplanError(f"the vehicle did not reach the goal ({why})")
    return 0
