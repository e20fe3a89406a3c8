"""Mission layouts on the wire: a mission file's items adapted to the vehicle's flavour, and a
vehicle's mission put back into the file layout (``docs/conventions.md``, "On the link").

A mission file holds the *file layout*: home at seq 0 (a ``.waypoints`` file as Mission Planner
and MAVProxy write it). Sent to a vehicle:

- ArduPilot: the items as they are (ArduPilot keeps item 0 as its home);
- PX4: the home item dropped and the sequence numbers shifted down, as QGroundControl does
  (:func:`mavplan.mission.builder.drop_home`; the first remaining item becomes ``current``);
- GENERIC (any other autopilot): the items as they are.

Only a MISSION has a home item; FENCE and RALLY items always go as they are. Frames are never
rewritten. Read back from a vehicle, a PX4 mission gets a home item again
(:func:`to_file`), made from the vehicle's HOME_POSITION, so the file can be read anew.
"""

from __future__ import annotations

from dataclasses import replace

from .builder import drop_home
from .flavour import Flavour
from .items import MISSION, Mission, MissionItem, home_item


def has_home_item(flavour: str) -> bool:
    """True when a vehicle of ``flavour`` keeps home at seq 0 of its MISSION (ArduPilot; a
    GENERIC autopilot is given the file's items as they are, so it is treated the same)."""
    return Flavour.parse(flavour).has_home_item


def to_vehicle(mission: Mission, flavour: str) -> Mission:
    """The items of ``mission`` (file layout, home at seq 0) as a vehicle of ``flavour`` takes
    them: without the home item for PX4, as they are otherwise (and for FENCE and RALLY)."""
    if mission.mission_type != MISSION or has_home_item(flavour) or not len(mission):
        return mission
    return drop_home(mission)


def add_home(mission: Mission, home: MissionItem) -> Mission:
    """``home`` at seq 0 followed by the items of ``mission`` renumbered (the inverse of
    :func:`~mavplan.mission.builder.drop_home`: home becomes ``current``, the rest not)."""
    items = [replace(home, current=1)] + [replace(it, current=0) for it in mission.items]
    return Mission.renumbered(items, MISSION)


def to_file(mission: Mission, flavour: str, home: MissionItem | None) -> Mission:
    """A MISSION read from a vehicle of ``flavour``, in the file layout: a PX4 mission gets
    ``home`` (e.g. from HOME_POSITION) at seq 0; others are already in it. With no home known
    for PX4 the first item with a position stands in for it (altitude 0)."""
    if mission.mission_type != MISSION or has_home_item(flavour):
        return mission
    if home is None:
        first = next((it for it in mission.items if it.is_global and (it.x or it.y)), None)
        home = home_item(first.lat_deg, first.lon_deg, 0.0) if first is not None else home_item(0, 0, 0)
    return add_home(mission, home)


__all__ = ["add_home", "has_home_item", "home_item", "to_file", "to_vehicle"]
