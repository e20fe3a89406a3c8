"""``--threats-from FILE`` and ``--fence-pk LEVEL``, for every command that takes threats from a file
(:mod:`mavplan.threats.fromfile`)."""

from __future__ import annotations

from ..planning.threat_model import DEFAULT_FENCE_PK


def add_threats_from(p, required: bool = True) -> None:
    p.add_argument(
        "--threats-from",
        metavar="FILE",
        required=required,
        help="the threats: a scenario (.toml, .json) or a fence (the exclusion circles and polygons of a .plan "
        "geofence, the FENCE items of a .waypoints, the threat circles of a .geojson)",
    )
    p.add_argument(
        "--fence-pk",
        type=float,
        default=DEFAULT_FENCE_PK,
        metavar="LEVEL",
        help=f"the kill probability on a fence circle's edge (default {DEFAULT_FENCE_PK:g}); its centre's is 1",
    )


def mission_origin(mission):
    """The home of a mission (file layout) as an origin, or None when it has no position."""
    from ..planning.scenario import Origin

    h = mission[0] if len(mission) else None
    if h is None or not h.is_global or not (h.x or h.y):
        return None
    return Origin(h.lat_deg, h.lon_deg, 0.0)


def load_threats(args, origin=None):
    """The ThreatSet of ``--threats-from`` (fence threats in the frame of ``origin``)."""
    from ..threats.fromfile import load_threat_set

    return load_threat_set(args.threats_from, args.fence_pk, origin=origin)
