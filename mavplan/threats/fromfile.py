"""A threat set from a file (``--threats-from FILE``): a scenario TOML/JSON, or the fence of a
ground station's file (a QGC ``.plan`` geofence, the FENCE items of a ``.waypoints`` such as
MAVProxy's ``fence save`` writes, the threat circles and fence polygons of a ``.geojson``).

The files are read by their own readers (:mod:`mavplan.planning.scenario`,
:mod:`mavplan.missionfiles`); this module only turns what they hold into threats
(``docs/existing-missions.md``, "Threats from a fence"):

* an **exclusion circle** is a threat at its centre with ``pk_max = 1`` and the sigma whose
  kill probability falls to the fence level on the circle,
  ``sigma_km = sigma_from_exclusion_radius_km(radius_km, 1.0, level)``: the mapping the
  replanner uses for FENCE uploads (:meth:`mavplan.threats.intake.ThreatValidator.fence_items`),
  with the level settable (``--fence-pk``, default 0.05). A circle mavplan exported itself
  (it carries ``sigma_km`` and ``pk_max`` and its radius is that threat's circle at 0.05, within
  1 m + 0.1 %) is that threat again, exactly;
* an **exclusion polygon** is covered by circles, each mapped as above: its bounding box (in the
  ENU frame) is cut into at most 8 x 8 equal cells, about square (side the box's shorter side,
  at least an eighth of the longer one), and every cell that meets the polygon gets the circle
  through its corners. The circles cover the polygon, so the kill probability is at least the
  level everywhere inside it; a square polygon is one circle, its circumcircle;
* inclusion zones and rally points are not threats and are left out (counted in ``notes``).

Bad input is an :class:`mavplan.errors.InputError` (exit 2) naming the file and the zone: a fence
with no exclusion zone, a polygon that does not close (fewer than 3 vertices, no area, or a
run of FENCE vertex items shorter or longer than the count its items give), a circle of
radius 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from ..errors import InputError
from ..geo import geodetic_to_enu_km
from ..missionfiles import SUFFIXES, read_mission_file
from ..planning.scenario import Origin, Threat, load_scenario
from ..planning.scenario_fields import MAX_PLANE_RADIUS_KM
from ..planning.threat_model import DEFAULT_FENCE_PK, exclusion_radius_km, sigma_from_exclusion_radius_km
from .intake import FENCE_PK_MAX

SCENARIO_SUFFIXES = (".toml", ".json")
#: Cells of a polygon's cover along its bounding box's longer side, at most.
POLYGON_CELLS = 8

_CIRCLE_CMDS = {mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION: False, mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION: True}
_VERTEX_CMDS = {
    mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION: False,
    mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION: True,
}


@dataclass(frozen=True)
class ThreatSet:
    """Threats in km of the ENU frame of ``origin``; ``source`` the file, ``notes`` what was
    read and how (one line each, for the operator)."""

    origin: Origin
    threats: tuple[Threat, ...]
    source: str
    notes: tuple[str, ...] = ()
    worst: bool = False  # the scenario's aggregation is "worst"

    def bounds_km(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) corners of the threats' sites grown by their fence circles (km)."""
        xy = np.array([(t.x_km, t.y_km) for t in self.threats], dtype=float).reshape(-1, 2)
        r = np.array([float(exclusion_radius_km(t.sigma_km, t.pk_max)) for t in self.threats]).reshape(-1, 1)
        return (xy - r).min(0), (xy + r).max(0)


def fence_circle_threat(x_km: float, y_km: float, radius_km: float, level: float, tid=None) -> Threat:
    """The threat of an exclusion circle: pk_max 1, Pk = ``level`` on the circle (the replanner's mapping)."""
    sigma = float(sigma_from_exclusion_radius_km(radius_km, FENCE_PK_MAX, level))
    return Threat(float(x_km), float(y_km), sigma, FENCE_PK_MAX, tid)


def check_level(level: float, option: str = "--fence-pk") -> float:
    """The fence level: a kill probability in (0, 1)."""
    if not (isinstance(level, (int, float)) and math.isfinite(level) and 0.0 < level < FENCE_PK_MAX):
        raise InputError(option, level, "must be a kill probability > 0 and < 1")
    return float(level)


