"""How survivable an existing mission is against a threat set (``mavplan score``).

The mission's route (:func:`mavplan.mission.legs.mission_route`) in the threat set's ENU frame,
each leg's J = -ln S by the planner's own function
(:func:`mavplan.planning.survivability.path_segment_costs`), so that a mission scores exactly
what the planner reports for the same polyline. For each leg also the threat that dominates it
(the largest single-threat J, ``-ln(1 - Pk(d))`` with d the leg's closest approach to it) and
that closest approach. Units: km, ENU.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..mission.legs import MissionRoute, mission_route
from ..planning.scenario import Area, Route, Scenario
from ..planning.scenario_fields import check_area_in_plane
from ..planning.survivability import ThreatField, path_segment_costs
from ..threats.fromfile import ThreatSet

#: The planning area around threats and route: this fraction of its longer side on each side, at least 1 km.
AREA_MARGIN = 0.1


@dataclass(frozen=True)
class Leg:
    from_seq: int
    to_seq: int
    length_km: float
    cost: float  # J = -ln S of the leg
    threat: int | None  # index in the threat set of the threat that dominates it
    threat_id: int | None
    closest_km: float | None
    cumulative_s: float

    @property
    def survivability(self) -> float:
        return math.exp(-self.cost)

    def to_dict(self) -> dict:
        return {
            "from_seq": self.from_seq,
            "to_seq": self.to_seq,
            "length_km": self.length_km,
            "survivability": self.survivability,
            "ln_survivability": -self.cost,
            "threat": self.threat,
            "threat_id": self.threat_id,
            "closest_approach_km": self.closest_km,
            "cumulative_survivability": self.cumulative_s,
        }


@dataclass(frozen=True)
class Score:
    route: MissionRoute
    legs: tuple[Leg, ...]
    cost: float
    threats: ThreatSet

    @property
    def survivability(self) -> float:
        return math.exp(-self.cost)

    @property
    def length_km(self) -> float:
        return float(sum(leg.length_km for leg in self.legs))

    def to_dict(self) -> dict:
        o = self.threats.origin
        return {
            "survivability": self.survivability,
            "ln_survivability": -self.cost,
            "length_km": self.length_km,
            "legs": [leg.to_dict() for leg in self.legs],
            "skipped": [{"seq": s, "command": c, "reason": r} for s, c, r in self.route.skipped],
            "threats": len(self.threats.threats),
            "threats_from": self.threats.source,
            "origin": {"lat_deg": o.lat_deg, "lon_deg": o.lon_deg, "alt_m": o.alt_m},
        }


def field_of(ts: ThreatSet) -> ThreatField:
    t = ts.threats
    return ThreatField.from_arrays([(x.x_km, x.y_km) for x in t], [x.sigma_km for x in t], [x.pk_max for x in t])


def dominating(a_km, b_km, field: ThreatField) -> tuple[np.ndarray, np.ndarray]:
    """For each segment a[k] -> b[k]: the index of the threat with the largest single J and the
    segment's closest approach (km) to it (-1 and nan without threats)."""
    a, b = np.asarray(a_km, dtype=float).reshape(-1, 2), np.asarray(b_km, dtype=float).reshape(-1, 2)
    if len(field) == 0:
        return np.full(len(a), -1), np.full(len(a), np.nan)
    c = field.xy_km
    ab = (b - a)[:, None, :]
    ac = c[None, :, :] - a[:, None, :]
    L2 = np.maximum((ab**2).sum(2), 1e-30)
    t = np.clip((ac * ab).sum(2) / L2, 0.0, 1.0)
    d = np.sqrt(((ac - t[..., None] * ab) ** 2).sum(2))
    pk = np.minimum(field.pk_max[None, :] * np.exp(-field.kappa[None, :] * d**2), 1.0 - 1e-12)
    j = -np.log1p(-pk)
    k = j.argmax(1)
    return k, d[np.arange(len(a)), k]


def score_route(route: MissionRoute, ts: ThreatSet, worst: bool = False) -> Score:
    """The :class:`Score` of ``route`` (points in ``ts``'s ENU frame) against ``ts``."""
    field = field_of(ts)
    p = route.points_km
    J = path_segment_costs(p, field, worst)
    k, d = dominating(p[:-1], p[1:], field)
    lengths = np.hypot(*np.diff(p, axis=0).T)
    cum = np.exp(-np.cumsum(J))
    legs = []
    for i in range(len(J)):
        idx = int(k[i]) if k[i] >= 0 else None
        legs.append(
            Leg(
                from_seq=int(route.seqs[i]),
                to_seq=int(route.seqs[i + 1]),
                length_km=float(lengths[i]),
                cost=float(J[i]),
                threat=idx,
                threat_id=ts.threats[idx].id if idx is not None else None,
                closest_km=float(d[i]) if idx is not None else None,
                cumulative_s=float(cum[i]),
            )
        )
    return Score(route, tuple(legs), float(J.sum()), ts)


def score_mission(mission, ts: ThreatSet) -> Score:
    """Score a mission (file layout) against ``ts``, in ``ts``'s frame."""
    return score_route(mission_route(mission, ts.origin), ts, ts.worst)


def area_for(ts: ThreatSet, points_km) -> Area:
    """The planning area: the threats' fence circles and the points, plus :data:`AREA_MARGIN`."""
    lo, hi = ts.bounds_km()
    p = np.asarray(points_km, dtype=float).reshape(-1, 2)
    lo, hi = np.minimum(lo, p.min(0)), np.maximum(hi, p.max(0))
    m = max(1.0, AREA_MARGIN * float((hi - lo).max()))
    lo, hi = lo - m, hi + m
    check_area_in_plane((float(lo[0]), float(hi[0])), (float(lo[1]), float(hi[1])))
    return Area((float(lo[0]), float(hi[0])), (float(lo[1]), float(hi[1])))


def scenario_for(
    ts: ThreatSet, start_km, goal_km, altitude_m: float = 100.0, name: str = "mission", **route
) -> Scenario:
    """A scenario of the threat set with the area of :func:`area_for` round start and goal."""
    area = area_for(ts, np.array([start_km, goal_km], dtype=float))
    r = Route((float(start_km[0]), float(start_km[1])), (float(goal_km[0]), float(goal_km[1])), altitude_m, **route)
    return Scenario(name, ts.origin, area, r, ts.threats, "worst" if ts.worst else "independent")


def score_table(sc: Score) -> str:
    """The leg-by-leg table of ``mavplan score``."""
    rows = [("from", "to", "length_km", "S_leg", "threat", "closest_km", "S_cum")]
    for leg in sc.legs:
        name = (
            "-"
            if leg.threat is None
            else f"#{leg.threat}" + (f" (id {leg.threat_id})" if leg.threat_id is not None else "")
        )
        rows.append(
            (
                str(leg.from_seq),
                str(leg.to_seq),
                f"{leg.length_km:.3f}",
                f"{leg.survivability:.6f}",
                name,
                "-" if leg.closest_km is None else f"{leg.closest_km:.3f}",
                f"{leg.cumulative_s:.6f}",
            )
        )
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(c.rjust(w) for c, w in zip(r, widths)) for r in rows]
    lines.append(
        f"total: S = {sc.survivability:.6g} (ln S = {-sc.cost:.6g}), {sc.length_km:.3f} km, "
        f"{len(sc.legs)} legs, {len(sc.threats.threats)} threats"
    )
    for seq, cmd, why in sc.route.skipped:
        lines.append(f"skipped: item {seq} {cmd}: {why}")
    return "\n".join(lines)
