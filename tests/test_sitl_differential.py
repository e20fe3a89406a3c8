"""The differential test: one scripted sequence of a ground station's work (upload and read back
the mission, the fence and the rally points; refused and accepted commands; mode; start; set
current; a replan written as mavplan writes it; a repeated last item) run against mavplan's
simulated vehicle and against the real autopilot's SITL, for ArduCopter, ArduPlane and PX4
(SIH quadrotor), and what each answered compared, step by step and item by item.

The simulated vehicle claims the same autopilot and vehicle type and has the same home; what
is compared is what the protocol carries (results, frames, params, positions), not timing.
Skipped without the SITL variables (tests/sitlkit.py)."""

from __future__ import annotations

import math
import time
from dataclasses import replace

import pytest
from pymavlink.dialects.v20 import common as mav
from sitlkit import SHORT, SPEED, ardupilot_sitl, linked, px4_sitl, start_of

from mavplan.mavlink import commands
from mavplan.mavlink.autopilots import f32
from mavplan.mavlink.commands import CommandError
from mavplan.mavlink.connection import open_link
from mavplan.mavlink.results import MissionTransferError
from mavplan.mavlink.transfer import MissionClient
from mavplan.mission.builder import build_mission, fence_from_scenario
from mavplan.mission.items import FENCE, MISSION, RALLY, Mission, MissionItem
from mavplan.planning.pipeline import plan
from mavplan.replan.writer import MissionWriter
from mavplan.sim.vehicle import SimVehicle

pytestmark = pytest.mark.sitl
ROUTE = plan(SHORT).optimized.waypoints_km


def _items(m: Mission, home_at_seq0: bool) -> list[tuple]:
    """What the protocol carried of each item; item 0 of an ArduPilot mission (its home) by
    command, frame and position to ~1 m (the real home's altitude is the EKF's)."""
    out = []
    for it in m.items:
        if home_at_seq0 and it.seq == 0 and m.mission_type == MISSION:
            out.append(("home", it.command, it.frame, round(it.x, -2), round(it.y, -2)))
            continue
        ps = tuple("nan" if math.isnan(f32(v)) else f32(v) for v in (it.param1, it.param2, it.param3, it.param4))
        out.append((it.seq, it.command, it.frame, it.autocontinue, *ps, it.x, it.y, round(f32(it.z), 2)))
    return out


def _result(fn):
    try:
        fn()
        return "ACCEPTED"
    except CommandError as e:
        return e.result_name
    except MissionTransferError as e:
        return e.result.name


def _rally() -> Mission:
    lat, lon = int(SHORT.origin.lat_deg * 1e7), int(SHORT.origin.lon_deg * 1e7)
    return Mission(tuple(MissionItem(i, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT, mav.MAV_CMD_NAV_RALLY_POINT,
                                     x=lat + 9000 * (i + 1), y=lon + 7000, z=40.0 + 0.6 * i, mission_type=RALLY)
                         for i in range(2)), RALLY)  # fmt: skip


