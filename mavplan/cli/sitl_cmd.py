"""``mavplan sitl``: the simulated vehicle as a process, until Ctrl-C or SIGTERM, one status
line a second and one per event (``mavplan sitl [--listen STR] [--flavour ardupilot|px4]
[--vehicle copter|plane] [--fail MODE] [--speedup X] [--home LAT,LON,ALT] [--no-readiness]``).
The default vehicle is a plane for ArduPilot and a copter for PX4 (PX4 SIH's quad).

No packet ends it: a message whose handling raises is logged (once per kind) and counted
(``N bad messages`` on the status line), and the vehicle goes on.

Exit codes: 0 stopped by a signal; 1 the vehicle's thread failed (not a packet: a bug); 2 usage
or input error.
"""

from __future__ import annotations

import math
import signal
import sys
import threading
import time

from ..errors import InputError
from ..mission.flavour import LAYOUT_NAMES
from ..mission.items import FENCE, MISSION, RALLY
from .transfer_cmd import check_positive

DEFAULT_LISTEN = "udpin:127.0.0.1:14550"


def _parse_home(text: str | None):
    if text is None:
        return None
    parts = text.split(",")
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        raise InputError("--home", text, "expected LAT,LON,ALT in degrees and metres AMSL") from None
    if len(vals) == 2:
        vals.append(0.0)
    if len(vals) != 3 or not all(math.isfinite(v) for v in vals):
        raise InputError("--home", text, "expected LAT,LON,ALT in degrees and metres AMSL")
    if not -90 <= vals[0] <= 90 or not -180 <= vals[1] <= 180:
        raise InputError("--home", text, "latitude must be in [-90, 90], longitude in [-180, 180]")
    return tuple(vals)


def _status_line(v, s) -> str:
    m = v.mission(MISSION)
    pos = (
        "no position"
        if not math.isfinite(s.lat_deg)
        else f"{s.lat_deg:.6f},{s.lon_deg:.6f} {s.alt_m:.0f} m {s.groundspeed_m_s:.0f} m/s"
    )
    bad = v.handler_errors.total
    return (
        f"t={s.sim_time_s:7.1f}s {s.mode:<7} {'ARMED' if s.armed else 'disarmed':<8} "
        f"item {s.current_seq}/{len(m)} {s.mission_state:<11} {pos} | mission v{s.mission_versions[0]} "
        f"({len(m)}) fence {len(v.mission(FENCE))} rally {len(v.mission(RALLY))}"
        + (f" | {bad} bad messages" if bad else "")
    )


def run_sitl(args) -> int:
    from ..sim.faults import parse_fault
    from ..sim.vehicle import SimVehicle

    fault = parse_fault(args.fail, "--fail")
    home = _parse_home(args.home)
    check_positive("--speedup", args.speedup)
    stop = threading.Event()

    def on_signal(signum, frame):
        stop.set()

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    vehicle = SimVehicle(
        args.listen,
        flavour=args.flavour,
        vehicle=args.vehicle,
        fault=fault,
        speedup=args.speedup,
        home=home,
        readiness=not args.no_readiness,
    )
    try:
        vehicle.start()
        print(
            f"mavplan sitl: {vehicle.ap.name} ({args.flavour} {vehicle.kind.value}), system 1 component 1, "
            f"on {args.listen} "
            f"(ground stations: {vehicle.connect_string}); failure mode {fault.value}; "
            f"speedup {args.speedup:g}",
            flush=True,
        )
        last_key, next_line = None, 0.0
        while not stop.is_set():
            if not vehicle.running:
                why = f"{type(vehicle.error).__name__}: {vehicle.error}" if vehicle.error else "its thread ended"
                print(f"mavplan sitl: error: the vehicle stopped ({why})", file=sys.stderr, flush=True)
                return 1
            s = vehicle.state()
            key = (s.mode, s.armed, s.current_seq, s.mission_state, s.mission_versions)
            now = time.monotonic()
            if key != last_key or now >= next_line:
                print(_status_line(vehicle, s), flush=True)
                last_key, next_line = key, now + 1.0
            stop.wait(0.1)
        print("mavplan sitl: stopped", flush=True)
        return 0
    finally:
        vehicle.stop()
        for s, h in old.items():
            signal.signal(s, h)


def register(sub) -> None:
    from ..sim.faults import fault_names

    p = sub.add_parser(
        "sitl",
        help="run the simulated vehicle (ArduCopter, ArduPlane, PX4 copter or plane) until Ctrl-C",
        description="A simulated autopilot that behaves as ArduPilot or PX4 does on its SITL "
        "(docs/link.md): mission protocol, arming, modes, telemetry, kinematic flight; failure "
        "modes for testing ground stations. Failure modes: " + ", ".join(fault_names()),
    )
    p.add_argument(
        "--listen",
        default=DEFAULT_LISTEN,
        metavar="STR",
        help="udpin:HOST:PORT (default %(default)s), udpout:HOST:PORT or tcpin:HOST:PORT",
    )
    p.add_argument(
        "--flavour",
        choices=LAYOUT_NAMES,
        default="ardupilot",
        help="autopilot to act as (HEARTBEAT autopilot field, home item, mode numbers)",
    )
    p.add_argument(
        "--vehicle",
        choices=("copter", "plane"),
        default=None,
        help="kind of vehicle (HEARTBEAT type, modes, what it stores); default plane for ardupilot, copter for px4",
    )
    p.add_argument(
        "--no-readiness",
        action="store_true",
        help="ready, homed and armable at once (default: the autopilot's measured boot delays, in simulated time)",
    )
    p.add_argument("--fail", default=None, metavar="MODE", help="failure mode of the mission protocol")
    p.add_argument("--speedup", type=float, default=1.0, metavar="X", help="time acceleration (default 1)")
    p.add_argument(
        "--home",
        default=None,
        metavar="LAT,LON,ALT",
        help="home position (deg, deg, m AMSL); default: the first mission's home",
    )
    p.set_defaults(func=run_sitl)
