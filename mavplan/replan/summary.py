"""The summary of a flight (the ``summary`` event, ``docs/fly.md``): the flown track scored
against the final threat set, the replans and their latencies, and the links' counters (threat
feed, signing, dropped messages, handler errors, failed links)."""

from __future__ import annotations

import numpy as np

from ..mavlink.signing import guard_of
from ..planning.survivability import path_survivability
from .track import field_of, flown_km, simplify_km, track_survivability


def _percentile(xs, q):
    return float(np.percentile(np.asarray(xs, dtype=float), q)) if xs else None


def summary_fields(r, reason: str, threats) -> tuple[dict, np.ndarray]:
    """The summary event's fields for :class:`~.loop.Replanner` ``r`` ending for ``reason``,
    scored against ``threats``; and the flown track (km), ending at the goal when reached
    (:func:`~.track.flown_km`)."""
    s = r.scenario
    fld = field_of(threats)
    track = flown_km(r.inbox.track, s.origin, s.route.goal_km if r.goal_reached else None)
    legs = simplify_km(track, r.track_tol_km)
    flown = track_survivability(legs, fld, r.worst, r.track_tol_km)
    init_s = path_survivability(r._initial_route, fld, r.worst)[0] if r._initial_route is not None else None
    g = guard_of(r.link.conn)
    tl = r.threat_link
    tc = tl.signing_counters if tl is not None else None
    fields = dict(
        goal_reached=r.goal_reached,
        reason=reason,
        flown_survivability=flown,
        initial_route_survivability=init_s,
        threats_final=len(threats),
        track_points=len(track),
        track_legs=len(legs) - 1,
        track_km=np.round(legs, 4),  # the points scored
        replans=r.replans,
        replans_uploaded=len(r.latencies),
        uploads=r.uploads,
        upload_failures=r.upload_failures,
        inconsistent_s={"total": r.writer.inconsistent_total_s, "max": r.writer.inconsistent_max_s},
        latency_s={
            "median": _percentile(r.latencies, 50),
            "p95": _percentile(r.latencies, 95),
            "max": max(r.latencies) if r.latencies else None,
            "n": len(r.latencies),
        },
        feed=r.feed.stats.as_dict(),
        signing={"vehicle": g.counters.as_dict() if g else None, "threats": tc.as_dict() if tc else None},
        dropped={"vehicle": r.inbox.dropped, "threats": tl.dropped if tl is not None else 0},
        handler_errors=handler_errors(r),
        link_failed=list(r.health.failures),
    )
    return fields, track


def handler_errors(r) -> dict:
    """The exceptions of message handlers caught on each link (:mod:`mavplan.mavlink.handler_errors`):
    ``vehicle`` (the vehicle link, read by the replanner), ``threats`` (the threats link's
    thread), ``embedded_vehicle`` (the embedded simulated vehicle's thread); None where there is none."""
    workers = r.health.workers
    return {
        "vehicle": r.link.errors.as_dict(),
        "threats": workers["threats"].handler_errors.as_dict() if "threats" in workers else None,
        "embedded_vehicle": workers["vehicle"].handler_errors.as_dict() if "vehicle" in workers else None,
    }
