"""What is checked on the ground before a mission starts: the vehicle's home against the
route's start (ArduPilot ignores an uploaded item 0 and keeps its own home,
``AP_Mission::read_cmd_from_storage``; PX4 has no home item), so the first leg the vehicle
flies is the one that was planned."""

from __future__ import annotations

import math

from ..errors import MavplanError
from ..geo import enu_km_to_geodetic, geodetic_to_enu_km
from ..mavlink import commands


def check_home(link, scenario, tolerance_m: float, events) -> None:
    """Emit the vehicle's home (``home``, with its distance from the route's start in m) and
    refuse to fly (disarm, MavplanError) when it is more than ``tolerance_m`` from the start;
    ``home_unknown`` when the vehicle reports none."""
    home = commands.vehicle_home(link)
    if home is None:
        events.emit("home_unknown", detail="the vehicle reported no HOME_POSITION")
        return
    start = scenario.route.start_km
    e, n = geodetic_to_enu_km(home[0], home[1], scenario.origin)
    off_m = 1000.0 * math.hypot(float(e) - start[0], float(n) - start[1])
    events.emit("home", lat_deg=home[0], lon_deg=home[1], alt_m=home[2], from_start_m=off_m)
    if off_m > tolerance_m:
        lat, lon = enu_km_to_geodetic(*start, scenario.origin)
        commands.disarm(link)
        raise MavplanError(
            f"the vehicle's home ({home[0]:.6f}, {home[1]:.6f}) is {off_m:.0f} m from the route's start "
            f"({float(lat):.6f}, {float(lon):.6f}), more than the {tolerance_m:g} m allowed (--home-tolerance); "
            "plan from where the vehicle is, or move its home"
        )
