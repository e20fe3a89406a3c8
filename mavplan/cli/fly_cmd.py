"""``mavplan fly SCENARIO``: plan, upload, fly, and replan live on threat messages (docs/fly.md).

Exit codes: 0 the vehicle reached the goal; 1 a link or runtime failure, or the goal not
reached within ``--timeout``; 2 bad input (scenario, options, key).
"""

from __future__ import annotations

import math
import sys

from ..errors import InputError, MavplanError
from ..mission.flavour import LAYOUT_NAMES
from ..planning.options import SEARCHES


def register(sub) -> None:
    p = sub.add_parser(
        "fly",
        help="fly a scenario, replanning live on threat messages",
        description="Plan the scenario, upload the mission (verified), fly it and replan from "
        "the vehicle's position whenever threat messages change the threat set. "
        "Without --connect an embedded simulated vehicle flies it.",
    )
    p.add_argument("scenario", metavar="SCENARIO", help="scenario file (.toml or .json)")
    p.add_argument(
        "--connect",
        metavar="STR",
        help="the vehicle's connection string (udpout:HOST:PORT, tcp:HOST:PORT, udpin:..., serial); "
        "default: an embedded simulated vehicle on a free loopback port",
    )
    p.add_argument(
        "--threats",
        metavar="STR",
        help="a second link where mavplan answers as a vehicle and takes THREAT messages and "
        "FENCE uploads of exclusion circles, e.g. udpin:127.0.0.1:14551",
    )
    p.add_argument("--events", metavar="FILE.jsonl", help="write every event as one JSON object a line")
    p.add_argument(
        "--speedup",
        type=float,
        default=None,
        metavar="X",
        help="time acceleration of the embedded vehicle (default 100)",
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
    p.add_argument("--plot", metavar="FILE.png", help="draw the flown track, the routes and the threats")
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


def run(args) -> int:
    from ..mavlink.signing import load_key
    from ..planning.pipeline import PlanOptions
    from ..planning.scenario import load_scenario
    from ..replan import EventLog, FlyOptions, FlySession

    if args.speedup is not None:
        _positive("--speedup", args.speedup)
        if args.connect is not None:
            raise InputError("--speedup", args.speedup, "applies to the embedded vehicle only (no --connect)")
    speedup = args.speedup or 100.0
    if args.timeout is not None:
        _positive("--timeout", args.timeout)
    if not (math.isfinite(args.length_weight) and args.length_weight >= 0.0):
        raise InputError("--length-weight", args.length_weight, "must be a number >= 0")
    scenario = load_scenario(args.scenario)
    key = load_key(args.signing_key)
    if args.plot:
        from ..plot import pyplot

        pyplot()  # fail now (exit 2) rather than after the flight if matplotlib is missing
    timeout_s = args.timeout or _default_timeout_s(scenario, 1.0 if args.connect else speedup)
    say = (lambda line: None) if args.quiet else (lambda line: print(line, file=sys.stderr, flush=True))
    events = EventLog(args.events)
    options = FlyOptions(
        replan=not args.no_replan,
        timeout_s=timeout_s,
        plan=PlanOptions(length_weight=args.length_weight, search=args.search),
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
    )
    with session:
        e = events.of("connected")[-1]
        say(
            f"mavplan fly: {scenario.name}, vehicle {e['vehicle']} ({e['flavour']}"
            f"{', embedded, x' + format(speedup, 'g') if e['embedded'] else ''})"
            + (f", threats link {e['threats_address']}" if args.threats else "")
            + (", signed" if key is not None else "")
        )
        result = session.fly()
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
    if not s["goal_reached"]:
        raise MavplanError(f"the vehicle did not reach the goal ({s['reason']} after {timeout_s:g} s)")
    return 0