def script(link) -> list[tuple]:
    """The sequence; returns (step, what the vehicle answered) in order."""
    obs = []
    profile = link.profile
    home0 = profile.home_at_seq0
    c = MissionClient(link, timeout_s=0.5, retries=6)
    # fence and rally points first, then the mission. PX4 checks a mission against its fence:
    # a mission that comes within ~15 s (its time) of a fence or rally upload, either way round,
    # is reported NO_MISSION until the vehicle arms (seen on PX4 SITL; not imitated, docs/link.md)
    obs.append(("upload fence", c.upload(fence_from_scenario(SHORT), verify=True, ready_wait_s=30.0).verified))
    obs.append(("read back fence", _items(c.download(FENCE), False)))
    obs.append(("upload rally", c.upload(_rally(), verify=True, ready_wait_s=30.0).verified))
    obs.append(("read back rally", _items(c.download(RALLY), False)))
    link.idle(1.5 if link.flavour == "px4" else 0.0)
    mission = build_mission(ROUTE, SHORT, link.flavour.layout)
    rep = c.upload(mission, verify=True, ready_wait_s=30.0)
    obs.append(("upload mission", rep.verified))
    deadline = time.monotonic() + 60.0  # item 0 of ArduPilot's mission is its home, once it has one
    while commands.vehicle_home(link, wait_s=0.5) is None:
        assert time.monotonic() < deadline, "the vehicle has no home"
    obs.append(("read back mission", _items(c.download(MISSION), home0)))
    commands.request_telemetry(link)
    obs.append(("mode LOITER", _result(lambda: commands.set_mode(link, "LOITER"))))
    obs.append(("armed", bool(link.watch.armed)))
    obs.append(("set current 2", _result(lambda: c.set_current(2))))
    link.idle(1.0)  # what it settles at (PX4 sends a NO_MISSION state for a moment after a mode change)
    p = link.watch.progress
    obs.append(("current reported", None if p is None else (p.seq, p.state)))
    obs.append(("set current out of range", _result(lambda: c.set_current(len(mission) + 5))))
    obs.append(("start", commands.start_flight(link, arm_wait_s=90.0)))
    deadline = time.monotonic() + 60.0
    first_wp = 1 + int(home0) + 1  # after home, takeoff, speed
    while not (link.watch.in_mission and link.watch.progress and link.watch.progress.seq >= first_wp):
        assert time.monotonic() < deadline, "the vehicle did not get to its first waypoint"
        link.idle(0.1)
    obs.append(("in mission", link.watch.mode))
    k = link.watch.progress.seq
    # a replan as mavplan writes it: the items from the one flown to moved 30 m north
    moved = Mission.renumbered([replace(it, x=it.x + 2700) if it.seq >= k and it.x else it for it in mission])
    w = MissionWriter(c, time.monotonic)
    w.held = profile.stored_mission(mission)
    done = w.replace(moved, k)
    obs.append(("replan written", done["method"]))
    obs.append(("read back replan", _items(c.download(MISSION), home0)))
    obs.append(("current after the replan", link.recv(5.0, ("MISSION_CURRENT",)).seq == k))
    c._send_item(done["mission"][len(done["mission"]) - 1])
    m = link.recv(3.0, ("MISSION_ACK",))
    obs.append(("last item again", None if m is None else mav.enums["MAV_MISSION_RESULT"][m.type].name))
    obs.append(("mission start from item 3 in flight", _result(
        lambda: commands.send_command(link, mav.MAV_CMD_MISSION_START, (3, 0)))))  # fmt: skip
    return obs


CASES = {
    "arducopter": ("ardupilot", "copter"),
    "arduplane": ("ardupilot", "plane"),
    "px4": ("px4", "copter"),
}


@pytest.mark.timeout(240)
@pytest.mark.parametrize("which", list(CASES))
def test_the_simulated_vehicle_answers_as_the_real_autopilot(which):
    flavour, kind = CASES[which]
    if which == "px4":
        sitl = px4_sitl()
    else:
        sitl = ardupilot_sitl(which)
    with linked(sitl) as (_, link):
        real = script(link)
    home = start_of()
    sim = SimVehicle("udpin:127.0.0.1:0", flavour=flavour, vehicle=kind, home=home[:3], speedup=SPEED[which])
    try:
        sim.start()
        with open_link(sim.connect_string, timeout_s=10.0) as link:
            simulated = script(link)
    finally:
        sim.stop()
    for (step, a), (step_b, b) in zip(real, simulated):
        assert step == step_b
        if isinstance(a, list) and isinstance(b, list):
            assert len(a) == len(b), f"{step}: {len(a)} items on the SITL, {len(b)} in the simulator"
            for x, y in zip(a, b):
                assert x == y, f"{step}: SITL {x} != simulator {y}"
        else:
            assert a == b, f"{step}: SITL answered {a!r}, the simulator {b!r}"
    assert len(real) == len(simulated)
