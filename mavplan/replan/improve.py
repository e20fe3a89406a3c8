"""Re-plan an existing mission's route through a threat set, keeping every other item (``mavplan improve``).

What is re-planned (``docs/existing-missions.md``, "What improve changes"):

* the part of the route from item ``from_seq`` to item ``to_seq`` (default: the first and the
  last item of the route, :func:`mavplan.mission.legs.mission_route`);
* within it, the plain NAV_WAYPOINT items are the ones that move; every other item with a
  position (takeoff, loiter, land, a spline waypoint, ...) stays where it is and the route is
  re-planned between each two of them (a *section*), from one to the next;
* a section's new route replaces its old NAV_WAYPOINT items only when it is better against the
  threats (lower J = -ln S); else the section is kept as it was, so S never falls;
* items without a position inside a section (DO_CHANGE_SPEED, camera, servo, CONDITION_ ...)
  keep their order and their place along the section: an item that came after the old route
  point at a fraction f of the section's length comes after the new route points up to f;
* new waypoints take the frame and params (hold, acceptance radius, pass radius, yaw) of the
  old waypoint of the leg they fall on, and the altitude of the old route at the same fraction
  of the section's length, interpolated between its items' altitudes (relative and absolute
  altitudes are compared through home's; terrain altitudes only with terrain altitudes);
* items outside the part, the home item, and all fields of every kept item are unchanged.

Bad input (exit 2): ``from_seq``/``to_seq`` not an item of the route, a section that mixes
terrain-relative altitudes with others (the item and its frame are named).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from ..errors import InputError
from ..geo import deg_to_e7, enu_km_to_geodetic, geodetic_to_enu_km
from ..mission.items import MISSION, Mission, MissionItem, frame_name
from ..mission.legs import has_position, mission_route
from ..planning.options import PlanOptions
from ..planning.pipeline import plan_route
from ..planning.survivability import path_cost
from ..threats.fromfile import ThreatSet
from .score import Score, area_for, field_of, score_mission

_RELATIVE = frozenset({mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT})
_TERRAIN = frozenset({mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT, mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT})


@dataclass(frozen=True)
class Section:
    from_seq: int  # in the old mission
    to_seq: int
    cost_before: float
    cost_after: float
    replaced: bool
    waypoints_before: int
    waypoints_after: int


@dataclass(frozen=True)
class Improvement:
    mission: Mission
    before: Score
    after: Score
    sections: tuple[Section, ...]


def positions_km(mission: Mission, origin) -> dict[int, np.ndarray]:
    """ENU km of every item of the route's kind (home included), by seq."""
    its = [it for it in mission.items if has_position(it, home=it.seq == 0)]
    if not its:
        return {}
    a = np.array([(it.x, it.y) for it in its], dtype=float) / 1e7
    e, n = geodetic_to_enu_km(a[:, 0], a[:, 1], origin)
    return {it.seq: np.array([float(x), float(y)]) for it, x, y in zip(its, np.atleast_1d(e), np.atleast_1d(n))}


def part_of(mission: Mission, origin, from_seq: int | None, to_seq: int | None) -> tuple[int, int]:
    """The (from, to) seqs of the part to re-plan, checked."""
    route = mission_route(mission, origin)
    seqs = [int(s) for s in route.seqs]
    pos = positions_km(mission, origin)
    a = seqs[0] if from_seq is None else int(from_seq)
    b = seqs[-1] if to_seq is None else int(to_seq)
    for opt, v in (("--from-seq", a), ("--to-seq", b)):
        if v not in pos:
            raise InputError(opt, v, f"must be the seq of an item with a position (the route's items: {seqs})")
    if not a < b:
        raise InputError("--to-seq", b, f"must come after --from-seq {a}")
    return a, b


def _altitude_ref(it: MissionItem, home_z: float) -> tuple[str, float]:
    if it.frame in _TERRAIN:
        return "terrain", float(it.z)
    if it.frame in _RELATIVE:
        return "amsl", float(it.z) + home_z
    return "amsl", float(it.z)


def check_altitudes(ends, a: int, b: int, home_z: float) -> list[tuple[str, float]]:
    """The altitude references of a section's items; InputError naming the first item whose
    altitude cannot be compared with the others' (terrain-relative beside relative or absolute)."""
    refs = [_altitude_ref(it, home_z) for it in ends]
    bad = next((it for it, (k, _) in zip(ends, refs) if k != refs[0][0]), None)
    if bad is not None:
        raise InputError(
            f"mission item {bad.seq}.frame",
            frame_name(bad.frame),
            f"terrain-relative and other altitudes meet in the section from item {a} to item {b}: "
            "they cannot be interpolated into one another",
        )
    return refs


def _from_ref(frame: int, z_ref: float, home_z: float) -> float:
    return float(z_ref - home_z) if frame in _RELATIVE else float(z_ref)


def _fractions(pts: np.ndarray) -> np.ndarray:
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
    return s / s[-1] if s[-1] > 0 else np.linspace(0.0, 1.0, len(pts))


