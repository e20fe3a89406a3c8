"""Text reports of a plan: the planned route leg by leg (from, to, length, heading, time at the
route's speed, S of the leg and cumulative S), its totals beside the initial (step 1) route's,
and the survivability-length front of ``mavplan plan --pareto``.

Units: km and ENU in the planner's frame; heading in degrees clockwise from the local north
(the tangent plane's y axis at the scenario's origin); time in seconds at ``speed_m_s``.
"""

from __future__ import annotations

import math

import numpy as np

from .results import PlanResult, RouteEval


def format_survivability(s: float) -> str:
    """S with 4 decimals from 0.1 up (the paper's tables), else 4 significant digits, so that
    small values stay apart: 0.2110, 0.05000, 9.000e-37, 0.0000 only for 0.

    >>> [format_survivability(v) for v in (1.0, 0.21104, 0.05, 0.0012345, 9e-37, 0.0)]
    ['1.0000', '0.2110', '0.05000', '0.001234', '9.000e-37', '0.0000']
    """
    s = float(s)
    if s >= 0.1 or s == 0.0 or s != s:
        return f"{s:.4f}"
    return f"{s:#.4g}"


def format_duration(seconds: float | None) -> str:
    """h:mm:ss, or ``-`` when unknown (no speed).

    >>> [format_duration(v) for v in (59.6, 3725.0, None)]
    ['0:01:00', '1:02:05', '-']
    """
    if seconds is None or not math.isfinite(seconds):
        return "-"
    s = int(round(seconds))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"


def flight_time_s(length_km: float, speed_m_s: float | None) -> float | None:
    """Seconds to fly ``length_km`` at ``speed_m_s``; None without a speed."""
    return None if not speed_m_s else float(length_km) * 1000.0 / float(speed_m_s)


def heading_deg(d_km) -> np.ndarray:
    """Headings (degrees clockwise from north, 0 <= h < 360) of ENU steps ``d_km`` (n, 2).

    >>> heading_deg([[0, 1], [1, 0], [0, -1], [-1, 0]]).tolist()
    [0.0, 90.0, 180.0, 270.0]
    """
    d = np.asarray(d_km, dtype=float).reshape(-1, 2)
    return np.degrees(np.arctan2(d[:, 0], d[:, 1])) % 360.0


def legs(route: RouteEval, speed_m_s: float | None = None) -> list[dict]:
    """The legs of ``route``: ``from_km``, ``to_km``, ``length_km``, ``heading_deg``,
    ``time_s`` (None without a speed), ``survivability`` (the leg's) and
    ``cumulative_survivability`` (the product so far: the last one is the route's S)."""
    P = route.waypoints_km
    d = np.diff(P, axis=0)
    lengths = np.hypot(d[:, 0], d[:, 1])
    cum = np.exp(np.cumsum(np.log(np.maximum(route.segments, 1e-300))))
    return [
        {
            "from_km": P[i].tolist(),
            "to_km": P[i + 1].tolist(),
            "length_km": float(lengths[i]),
            "heading_deg": float(h),
            "time_s": flight_time_s(lengths[i], speed_m_s),
            "survivability": float(route.segments[i]),
            "cumulative_survivability": float(cum[i]),
        }
        for i, h in enumerate(heading_deg(d))
    ]


def _j(s: float) -> str:
    return f"{-math.log(s):.4f}" if s > 0 else "inf"


def plan_table(r: PlanResult, speed_m_s: float | None = None) -> str:
    """The planned route leg by leg, then its totals beside the initial route's, waypoints,
    starts, sweeps and times; the range limit and the weight that met it when one was set."""
    head = [
        f"scenario {r.scenario}: method {r.method}"
        f"{f' ({r.search} search)' if r.method == 'vvco' else ''}{', paper procedure' if r.paper else ''}",
        f"waypoints (start and goal included): {len(r.initial.waypoints_km)} initial, "
        f"{len(r.optimized.waypoints_km)} planned ({r.pruned} pruned); sweeps {r.sweeps}; "
        f"step 1 routes {r.starts}, planned through {r.refined}; "
        f"moves taken {r.rescans} drop-and-rescan, {r.hops} basin hops",
        f"time: roadmap {r.timing_s['roadmap'] * 1e3:.1f} ms, optimise {r.timing_s['optimize'] * 1e3:.1f} ms, "
        f"total {r.timing_s['total'] * 1e3:.1f} ms",
    ]
    if r.length_limit_km is not None:
        head.append(
            f"range limit {r.length_limit_km:.3f} km: planned within it at length weight {r.length_weight:.4g}/km"
        )
    elif r.length_weight:
        head.append(f"length weight {r.length_weight:.4g}/km")
    rows = [
        f"{'Leg':>4}  {'From (km)':>17}  {'To (km)':>17}  {'Length km':>9}  {'Heading':>7}  {'Time':>8}"
        f"  {'S leg':>10}  {'S cum.':>10}"
    ]
    for i, g in enumerate(legs(r.optimized, speed_m_s), 1):
        fx, fy = g["from_km"]
        tx, ty = g["to_km"]
        rows.append(
            f"{i:>4}  {f'({fx:.2f}, {fy:.2f})':>17}  {f'({tx:.2f}, {ty:.2f})':>17}  {g['length_km']:>9.2f}"
            f"  {g['heading_deg']:>6.1f}°  {format_duration(g['time_s']):>8}"
            f"  {format_survivability(g['survivability']):>10}"
            f"  {format_survivability(g['cumulative_survivability']):>10}"
        )
    a, b = r.optimized, r.initial
    tot = [
        f"{'Totals':<12}{'planned':>12}{'initial':>12}",
        f"{'length km':<12}{a.length_km:>12.2f}{b.length_km:>12.2f}",
        f"{'time':<12}{format_duration(flight_time_s(a.length_km, speed_m_s)):>12}"
        f"{format_duration(flight_time_s(b.length_km, speed_m_s)):>12}",
        f"{'S':<12}{format_survivability(a.survivability):>12}{format_survivability(b.survivability):>12}",
        f"{'-ln S':<12}{_j(a.survivability):>12}{_j(b.survivability):>12}",
        f"{'legs':<12}{len(a.segments):>12}{len(b.segments):>12}",
    ]
    return "\n".join(head + [""] + rows + [""] + tot)


def pareto_table(front: list[PlanResult], speed_m_s: float | None = None, length_limit_km: float | None = None) -> str:
    """The routes of the survivability-length front, most survivable first: length, time, S,
    -ln S, what each km less costs in S against the route before, waypoints, the weight."""
    rows = [
        f"{'Route':>5}  {'Length km':>9}  {'Time':>8}  {'S':>10}  {'-ln S':>8}  {'dS/dkm':>9}  {'Waypoints':>9}"
        f"  {'Weight/km':>9}{'  Limit' if length_limit_km is not None else ''}"
    ]
    prev = None
    for i, r in enumerate(front, 1):
        L, S = r.optimized.length_km, r.optimized.survivability
        rate = "-" if prev is None else f"{(prev[1] - S) / max(prev[0] - L, 1e-12):.5f}"
        ok = "" if length_limit_km is None else ("  within" if L <= length_limit_km else "  over")
        rows.append(
            f"{i:>5}  {L:>9.2f}  {format_duration(flight_time_s(L, speed_m_s)):>8}  {format_survivability(S):>10}"
            f"  {_j(S):>8}  {rate:>9}  {len(r.optimized.waypoints_km):>9}  {r.length_weight:>9.4g}{ok}"
        )
        prev = (L, S)
    return "\n".join(rows)
