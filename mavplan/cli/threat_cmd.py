"""``mavplan threat --connect STR add|update|remove|clear``: send one THREAT message (the mavplan
dialect) to a planner, e.g. to ``mavplan fly --threats udpin:127.0.0.1:14551`` from a second
terminal. Signed with ``--signing-key FILE`` or ``$MAVPLAN_SIGNING_KEY`` when set.

It first sends a GCS HEARTBEAT (so a ``udpin`` planner learns where to answer) and waits up to
``--wait`` seconds for the planner's HEARTBEAT; none is an error (exit 1) unless ``--wait 0``,
and so are HEARTBEATs that fail the signature check (the planner signs with another key, or
not at all) and signed HEARTBEATs when we have no key (the planner would refuse an unsigned
THREAT). Exit codes: 0 sent; 1 no planner answered, or the signing does not match; 2 bad input.
"""

from __future__ import annotations

import math
import time

from ..errors import InputError, MavplanError

FLOAT32_MAX = 3.4028234663852886e38


def register(sub) -> None:
    p = sub.add_parser(
        "threat",
        help="send a THREAT message (add, update, remove, clear) to a planner",
        description="Send one THREAT message of the mavplan dialect, e.g. to the --threats link of `mavplan fly`.",
    )
    p.add_argument(
        "--connect", required=True, metavar="STR", help="where the planner listens, e.g. udpout:127.0.0.1:14551"
    )
    p.add_argument("--signing-key", metavar="FILE", help="signing key file; default $MAVPLAN_SIGNING_KEY")
    p.add_argument("--sysid", type=int, default=255, help="our MAVLink system id (default 255, a GCS)")
    p.add_argument(
        "--target-system",
        type=int,
        default=0,
        help="THREAT.target_system: 0 (any planner, the default) or the planner's system id "
        "on that link (1 on `mavplan fly --threats`)",
    )
    p.add_argument(
        "--wait",
        type=float,
        default=3.0,
        metavar="S",
        help="seconds to wait for the planner's HEARTBEAT first (0: send without waiting)",
    )
    p.add_argument(
        "--repeat",
        type=int,
        default=1,
        metavar="N",
        help="send the message N times, 0.1 s apart, against loss on the way (default 1; "
        "the repeats carry the same time_usec, so they change nothing more)",
    )
    acts = p.add_subparsers(dest="action", metavar="ACTION", required=True)
    for name in ("add", "update"):
        a = acts.add_parser(name, help=f"{name} a threat")
        a.add_argument("--id", type=int, required=True, help="threat id (0 .. 4294967295)")
        a.add_argument("--lat", type=float, required=True, help="latitude, degrees WGS84")
        a.add_argument("--lon", type=float, required=True, help="longitude, degrees WGS84")
        a.add_argument("--sigma-m", type=float, required=True, help="threat size sigma, m (> 0)")
        a.add_argument("--pk-max", type=float, default=1.0, help="peak kill probability, (0, 1] (default 1)")
    r = acts.add_parser("remove", help="remove a threat")
    r.add_argument("--id", type=int, required=True, help="threat id")
    acts.add_parser("clear", help="remove every threat, the scenario's included")
    p.set_defaults(func=run)


def _check(args) -> None:
    if hasattr(args, "id") and not 0 <= args.id <= 0xFFFFFFFF:
        raise InputError("--id", args.id, "must be in 0 .. 4294967295")
    if not 1 <= args.sysid <= 255:
        raise InputError("--sysid", args.sysid, "must be in 1 .. 255")
    if not 0 <= args.target_system <= 255:
        raise InputError("--target-system", args.target_system, "must be in 0 .. 255")
    if not 1 <= args.repeat <= 100:
        raise InputError("--repeat", args.repeat, "must be in 1 .. 100")
    if not (math.isfinite(args.wait) and args.wait >= 0):
        raise InputError("--wait", args.wait, "must be a number >= 0")
    if args.action in ("add", "update"):
        if not (math.isfinite(args.lat) and -90 <= args.lat <= 90):
            raise InputError("--lat", args.lat, "must be within [-90, 90] degrees")
        if not (math.isfinite(args.lon) and -180 <= args.lon <= 180):
            raise InputError("--lon", args.lon, "must be within [-180, 180] degrees")
        if not (math.isfinite(args.sigma_m) and 0 < args.sigma_m <= FLOAT32_MAX):
            raise InputError("--sigma-m", args.sigma_m, "must be a finite number > 0 that THREAT.sigma (float32) holds")
        if not (math.isfinite(args.pk_max) and 0 < args.pk_max <= 1):
            raise InputError("--pk-max", args.pk_max, "must be in (0, 1]")


