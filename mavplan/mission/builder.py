"""From a planned route (km, ENU) to a MAVLink mission, and back.

The layout follows ``docs/conventions.md`` "Mission layout". ArduPilot flavour (the default):

====  ======================  ============================  ==================================
seq   command                 frame                         content
====  ======================  ============================  ==================================
0     NAV_WAYPOINT (home)     GLOBAL                        route start; z = origin ``alt_m``
                                                            (AMSL, m); ``current`` = 1
...   NAV_TAKEOFF             GLOBAL_RELATIVE_ALT_INT       unless ``route.airborne``: at the
                                                            start, z = the route's
                                                            ``takeoff_altitude_m`` (default
                                                            30 m or the cruise altitude if
                                                            lower), param1 (min pitch) 0 =
                                                            vehicle default
...   DO_CHANGE_SPEED         MISSION                       only when ``route.speed_m_s``:
                                                            param1 0 (airspeed), param2 speed
                                                            m/s, param3 -1 (throttle unchanged)
...   NAV_WAYPOINT            GLOBAL_RELATIVE_ALT_INT       one per route point after the start,
                                                            goal included; z = route
                                                            ``altitude_m``; param2 =
                                                            ``acceptance_radius_m``
last  final action            see below                     ``route.final_action``
====  ======================  ============================  ==================================

Final action: ``RTL`` -> NAV_RETURN_TO_LAUNCH (frame MISSION, no position); ``LAND`` ->
NAV_LAND at the goal (frame GLOBAL_RELATIVE_ALT_INT, z = 0); ``LOITER`` -> NAV_LOITER_UNLIM
at the goal at the route altitude (param3 radius 0 = the vehicle's default loiter radius):
an unlimited loiter is the one loiter that needs no extra parameter (turns or time) and
keeps the vehicle at the goal until the operator decides.

PX4 flavour: the same items without the home item (so the first item, ``current`` = 1, is the
takeoff or the first waypoint). ``build_mission(..., "px4")`` equals the ArduPilot mission with
item 0 dropped and the sequence numbers shifted down (:func:`drop_home`).

Positions are integer degE7 (rounded, :func:`mavplan.geo.deg_to_e7`) from
:func:`mavplan.geo.enu_km_to_geodetic`. Yaw params (param4) are 0: the vehicle is a fixed-wing
and both autopilots ignore them there.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from ..errors import InputError
from ..geo import deg_to_e7, enu_km_to_geodetic, geodetic_to_enu_km
from ..planning.threat_model import DEFAULT_FENCE_PK, exclusion_radius_km
from .flavour import LAYOUTS, Flavour
from .items import FENCE, MISSION, Mission, MissionItem

#: Frame of the route's position items unless asked otherwise.
DEFAULT_FRAME = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT

_FINAL_COMMANDS = {
    "RTL": mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH,
    "LAND": mavlink.MAV_CMD_NAV_LAND,
    "LOITER": mavlink.MAV_CMD_NAV_LOITER_UNLIM,
}


def check_route_km(route_km) -> np.ndarray:
    """The route as a float (N, 2) array of km, N >= 2, finite; InputError otherwise."""
    try:
        r = np.asarray(route_km, dtype=float)
    except (TypeError, ValueError):
        raise InputError("route_km", None, "must be an (N, 2) array of numbers in km") from None
    if r.ndim != 2 or r.shape[1] != 2 or r.shape[0] < 2:
        raise InputError("route_km", list(r.shape), "must have shape (N, 2) with N >= 2 (start ... goal)")
    if not np.all(np.isfinite(r)):
        raise InputError("route_km", None, "must be finite")
    return r


def build_mission(
    route_km, scenario, flavour: Flavour | str = Flavour.ARDUPILOT, frame: int = DEFAULT_FRAME
) -> Mission:
    """The mission for ``route_km`` ((N, 2) km in the ENU frame of ``scenario.origin``, start
    and goal included) with the options of ``scenario.route``, in ``flavour``'s layout.

    ``frame`` is the MAVLink frame of the takeoff, waypoint, land and loiter items (default
    GLOBAL_RELATIVE_ALT_INT: altitudes in m above home).
    """
    flavour = Flavour.parse(flavour, allowed=LAYOUTS)
    r = check_route_km(route_km)
    route = scenario.route
    lat, lon = enu_km_to_geodetic(r[:, 0], r[:, 1], scenario.origin)
    xs, ys = deg_to_e7(lat), deg_to_e7(lon)
    start_x, start_y = int(xs[0]), int(ys[0])
    goal_x, goal_y = int(xs[-1]), int(ys[-1])

    items: list[MissionItem] = []

    def add(**kw):
        items.append(MissionItem(seq=len(items), **kw))

    if flavour is Flavour.ARDUPILOT:
        add(
            frame=mavlink.MAV_FRAME_GLOBAL,
            command=mavlink.MAV_CMD_NAV_WAYPOINT,
            x=start_x,
            y=start_y,
            z=float(scenario.origin.alt_m),
        )
    if route.takeoff_altitude_m is not None:
        add(frame=frame, command=mavlink.MAV_CMD_NAV_TAKEOFF, x=start_x, y=start_y, z=float(route.takeoff_altitude_m))
    if route.speed_m_s is not None:
        add(
            frame=mavlink.MAV_FRAME_MISSION,
            command=mavlink.MAV_CMD_DO_CHANGE_SPEED,
            param1=0.0,
            param2=float(route.speed_m_s),
            param3=-1.0,
        )
    for x, y in zip(xs[1:], ys[1:]):
        add(
            frame=frame,
            command=mavlink.MAV_CMD_NAV_WAYPOINT,
            param2=float(route.acceptance_radius_m),
            x=int(x),
            y=int(y),
            z=float(route.altitude_m),
        )
    action = str(route.final_action).upper()
    if action not in _FINAL_COMMANDS:
        raise InputError("route.final_action", route.final_action, f"must be one of {', '.join(_FINAL_COMMANDS)}")
    if action == "RTL":
        add(frame=mavlink.MAV_FRAME_MISSION, command=_FINAL_COMMANDS[action])
    elif action == "LAND":
        add(frame=frame, command=_FINAL_COMMANDS[action], x=goal_x, y=goal_y, z=0.0)
    else:
        add(frame=frame, command=_FINAL_COMMANDS[action], x=goal_x, y=goal_y, z=float(route.altitude_m))
    items[0] = replace(items[0], current=1)
    return Mission(tuple(items), MISSION)


def drop_home(mission: Mission) -> Mission:
    """The mission without its item 0 (the ArduPilot home), renumbered: the PX4 layout.

    The first remaining item becomes ``current``.
    """
    rest = list(mission.items[1:])
    if rest:
        rest[0] = replace(rest[0], current=1)
        rest[1:] = [replace(it, current=0) for it in rest[1:]]
    return Mission.renumbered(rest, mission.mission_type)


def route_from_mission(mission: Mission, origin, has_home: bool = True) -> np.ndarray:
    """The route (N, 2) in km back from a mission: the home item's position (when ``has_home``)
    followed by every NAV_WAYPOINT in a global frame, in order.

    For a mission built by :func:`build_mission` this returns ``route_km`` to within 1 cm
    (degE7 quantisation). For a PX4-layout mission pass ``has_home=False`` (the start is then
    not part of the mission; it is the vehicle's home).
    """
    pts = []
    for it in mission.items:
        is_home = has_home and it.seq == 0
        if is_home or (it.command == mavlink.MAV_CMD_NAV_WAYPOINT and it.is_global):
            if not it.is_global:
                raise InputError(f"items[{it.seq}].frame", it.frame, "home item must be in a global frame")
            pts.append((it.x, it.y))
    if not pts:
        return np.zeros((0, 2))
    a = np.asarray(pts, dtype=float) / 1e7
    e, n = geodetic_to_enu_km(a[:, 0], a[:, 1], origin)
    return np.column_stack([e, n])


def fence_from_scenario(scenario, level: float = DEFAULT_FENCE_PK) -> Mission:
    """The scenario's threats as a FENCE mission: one NAV_FENCE_CIRCLE_EXCLUSION per threat
    (frame GLOBAL, param1 = radius in m where its kill probability falls to ``level``,
    :func:`mavplan.planning.threat_model.exclusion_radius_km`), in threat order. Threats whose
    ``pk_max`` never exceeds ``level`` (radius 0) are left out.
    """
    if not scenario.threats:
        return Mission((), FENCE)
    xy = scenario.threat_xy_km
    lat, lon = enu_km_to_geodetic(xy[:, 0], xy[:, 1], scenario.origin)
    radius_m = np.atleast_1d(exclusion_radius_km(scenario.threat_sigma_km, scenario.threat_pk_max, level)) * 1000.0
    items = []
    for la, lo, r in zip(np.atleast_1d(lat), np.atleast_1d(lon), radius_m):
        if r <= 0.0:
            continue
        items.append(
            MissionItem(
                seq=len(items),
                frame=mavlink.MAV_FRAME_GLOBAL,
                command=mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
                param1=float(r),
                x=deg_to_e7(la),
                y=deg_to_e7(lo),
                mission_type=FENCE,
            )
        )
    return Mission(tuple(items), FENCE)