def load_threat_set(path: str | Path, level: float = DEFAULT_FENCE_PK, origin=None) -> ThreatSet:
    """The threats of ``path`` (see the module doc). A scenario's threats keep its origin; a
    fence's are placed in the ENU frame of ``origin`` (default: the file's home, else its first
    zone)."""
    level = check_level(level)
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix in SCENARIO_SUFFIXES:
        sc = load_scenario(p)
        if not sc.threats:
            raise InputError(f"{p}: threats", None, "the scenario has no threats")
        notes = (f"{len(sc.threats)} threats of scenario {sc.name!r}",)
        return ThreatSet(sc.origin, sc.threats, str(p), notes, sc.aggregation == "worst")
    if suffix not in SUFFIXES:
        raise InputError(
            "--threats-from",
            str(p),
            f"unknown suffix {suffix or '(none)'!r}: use {', '.join(SCENARIO_SUFFIXES + SUFFIXES)}",
        )
    mf = read_mission_file(p)
    circles, polygons, inclusion = _zones(mf, str(p))
    if not circles and not polygons:
        raise InputError(
            f"{p}: fence",
            None,
            "holds no exclusion zones (exclusion circles or polygons)"
            + (f"; its {inclusion} inclusion zones are not threats" if inclusion else ""),
        )
    if origin is None:
        home = mf.mission[0] if len(mf.mission) else None
        if home is not None and home.is_global and (home.x or home.y):
            origin = Origin(home.lat_deg, home.lon_deg, float(home.z) if math.isfinite(home.z) else 0.0)
        else:
            first = circles[0][1] if circles else polygons[0][1][0]
            origin = Origin(first[0], first[1], 0.0)
    threats: list[Threat] = []
    for where, (lat, lon), radius_m, meta in circles:
        x, y = geodetic_to_enu_km(lat, lon, origin)
        _check_reach(where, x, y)
        sigma, pk, tid = meta
        if sigma is not None and pk is not None and 0 < pk <= 1 and sigma > 0 and _is_export(radius_m, sigma, pk):
            threats.append(Threat(float(x), float(y), float(sigma), float(pk), tid))
        else:
            threats.append(fence_circle_threat(x, y, radius_m / 1000.0, level, tid))
    n_poly_circles = 0
    for where, verts in polygons:
        lat = np.array([v[0] for v in verts])
        lon = np.array([v[1] for v in verts])
        e, n = geodetic_to_enu_km(lat, lon, origin)
        ring = np.column_stack([np.atleast_1d(e), np.atleast_1d(n)])
        for x, y in ring:
            _check_reach(where, x, y)
        cover = polygon_cover_km(ring, where)
        n_poly_circles += len(cover)
        threats.extend(fence_circle_threat(cx, cy, r, level) for cx, cy, r in cover)
    notes = [
        f"{len(circles)} exclusion circles, {len(polygons)} exclusion polygons"
        + (f" (covered by {n_poly_circles} circles)" if polygons else "")
        + f" -> {len(threats)} threats, Pk {level:g} on each circle",
    ]
    if inclusion:
        notes.append(f"{inclusion} inclusion zones left out (not threats)")
    return ThreatSet(origin, tuple(threats), str(p), tuple(notes))


def _is_export(radius_m: float, sigma_km: float, pk_max: float) -> bool:
    """True when the circle is mavplan's export of that threat (at DEFAULT_FENCE_PK)."""
    r = float(exclusion_radius_km(sigma_km, pk_max, DEFAULT_FENCE_PK)) * 1000.0
    return abs(r - radius_m) <= 1.0 + 1e-3 * r


def _check_reach(where: str, x: float, y: float) -> None:
    d = math.hypot(x, y)
    if d > MAX_PLANE_RADIUS_KM:
        raise InputError(
            where, None, f"lies {d:.0f} km from the origin; threats are used within {MAX_PLANE_RADIUS_KM:g} km of it"
        )