def section_items(inner, start: MissionItem, start_km, end: MissionItem, pos, new_km, origin, home_z):
    """The items of a section with the new route ``new_km`` (from ``start`` at ``start_km`` to
    ``end``): ``inner`` (the old items between them) less its NAV_WAYPOINTs, with the new route's
    interior points as NAV_WAYPOINTs (see the module doc). ``pos``: km of the items by seq."""
    inner = list(inner)
    a, b = start.seq, end.seq
    movable = [it for it in inner if it.command == mavlink.MAV_CMD_NAV_WAYPOINT and it.seq in pos]
    ends = [start, *movable, end]
    old = np.array([start_km, *(pos[it.seq] for it in ends[1:])])
    f_old, g = _fractions(old), _fractions(new_km)
    refs = check_altitudes(ends, a, b, home_z)
    z_ref = np.array([z for _, z in refs])
    interior = new_km[1:-1]
    lat, lon = enu_km_to_geodetic(interior[:, 0], interior[:, 1], origin) if len(interior) else ([], [])
    placed: list[tuple[float, int, MissionItem]] = []
    for i, (la, lo) in enumerate(zip(np.atleast_1d(lat), np.atleast_1d(lon))):
        gi = float(g[i + 1])
        j = int(np.searchsorted(f_old, gi, side="left"))  # the old leg (j-1 -> j) it falls on
        j = min(max(j, 1), len(ends) - 1)
        if movable:
            template = movable[min(j, len(movable)) - 1]
        else:
            template = MissionItem(0, end.frame, mavlink.MAV_CMD_NAV_WAYPOINT)
        z = _from_ref(template.frame, float(np.interp(gi, f_old, z_ref)), home_z)
        wp = MissionItem(
            seq=0,
            frame=template.frame,
            command=mavlink.MAV_CMD_NAV_WAYPOINT,
            autocontinue=template.autocontinue if movable else 1,
            param1=template.param1 if movable else 0.0,
            param2=template.param2 if movable else 0.0,
            param3=template.param3 if movable else 0.0,
            param4=template.param4 if movable else 0.0,
            x=int(deg_to_e7(la)),
            y=int(deg_to_e7(lo)),
            z=z,
        )
        placed.append((gi, 0, wp))
    index = {it.seq: k + 1 for k, it in enumerate(movable)}
    last = 0  # index in ``ends`` of the old route point the items follow
    for it in inner:
        if it.seq in index:
            last = index[it.seq]
            continue
        placed.append((float(f_old[last]), 1, it))
    placed.sort(key=lambda t: (t[0], t[1]))  # stable: items keep their order
    return [it for _, _, it in placed]


def sections_of(mission: Mission, pos: dict, a0: int, b0: int, home_z: float):
    """The sections of the part ``a0`` .. ``b0``: (start seq, end seq, the items between, their
    NAV_WAYPOINTs with a position), each checked for altitudes that can be interpolated."""
    fixed = [s for s in sorted(pos) if a0 < s < b0 and mission[s].command != mavlink.MAV_CMD_NAV_WAYPOINT]
    anchors = [a0, *fixed, b0]
    out = []
    for a, b in zip(anchors[:-1], anchors[1:]):
        inner = list(mission.items[a + 1 : b])
        movable = [it for it in inner if it.command == mavlink.MAV_CMD_NAV_WAYPOINT and it.seq in pos]
        check_altitudes([mission[a], *movable, mission[b]], a, b, home_z)
        out.append((a, b, inner, movable))
    return out


def improve_mission(
    mission: Mission,
    ts: ThreatSet,
    from_seq: int | None = None,
    to_seq: int | None = None,
    options: PlanOptions | None = None,
) -> Improvement:
    """Re-plan ``mission`` (file layout) against ``ts`` (see the module doc)."""
    before = score_mission(mission, ts)
    a0, b0 = part_of(mission, ts.origin, from_seq, to_seq)
    pos = positions_km(mission, ts.origin)
    home_z = float(mission[0].z) if mission[0].is_global else 0.0
    field = field_of(ts)
    area = area_for(ts, np.array(list(pos.values())))
    items = list(mission.items[: a0 + 1])
    sections = []
    for a, b, inner, movable in sections_of(mission, pos, a0, b0, home_z):
        old = np.array([pos[a], *(pos[it.seq] for it in movable), pos[b]])
        j_old = path_cost(old, field, ts.worst)
        new, j_new = old, j_old
        if np.hypot(*(pos[b] - pos[a])) > 1e-6:
            res = plan_route(
                field, area.lower_km, area.upper_km, pos[a], pos[b], worst=ts.worst, options=options, name="improve"
            )
            cand = res.optimized.waypoints_km
            j_cand = path_cost(cand, field, ts.worst)
            if j_cand < j_old - 1e-9 * max(1.0, j_old):
                new, j_new = cand, j_cand
        replaced = new is not old
        if replaced:
            items.extend(section_items(inner, mission[a], pos[a], mission[b], pos, new, ts.origin, home_z))
        else:
            items.extend(inner)
        items.append(mission[b])
        sections.append(Section(a, b, j_old, j_new, replaced, len(movable), len(new) - 2 if replaced else len(movable)))
    items.extend(mission.items[b0 + 1 :])
    out = Mission.renumbered(items, MISSION)
    return Improvement(out, before, score_mission(out, ts), tuple(sections))
