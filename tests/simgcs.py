"""A bare ground station for the simulator's row-by-row tests: a pymavlink socket on 127.0.0.1
that sends exactly what a test says (no client logic in between) and keeps every STATUSTEXT
it hears. ``vehicle(...)`` starts a SimVehicle and always stops it."""

from __future__ import annotations

import contextlib
import time

from pymavlink.dialects.v20 import common as mav

from mavplan.mavlink.connection import open_mavfile
from mavplan.mission.items import MISSION, Mission, MissionItem
from mavplan.mission.wire import item_int_fields
from mavplan.sim.vehicle import SimVehicle

HOME = (47.397742, 8.545594, 488.0)
WP, TAKEOFF, RTL, LAND = (
    mav.MAV_CMD_NAV_WAYPOINT,
    mav.MAV_CMD_NAV_TAKEOFF,
    mav.MAV_CMD_NAV_RETURN_TO_LAUNCH,
    mav.MAV_CMD_NAV_LAND,
)
REL = mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT


def item(seq, cmd=WP, north_m=0.0, east_m=0.0, z=30.0, frame=REL, **kw) -> MissionItem:
    """An item ``north_m``/``east_m`` from HOME (1e-7 deg is ~1.1 cm north, ~0.75 cm east here)."""
    x = round(HOME[0] * 1e7 + north_m / 0.0111)
    y = round(HOME[1] * 1e7 + east_m / 0.0075)
    return MissionItem(seq, frame, cmd, x=x, y=y, z=z, **kw)


def mission(*items: MissionItem) -> Mission:
    return Mission.renumbered(list(items), MISSION)


def ap_mission(*rest: MissionItem) -> Mission:
    """An ArduPilot mission: home at 0, then ``rest``."""
    return mission(item(0, frame=mav.MAV_FRAME_GLOBAL, z=HOME[2]), *rest)


@contextlib.contextmanager
def vehicle(**kw):
    kw.setdefault("home", HOME)
    v = SimVehicle("udpin:127.0.0.1:0", **kw)
    try:
        v.start()
        yield v
    finally:
        v.stop()


class Gcs:
    """A ground station (system ``sysid``, component 190) talking to vehicle ``v``."""

    def __init__(self, v, sysid: int = 255, heartbeat: bool = True):
        self.sysid = sysid
        self.conn = open_mavfile(v.connect_string, source_system=sysid, source_component=190)
        self.mav = self.conn.mav
        self.texts: list[str] = []
        self.log: list = []  # (wall time, message) of every message received
        if heartbeat:
            self.heartbeat()

    def close(self):
        self.conn.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def heartbeat(self):
        self.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, mav.MAV_STATE_ACTIVE)

    def recv(self, types, timeout_s: float = 2.0, cond=None):
        """The next message of ``types`` (and ``cond``) within ``timeout_s``, or None."""
        types = (types,) if isinstance(types, str) else tuple(types)
        deadline = time.monotonic() + timeout_s
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            m = self.conn.recv_match(blocking=True, timeout=min(left, 0.05))
            if m is None:
                continue
            t = m.get_type()
            if getattr(m, "target_system", 0) not in (0, self.sysid):
                continue  # the vehicle's socket sends to every ground station: not ours
            self.log.append((time.monotonic(), m))
            if t == "STATUSTEXT":
                self.texts.append(m.text)
            if t in types and (cond is None or cond(m)):
                return m

    def collect(self, seconds: float, types) -> list:
        """Every message of ``types`` heard for ``seconds``."""
        out = []
        deadline = time.monotonic() + seconds
        while (left := deadline - time.monotonic()) > 0:
            m = self.recv(types, left)
            if m is not None:
                out.append(m)
        return out

    def text_seen(self, needle: str, timeout_s: float = 2.0) -> bool:
        if any(needle in t for t in self.texts):
            return True
        return self.recv("STATUSTEXT", timeout_s, lambda m: needle in m.text) is not None

    def command(self, cmd: int, *params, timeout_s: float = 2.0):
        p = list(params) + [0.0] * (7 - len(params))
        self.mav.command_long_send(1, 1, cmd, 0, *p)
        ack = self.recv("COMMAND_ACK", timeout_s, lambda m: m.command == cmd)
        return None if ack is None else ack.result

    def send_item(self, it: MissionItem):
        self.mav.mission_item_int_send(1, 1, *item_int_fields(it))

    def upload(self, m: Mission, stop_after: int | None = None, timeout_s: float = 3.0):
        """Answer the vehicle's requests; returns the final MISSION_ACK (or None). With
        ``stop_after``, go silent after sending that many items and return the requests seen."""
        self.mav.mission_count_send(1, 1, len(m), m.mission_type)
        sent = 0
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            r = self.recv(("MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"), deadline - time.monotonic())
            if r is None:
                return None
            if r.get_type() == "MISSION_ACK":
                return r
            if stop_after is not None and sent >= stop_after:
                return r
            self.send_item(m[r.seq])
            sent = max(sent, r.seq + 1)
        return None

    def download(self, mission_type: int = MISSION, ack: bool = True) -> list | None:
        self.mav.mission_request_list_send(1, 1, mission_type)
        c = self.recv("MISSION_COUNT", 2.0)
        if c is None:
            return None
        items = []
        for seq in range(c.count):
            self.mav.mission_request_int_send(1, 1, seq, mission_type)
            it = self.recv("MISSION_ITEM_INT", 2.0, lambda m, s=seq: m.seq == s)
            assert it is not None, f"no item {seq}"
            items.append(it)
        if ack:
            self.mav.mission_ack_send(1, 1, mav.MAV_MISSION_ACCEPTED, mission_type)
        return items

    def ask_current(self):
        self.mav.command_long_send(1, 1, mav.MAV_CMD_REQUEST_MESSAGE, 0, 42, 0, 0, 0, 0, 0, 0)
        return self.recv("MISSION_CURRENT", 2.0)


def wait_state(v, cond, timeout_s: float = 5.0, what: str = "the vehicle's state"):
    deadline = time.monotonic() + timeout_s
    while True:
        s = v.state()
        if cond(s):
            return s
        assert time.monotonic() < deadline, f"{what} did not come within {timeout_s} s: {s}"
        time.sleep(0.005)
