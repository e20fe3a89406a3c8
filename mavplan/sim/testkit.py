"""Helpers for tests and benchmarks of the link: sample missions of each type, a free loopback
port, and a vehicle/relay/link started together and always stopped (threads joined, sockets
closed). Nothing here mocks pymavlink: everything runs over real sockets on 127.0.0.1.
"""

from __future__ import annotations

import contextlib
import socket

from pymavlink.dialects.v20 import common as mavlink

from ..mission.items import FENCE, MISSION, RALLY, Mission, MissionItem

#: Zurich-ish, like PX4's default SITL home.
BASE_LAT_E7 = 473_977_420
BASE_LON_E7 = 85_455_940


def sample_mission(n: int, mission_type: int = MISSION, *, offset: int = 0, home: bool = True) -> Mission:
    """An ``n``-item mission of ``mission_type``. MISSION: a home item (frame GLOBAL, when
    ``home``) then NAV_WAYPOINTs in GLOBAL_RELATIVE_ALT_INT with varied params; FENCE:
    exclusion circles; RALLY: rally points. ``offset`` shifts every position (degE7) so two
    missions of the same size differ in every item."""
    items = []
    for i in range(n):
        x = BASE_LAT_E7 + offset + i * 1_000
        y = BASE_LON_E7 + offset + i * 1_500
        if mission_type == MISSION:
            if i == 0 and home:
                items.append(
                    MissionItem(
                        seq=0,
                        frame=mavlink.MAV_FRAME_GLOBAL,
                        current=1,
                        command=mavlink.MAV_CMD_NAV_WAYPOINT,
                        x=x,
                        y=y,
                        z=488.0,
                    )
                )
                continue
            items.append(
                MissionItem(
                    seq=i,
                    frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                    command=mavlink.MAV_CMD_NAV_WAYPOINT,
                    param2=10.0 + i % 7,
                    x=x,
                    y=y,
                    z=100.0 + (i % 13) * 0.5,
                )
            )
        elif mission_type == FENCE:
            items.append(
                MissionItem(
                    seq=i,
                    frame=mavlink.MAV_FRAME_GLOBAL,
                    command=mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
                    param1=150.0 + i,
                    x=x,
                    y=y,
                    mission_type=FENCE,
                )
            )
        elif mission_type == RALLY:
            items.append(
                MissionItem(
                    seq=i,
                    frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                    command=mavlink.MAV_CMD_NAV_RALLY_POINT,
                    x=x,
                    y=y,
                    z=60.0 + i,
                    mission_type=RALLY,
                )
            )
        else:
            raise ValueError(f"unknown mission type {mission_type}")
    return Mission(tuple(items), mission_type)


def free_udp_port(host: str = "127.0.0.1") -> int:
    """A UDP port on ``host`` free at the time of the call (bind port 0, read it, close)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((host, 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def vehicle_link(
    *,
    flavour: str = "ardupilot",
    relay=None,
    client_kw=None,
    link_timeout_s: float = 5.0,
    readiness=False,
    **vehicle_kw,
):
    """``(vehicle, link, client)``: a SimVehicle on ``udpin:127.0.0.1:0``, optionally behind a
    LossyRelay (``relay``: dict of LossyRelay keyword arguments), a Link and a MissionClient
    (``client_kw``). All are stopped and closed on exit, whatever happens.

    ``readiness`` defaults to False here: the vehicle is ready, has its home and may be armed
    from its start, so that tests of the protocol do not wait the autopilot's boot (tests of
    the boot pass ``readiness=True``)."""
    from ..mavlink.connection import open_link
    from ..mavlink.transfer import MissionClient
    from .relay import LossyRelay
    from .vehicle import SimVehicle

    v = SimVehicle("udpin:127.0.0.1:0", flavour=flavour, readiness=readiness, **vehicle_kw)
    r = link = None
    try:
        v.start()
        target = v.connect_string
        if relay is not None:
            r = LossyRelay(v.address, **relay).start()
            target = r.connect_string
        link = open_link(target, timeout_s=link_timeout_s)
        yield v, link, MissionClient(link, **(client_kw or {}))
    finally:
        if link is not None:
            link.close()
        if r is not None:
            r.stop()
        v.stop()
