"""``mavplan upload``, ``download`` and ``clear``: missions over a MAVLink link.

- ``mavplan upload FILE|SCENARIO --connect STR``: a mission file (.waypoints, .plan, .geojson)
  is sent as its items, in the vehicle's layout (:mod:`mavplan.mission.layout`: PX4 without the
  home item); a scenario (.toml, .json) is planned first and built in the vehicle's layout.
  The read-back check is on (``--no-verify`` skips it); ``--fence`` also sends the fence (the
  scenario's threats as exclusion circles, or the file's fence), ``--rally`` the file's rally
  points. A progress bar goes to stderr.
- ``mavplan download --connect STR -o FILE [--type mission|fence|rally]``: the vehicle's
  mission (or fence, or rally points) written atomically in the format of FILE's suffix.
- ``mavplan clear --connect STR [--type mission|fence|rally|all]``.

Exit codes: 0 done; 1 the transfer or the link failed (the message names the TransferResult,
e.g. ``TIMEOUT``, or says that no autopilot answered, or names the serial port that is not
there); 2 usage or input error (a bad connection string, a bad or unknown file, a bad value,
an output path that cannot be written), naming the field and the value, checked before the
link is opened; 130 Ctrl-C, 143 SIGTERM (the link closed, no file half written).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

from ..errors import InputError
from ..mission.flavour import LAYOUTS, Flavour
from ..mission.items import FENCE, MISSION, MISSION_TYPE_NAMES, RALLY, Mission

DEFAULT_CONNECT = "udpout:127.0.0.1:14550"
MISSION_FILE_SUFFIXES = (".waypoints", ".plan", ".geojson")
SCENARIO_SUFFIXES = (".toml", ".json")
TYPES = {"mission": MISSION, "fence": FENCE, "rally": RALLY}


# -- shared options --------------------------------------------------------------------------
def _add_link_options(p, *, types: tuple[str, ...] = ("mission", "fence", "rally")) -> None:
    p.add_argument(
        "--connect",
        default=DEFAULT_CONNECT,
        metavar="STR",
        help="connection string: udpout:HOST:PORT, udpin:HOST:PORT, tcp:HOST:PORT, "
        "tcpin:HOST:PORT, serial:DEVICE[:BAUD] (default %(default)s, which reaches "
        "`mavplan sitl`; ArduPilot SITL: tcp:127.0.0.1:5760, PX4 SITL: "
        "udpin:127.0.0.1:14540)",
    )
    p.add_argument(
        "--wait",
        type=float,
        default=10.0,
        metavar="S",
        help="how long to wait for the autopilot's HEARTBEAT (default %(default)s s)",
    )
    p.add_argument(
        "--timeout",
        type=float,
        default=None,
        metavar="S",
        help="longest wait before a resend (default 1.5 s, as QGroundControl); the transfer "
        "gives up after 6 times that without progress",
    )
    if types:
        p.add_argument(
            "--type", choices=types, default="mission", dest="mission_type", help="mission type (default %(default)s)"
        )
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")


def check_positive(name: str, value: float | None) -> None:
    if value is not None and not (value > 0 and math.isfinite(value)):
        raise InputError(name, value, "must be a finite number > 0")


def _open(args):
    """Parse the connection string (InputError, exit 2), then open the link (LinkError, exit 1)."""
    from ..mavlink.connection import open_link
    from ..mavlink.transfer import MissionClient

    check_positive("--wait", args.wait)
    check_positive("--timeout", args.timeout)
    link = open_link(args.connect, timeout_s=args.wait, field_name="--connect")
    kw = {} if args.timeout is None else {"timeout_s": args.timeout, "min_timeout_s": min(0.1, args.timeout)}
    return link, MissionClient(link, **kw)


def _describe(link) -> str:
    return f"{link.flavour} vehicle {link.target_system} on {link.description}"


class ProgressBar:
    """``progress(phase, done, total)`` drawn on ``stream``: a bar redrawn in place on a
    terminal, one line per finished phase otherwise."""

    def __init__(self, stream=None, width: int = 30, enabled: bool = True):
        self.stream = stream or sys.stderr
        self.width = width
        self.enabled = enabled
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())

    def __call__(self, phase: str, done: int, total: int) -> None:
        if not self.enabled:
            return
        if self.tty:
            filled = self.width if total == 0 else round(self.width * done / total)
            self.stream.write(f"\r{phase:<8} [{'#' * filled}{'.' * (self.width - filled)}] {done}/{total}")
            if done >= total:
                self.stream.write("\n")
            self.stream.flush()
        elif done >= total:
            self.stream.write(f"{phase:<8} [{'#' * self.width}] {done}/{total}\n")
            self.stream.flush()


# -- upload ----------------------------------------------------------------------------------
def _source_kind(path: str) -> str:
    s = Path(path).suffix.lower()
    if s in MISSION_FILE_SUFFIXES:
        return "file"
    if s in SCENARIO_SUFFIXES:
        return "scenario"
    raise InputError(
        "SOURCE",
        path,
        f"unknown suffix {s or '(none)'!r}: a mission file "
        f"({', '.join(MISSION_FILE_SUFFIXES)}) or a scenario "
        f"({', '.join(SCENARIO_SUFFIXES)})",
    )


def _prepare(args):
    """What to send, before any link is opened (so bad input exits 2 without a vehicle):
    ``(build(flavour) -> [missions], label)``."""
    from ..mission.builder import build_mission, fence_from_scenario

    kind = _source_kind(args.source)
    if kind == "scenario":
        from ..planning.pipeline import plan
        from ..planning.report import format_survivability
        from ..planning.scenario import load_scenario

        scenario = load_scenario(args.source)
        if args.rally:
            raise InputError("--rally", args.source, "a scenario has no rally points; use a .plan file")
        fence = fence_from_scenario(scenario) if args.fence else None
        if fence is not None and not len(fence):
            raise InputError(
                "--fence",
                args.source,
                "the scenario has no threats above the fence level (kill probability 0.05), so no fence to "
                "send; sending an empty one would clear the vehicle's",
            )
        result = plan(scenario)
        route = result.optimized.waypoints_km

        def build(flavour):
            missions = [build_mission(route, scenario, flavour.layout)]
            if fence is not None:
                missions.append(fence)
            return missions

        label = (
            f"scenario {scenario.name!r}: planned route of {len(route)} points, "
            f"survivability {format_survivability(result.optimized.survivability)}"
        )
        return build, label
    from ..mission.layout import to_vehicle
    from ..missionfiles import read_mission_file

    mf = read_mission_file(args.source)
    if not len(mf.mission):
        raise InputError("SOURCE", args.source, "the file holds no mission items")

    for flag, what, present in (("--fence", "fence", mf.circles or mf.polygons), ("--rally", "rally points", mf.rally)):
        if getattr(args, flag[2:]) and not present:
            raise InputError(flag, args.source, f"the file holds no {what} to send")

    home_only = len(mf.mission) == 1
    if home_only and not (args.fence or args.rally):
        raise InputError(
            "SOURCE",
            args.source,
            "the file holds only its home item, no mission to send (to empty the vehicle's mission use mavplan clear)",
        )

    def build(flavour):
        # a file with only its home item carries a fence or rally points: send just those
        missions = [] if home_only else [to_vehicle(mf.mission, flavour)]
        if args.fence:
            missions.append(mf.fence_mission())
        if args.rally:
            missions.append(mf.rally_mission())
        return missions

    return build, f"{args.source}: {len(mf.mission)} mission items in the file (home included)"


def _check_link_options(args) -> None:
    """The connection string and the times, before any work (exit 2)."""
    from ..mavlink.connection import parse_connection

    parse_connection(args.connect, "--connect")
    check_positive("--wait", args.wait)
    check_positive("--timeout", args.timeout)


def run_upload(args) -> int:
    _check_link_options(args)
    build, label = _prepare(args)
    link, client = _open(args)
    with link:
        bar = ProgressBar(enabled=not args.quiet)
        print(label)
        for mission in build(link.flavour):
            kind = MISSION_TYPE_NAMES[mission.mission_type]
            # a vehicle that has just booted is given time to be ready for a mission (ArduPilot: ~2.5 s)
            rep = client.upload(mission, verify=not args.no_verify, progress=bar, ready_wait_s=30.0)
            check = f", read back and verified in {rep.verify_s:.2f} s" if rep.verified else " (not verified)"
            print(f"uploaded {len(mission)} {kind} items to {_describe(link)} in {rep.elapsed_s:.2f} s{check}")
            for w in rep.warnings:
                print(f"warning: {w}", file=sys.stderr)
    return 0


# -- download --------------------------------------------------------------------------------
_DOWNLOAD_SUFFIXES = {"mission": MISSION_FILE_SUFFIXES, "fence": (".plan", ".geojson"), "rally": (".plan",)}


def _vehicle_home(link, wait_s: float = 1.5):
    """The vehicle's home as a file's home item (:func:`mavplan.mavlink.commands.vehicle_home`);
    None when it does not say."""
    from ..mavlink.commands import vehicle_home
    from ..mission.layout import home_item

    home = vehicle_home(link, wait_s)
    return None if home is None else home_item(*home)


def _fence_shapes(fence: Mission):
    """FENCE items as the file model's circles and polygons (consecutive vertices of one kind
    with the same vertex count make a polygon)."""
    from ..mavlink.connection import mavlink
    from ..missionfiles import FenceCircle, FencePolygon

    circles, polygons, run, run_cmd = [], [], [], None
    vertex = (mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION)

    def flush():
        if run:
            polygons.append(FencePolygon(tuple((it.lat_deg, it.lon_deg) for it in run), inclusion=run_cmd == vertex[0]))
        run.clear()

    for it in fence.items:
        if it.command in vertex:
            if run and (it.command != run_cmd or len(run) >= max(1, int(run[0].param1))):
                flush()
            run_cmd = it.command
            run.append(it)
            continue
        flush()
        if it.command in (mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION):
            circles.append(
                FenceCircle(
                    it.lat_deg,
                    it.lon_deg,
                    float(it.param1),
                    inclusion=it.command == mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION,
                )
            )
    flush()
    return tuple(circles), tuple(polygons)


def run_download(args) -> int:
    from ..mission.layout import add_home, to_file
    from ..missionfiles import MissionFile, write_mission_file
    from .outputs import check_output

    _check_link_options(args)
    check_output(args.output, "--output", _DOWNLOAD_SUFFIXES[args.mission_type], f"a {args.mission_type} download")
    link, client = _open(args)
    with link:
        mt = TYPES[args.mission_type]
        bar = ProgressBar(enabled=not args.quiet)
        got = client.download(mt, progress=bar)
        flavour = link.flavour if link.flavour in LAYOUTS else None
        if mt == MISSION:
            home = None if flavour is not Flavour.PX4 else _vehicle_home(link)
            mission = to_file(got, link.flavour, home)
            if not len(mission):
                raise InputError("mission", None, f"the vehicle has no mission to write to {args.output}")
            mf = MissionFile(mission=mission, flavour=flavour)
        else:
            home = _vehicle_home(link)
            if home is None and len(got):
                from ..mission.layout import home_item

                home = home_item(got[0].lat_deg, got[0].lon_deg, 0.0)
            if home is None:
                raise InputError(
                    "--type", args.mission_type, "the vehicle's list is empty and it reports no home: nothing to write"
                )
            base = add_home(Mission((), MISSION), home)
            if mt == FENCE:
                circles, polygons = _fence_shapes(got)
                mf = MissionFile(mission=base, flavour=flavour, circles=circles, polygons=polygons)
            else:
                rally = tuple((it.lat_deg, it.lon_deg, float(it.z)) for it in got.items)
                mf = MissionFile(mission=base, flavour=flavour, rally=rally)
        path = write_mission_file(args.output, mf)
        print(
            f"downloaded {len(got)} {args.mission_type} items from {_describe(link)} "
            f"in {client.last_report.elapsed_s:.2f} s -> {path}"
        )
    return 0


# -- clear -----------------------------------------------------------------------------------
def run_clear(args) -> int:
    link, client = _open(args)
    with link:
        names = list(TYPES) if args.mission_type == "all" else [args.mission_type]
        for name in names:
            client.clear(TYPES[name])
            print(f"cleared the {name} of {_describe(link)}")
    return 0


# -- registration ----------------------------------------------------------------------------
def register(sub) -> None:
    p = sub.add_parser(
        "upload",
        help="send a mission file or a planned scenario to a vehicle",
        description="Send a mission file's items (PX4: without the home item) or a "
        "scenario's planned route, then read it back and compare.",
    )
    p.add_argument(
        "source", metavar="FILE|SCENARIO", help="mission file (.waypoints, .plan, .geojson) or scenario (.toml, .json)"
    )
    _add_link_options(p, types=())
    p.add_argument("--no-verify", action="store_true", help="skip the read-back check")
    p.add_argument(
        "--fence",
        action="store_true",
        help="also send the fence: a scenario's threats as exclusion circles, or the file's fence",
    )
    p.add_argument("--rally", action="store_true", help="also send the file's rally points (.plan)")
    p.set_defaults(func=run_upload)

    p = sub.add_parser(
        "download",
        help="read a vehicle's mission, fence or rally points into a file",
        description="Download from the vehicle and write the file atomically "
        "(format from the suffix; a PX4 mission gets its home item back).",
    )
    _add_link_options(p)
    p.add_argument(
        "-o",
        "--output",
        required=True,
        metavar="FILE",
        help="file to write (.waypoints, .plan, .geojson; fence: .plan/.geojson; rally: .plan)",
    )
    p.set_defaults(func=run_download)

    p = sub.add_parser(
        "clear",
        help="clear a vehicle's mission, fence or rally points",
        description="MISSION_CLEAR_ALL for one mission type, or all three.",
    )
    _add_link_options(p, types=("mission", "fence", "rally", "all"))
    p.set_defaults(func=run_clear)
