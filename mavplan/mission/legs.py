"""The route of an existing mission: its NAV items with a position, in order, as km in an ENU frame.

A mission made in a ground station holds more than waypoints. Its route (``docs/existing-missions.md``):

* the items with a position, in seq order: home (seq 0, when it has a position), then every
  NAV command (MAV_CMD below MAV_CMD_NAV_LAST, 95: waypoints, takeoff, loiters, land, ...) in a
  global frame with a latitude or longitude other than 0 (ArduPilot reads 0, 0 as "here");
* an item at the same position as the one before it (a takeoff at home) adds no leg: the leg
  starts from the later item;
* items without a position (DO_ and CONDITION_ commands, RTL, a takeoff at 0, 0, fence and
  rally commands) are listed in ``skipped`` with the reason and take no part in the geometry.
  RTL's return leg is not part of the route: it goes wherever home is when it runs;
* DO_JUMP is refused: a loop's legs are flown a number of times the route cannot show;
* a NAV item with a position in a local frame (LOCAL_NED, ...) is refused: it cannot be put
  beside the global positions without the vehicle's EKF origin.

Bad input raises :class:`mavplan.errors.InputError` (exit 2) naming the item and the field.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from ..errors import InputError
from ..geo import geodetic_to_enu_km
from .items import Mission, MissionItem, command_name, frame_name

#: MAV_CMD_NAV_LAST: NAV commands (with a place to fly to) are below it.
NAV_LAST = 95
#: Commands that are NAV but carry no position of their own.
_NO_POSITION = frozenset({mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH})


@dataclass(frozen=True)
class MissionRoute:
    """``seqs`` (N,): the seq of each route point; ``points_km`` (N, 2): east, north in km of
    ``origin``'s ENU frame; ``skipped``: (seq, command name, reason) of every item left out."""

    origin: object
    seqs: np.ndarray
    points_km: np.ndarray
    skipped: tuple[tuple[int, str, str], ...]

    @property
    def length_km(self) -> float:
        return float(np.hypot(*np.diff(self.points_km, axis=0).T).sum())


def has_position(it: MissionItem, home: bool = False) -> bool:
    """True for an item that is part of the route (see the module doc)."""
    if not (it.is_global and (it.x or it.y)):
        return False
    return home or (it.command < NAV_LAST and it.command not in _NO_POSITION)


def mission_route(mission: Mission, origin) -> MissionRoute:
    """The route of ``mission`` (file layout, home at seq 0) in the ENU frame of ``origin``."""
    seqs, latlon, skipped = [], [], []
    for it in mission.items:
        where = f"mission item {it.seq}"
        if it.command == mavlink.MAV_CMD_DO_JUMP:
            raise InputError(
                f"{where}.command",
                "DO_JUMP",
                f"loops are not supported (jump to item {it.param1:g}, {it.param2:g} times): "
                "unroll the loop in the ground station first",
            )
        if has_position(it, home=it.seq == 0):
            if latlon and (it.x, it.y) == latlon[-1]:
                seqs[-1] = it.seq  # same place: the leg starts from the later item
                continue
            seqs.append(it.seq)
            latlon.append((it.x, it.y))
            continue
        if it.command < NAV_LAST and it.command not in _NO_POSITION and (it.x or it.y) and not it.is_global:
            if it.frame != mavlink.MAV_FRAME_MISSION:
                raise InputError(
                    f"{where}.frame",
                    frame_name(it.frame),
                    f"{command_name(it.command)} has its position in a local frame, which cannot be converted "
                    "to latitude and longitude beside the mission's global frames",
                )
        reason = (
            "no position (frame MISSION)"
            if not it.is_global
            else "at latitude 0, longitude 0 (the vehicle's position)"
            if not (it.x or it.y)
            else "not a NAV command"
        )
        skipped.append((it.seq, command_name(it.command), reason))
    if len(seqs) < 2:
        raise InputError(
            "mission.items",
            len(seqs),
            "has no positioned waypoints: a route needs two items with a position in a global frame "
            "(home or a NAV command with latitude/longitude)",
        )
    a = np.asarray(latlon, dtype=float) / 1e7
    e, n = geodetic_to_enu_km(a[:, 0], a[:, 1], origin)
    pts = np.column_stack([np.atleast_1d(e), np.atleast_1d(n)])
    return MissionRoute(origin, np.asarray(seqs, dtype=int), pts, tuple(skipped))