def _zones(mf, source: str):
    """(circles, polygons, inclusion count) of a mission file: circles as (where, (lat, lon),
    radius_m, (sigma_km, pk_max, id)), polygons as (where, [(lat, lon), ...])."""
    circles, polygons, inclusion = [], [], 0
    for i, c in enumerate(mf.circles):
        where = f"{source}: fence circle {i}"
        if c.inclusion:
            inclusion += 1
            continue
        if not c.radius_m > 0:
            raise InputError(f"{where}.radius", c.radius_m, "an exclusion circle needs a radius > 0 m")
        circles.append((where, (c.lat_deg, c.lon_deg), float(c.radius_m), (c.sigma_km, c.pk_max, c.threat_id)))
    for i, poly in enumerate(mf.polygons):
        if poly.inclusion:
            inclusion += 1
            continue
        polygons.append((f"{source}: fence polygon {i}", list(poly.vertices_deg)))
    # FENCE items among a .waypoints file's items (MAVProxy's `fence save` writes them so)
    items = list(mf.mission.items)
    k = 0
    while k < len(items):
        it = items[k]
        where = f"{source}: item {it.seq}"
        if it.command in _CIRCLE_CMDS:
            if _CIRCLE_CMDS[it.command]:
                inclusion += 1
            else:
                if not (math.isfinite(it.param1) and it.param1 > 0):
                    raise InputError(f"{where}.param1", it.param1, "an exclusion circle needs a radius > 0 m")
                circles.append((where, (it.lat_deg, it.lon_deg), float(it.param1), (None, None, None)))
            k += 1
            continue
        if it.command in _VERTEX_CMDS:
            count = it.param1
            run = k
            while run < len(items) and items[run].command == it.command and items[run].param1 == count:
                run += 1
            n = run - k
            if not (math.isfinite(count) and count == int(count) and int(count) == n and n >= 3):
                raise InputError(
                    f"{where}.param1",
                    count,
                    f"the polygon does not close: its vertex items say {count:g} vertices, {n} follow in a row"
                    + (" (a polygon needs at least 3)" if n < 3 else ""),
                )
            verts = [(items[j].lat_deg, items[j].lon_deg) for j in range(k, run)]
            if _VERTEX_CMDS[it.command]:
                inclusion += 1
            else:
                polygons.append((f"{where} (polygon)", verts))
            k = run
            continue
        k += 1
    return circles, polygons, inclusion


def polygon_cover_km(ring_km: np.ndarray, where: str = "polygon") -> list[tuple[float, float, float]]:
    """Circles (x_km, y_km, radius_km) that cover the polygon ``ring_km`` ((N, 2), not closed):
    see the module doc. InputError naming ``where`` when the polygon does not close."""
    ring = np.asarray(ring_km, dtype=float).reshape(-1, 2)
    if len(ring) > 1 and np.allclose(ring[0], ring[-1]):
        ring = ring[:-1]
    if len(ring) < 3:
        raise InputError(where, len(ring), "the polygon does not close: it needs at least 3 vertices")
    x, y = ring[:, 0], ring[:, 1]
    area2 = float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))
    lo, hi = ring.min(0), ring.max(0)
    w, h = float(hi[0] - lo[0]), float(hi[1] - lo[1])
    if not abs(area2) > 1e-12 * max(w, h, 1e-9) ** 2:
        raise InputError(where, len(ring), "the polygon does not close: its vertices enclose no area")
    side = max(min(w, h), max(w, h) / POLYGON_CELLS)
    nx, ny = max(1, math.ceil(w / side - 1e-9)), max(1, math.ceil(h / side - 1e-9))
    sx, sy = w / nx, h / ny
    r = 0.5 * math.hypot(sx, sy)
    out = []
    for i in range(nx):
        for j in range(ny):
            c = np.array([lo[0] + (i + 0.5) * sx, lo[1] + (j + 0.5) * sy])
            if _inside(c, ring) or _distance_to_ring(c, ring) <= r:
                out.append((float(c[0]), float(c[1]), r))
    return out


def _inside(p: np.ndarray, ring: np.ndarray) -> bool:
    """Even-odd rule."""
    x, y = p
    a, b = ring, np.roll(ring, -1, axis=0)
    cross = (a[:, 1] > y) != (b[:, 1] > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xs = a[:, 0] + (y - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
    return bool(np.count_nonzero(cross & (x < xs)) % 2)


def _distance_to_ring(p: np.ndarray, ring: np.ndarray) -> float:
    a, b = ring, np.roll(ring, -1, axis=0)
    ab = b - a
    t = np.clip(((p - a) * ab).sum(1) / np.maximum((ab**2).sum(1), 1e-18), 0.0, 1.0)
    d = p - (a + t[:, None] * ab)
    return float(np.sqrt((d**2).sum(1)).min())