def _wait_planner(conn, args, signing: bool) -> None:
    """The planner's HEARTBEAT, or MavplanError (exit 1) saying why none came: none at all, or
    HEARTBEATs that failed the signature check (another key), or signed ones while we have no
    key (the planner refuses unsigned THREATs)."""
    from ..mavlink.connection import wait_autopilot
    from ..mavlink.signing import guard_of

    hb = wait_autopilot(conn, args.wait)
    if hb is None:
        guard = guard_of(conn)
        refused = [r for r in guard.recent if r.msg_id == 0] if guard is not None else []  # HEARTBEAT is id 0
        if refused and refused[-1].reason == "unsigned":
            raise MavplanError(
                f"HEARTBEATs came on {args.connect} unsigned, and a signed link refuses them: the planner does "
                "not sign (give it the same key, or send without one)"
            )
        if refused:
            raise MavplanError(
                f"HEARTBEATs came on {args.connect} but failed the signature check ({refused[-1].reason}): "
                "the planner signs with another key (check --signing-key / MAVPLAN_SIGNING_KEY)"
            )
        raise MavplanError(f"no HEARTBEAT from a planner on {args.connect} within {args.wait:g} s")
    buf = bytes(hb.get_msgbuf())
    if not signing and len(buf) > 2 and buf[0] == 0xFD and buf[2] & 0x01:  # MAVLINK_IFLAG_SIGNED
        raise MavplanError(
            f"the planner on {args.connect} signs its messages and would refuse an unsigned THREAT: nothing "
            "sent; give its key with --signing-key FILE or MAVPLAN_SIGNING_KEY"
        )


def run(args) -> int:
    from ..mavlink import dialect
    from ..mavlink.connection import open_mavfile, parse_connection
    from ..mavlink.signing import load_key, setup_signing

    _check(args)
    endpoint = parse_connection(args.connect, "--connect")
    key = load_key(args.signing_key)
    conn = open_mavfile(endpoint, source_system=args.sysid, source_component=190, dialect=dialect.load())
    try:
        if key is not None:
            setup_signing(conn, key)
        if args.wait > 0:
            _wait_planner(conn, args, key is not None)
        action = {
            "add": dialect.THREAT_ADD,
            "update": dialect.THREAT_UPDATE,
            "remove": dialect.THREAT_REMOVE,
            "clear": dialect.THREAT_CLEAR_ALL,
        }[args.action]
        tid = getattr(args, "id", 0)
        if args.action in ("add", "update"):
            lat, lon, sigma, pk = round(args.lat * 1e7), round(args.lon * 1e7), args.sigma_m, args.pk_max
        else:
            lat = lon = 0
            sigma = pk = 0.0
        stamp = int(time.time() * 1e6)
        for i in range(args.repeat):
            if i:
                time.sleep(0.1)
            conn.mav.threat_send(stamp, args.target_system, 0, tid, action, lat, lon, sigma, pk)
    finally:
        conn.close()
    what = f"{args.action} id {tid}" if args.action != "clear" else "clear"
    times = f" {args.repeat} times" if args.repeat > 1 else ""
    print(f"sent THREAT {what}{times} to {args.connect}" + (" (signed)" if key is not None else ""))
    return 0
