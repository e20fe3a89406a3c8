"""mavplan against real ArduPilot SITL (ArduCopter and ArduPlane 4.7-dev): each rule of the
autopilot that the ground-station side must follow, shown on the autopilot itself. The source
lines each test rests on are named in its docstring (ArduPilot master, late 2025). Skipped
without ``$ARDUPILOT_SITL_DIR`` (see tests/sitlkit.py)."""

from __future__ import annotations

import time
from dataclasses import replace

import pytest
from pymavlink.dialects.v20 import common as mav
from sitlkit import SHORT, ardupilot_sitl, linked

from mavplan.cli import main
from mavplan.mavlink import commands
from mavplan.mavlink.commands import CommandError
from mavplan.mavlink.compare import item_differences
from mavplan.mavlink.modes import mode_table
from mavplan.mavlink.results import MissionTransferError, TransferResult
from mavplan.mavlink.transfer import MissionClient
from mavplan.mission.builder import build_mission, fence_from_scenario
from mavplan.mission.items import FENCE, MISSION, RALLY, Mission
from mavplan.missionfiles import MissionFile, read_mission_file, write_mission_file
from mavplan.missionfiles.model import circles_from_scenario
from mavplan.planning.pipeline import plan

pytestmark = pytest.mark.sitl
ROUTE = plan(SHORT).optimized.waypoints_km
MISSION_AP = build_mission(ROUTE, SHORT, "ardupilot")
BOTH = ["arducopter", "arduplane"]


def client(link) -> MissionClient:
    return MissionClient(link, timeout_s=0.5, retries=6)


def serial1(sitl) -> str:
    """SERIAL1 of the SITL: a second ground station's port (5762 + 10 N)."""
    return f"tcp:127.0.0.1:{5762 + 10 * sitl.instance}"


@pytest.mark.timeout(120)
@pytest.mark.parametrize("name", BOTH)
def test_upload_download_clear_of_mission_fence_and_rally_verify(name, tmp_path):
    """``mavplan upload FILE --fence --rally`` verifies each type against what ArduPilot stores
    (frame GLOBAL for DO_CHANGE_SPEED and RTL, Copter's waypoint params dropped, Plane's radius a
    whole number, LAND param4 1, fence and rally items autocontinue 0: AP_Mission.cpp
    mission_cmd_to_mavlink_int, MissionItemProtocol_Fence.cpp get_item_as_mission_item), then
    ``download`` and ``clear`` on a second link (SERIAL1), as a second ground station would."""
    f = tmp_path / "m.plan"
    lat, lon = SHORT.origin.lat_deg, SHORT.origin.lon_deg
    write_mission_file(f, MissionFile(mission=MISSION_AP, flavour="ardupilot", circles=circles_from_scenario(SHORT),
                                      rally=((lat + 0.001, lon, 60.0), (lat, lon + 0.002, 45.0))))  # fmt: skip
    with linked(ardupilot_sitl(name)) as (sitl, link):
        at = serial1(sitl)
        assert main(["upload", str(f), "--connect", at, "--fence", "--rally", "-q"]) == 0
        got = client(link).download(MISSION)
        assert [it.command for it in got] == [it.command for it in MISSION_AP]
        assert got[2].command == mav.MAV_CMD_DO_CHANGE_SPEED and got[2].frame == mav.MAV_FRAME_GLOBAL  # stored so
        for kind, suffix in (("mission", "waypoints"), ("fence", "plan"), ("rally", "plan")):
            out = tmp_path / f"back-{kind}.{suffix}"
            assert main(["download", "--connect", at, "--type", kind, "-o", str(out), "-q"]) == 0
        assert len(read_mission_file(tmp_path / "back-fence.plan").circles) == len(SHORT.threats)
        assert len(read_mission_file(tmp_path / "back-rally.plan").rally) == 2
        assert main(["clear", "--connect", at, "--type", "all", "-q"]) == 0
        c = client(link)
        left = {t: len(c.download(t)) for t in (MISSION, FENCE, RALLY)}
        # ArduPlane moves home every ~6 s sim while disarmed, which lists item 0 (home) again
        # (Plane::update_home, AP_AHRS::set_home -> AP_Mission::write_home_to_storage)
        assert left == {MISSION: 0 if name == "arducopter" else left[MISSION], FENCE: 0, RALLY: 0}, left
        assert left[MISSION] <= 1


@pytest.mark.timeout(90)
@pytest.mark.parametrize("name, auto, rtl", [("arducopter", 3, 6), ("arduplane", 10, 11)])
def test_mode_numbers_follow_the_heartbeat_type(name, auto, rtl):
    """ArduCopter numbers AUTO 3 and RTL 6, ArduPlane 10 and 11 (ArduCopter/mode.h,
    ArduPlane/mode.h): the table follows HEARTBEAT.type, and a mode set is confirmed by the
    HEARTBEAT (every mode is accepted while disarmed: Copter::set_mode ignore_checks)."""
    with linked(ardupilot_sitl(name)) as (sitl, link):
        table = mode_table(link.flavour, link.mav_type)
        assert (table.number("AUTO"), table.number("RTL")) == (auto, rtl)
        client(link).upload(MISSION_AP, verify=True, ready_wait_s=30.0)
        for mode in ("LOITER", "GUIDED", "AUTO"):
            commands.set_mode(link, mode)
            assert link.watch.mode == mode and link.watch.custom_mode == table.number(mode)


@pytest.mark.timeout(120)
def test_copter_needs_a_takeoff_item_and_mission_start_after_arming_in_guided():
    """ArduCopter refuses AUTO armed on the ground without a NAV_TAKEOFF ("Auto: Missing Takeoff
    Cmd", ModeAuto::init) and arming in AUTO ("Arm: AUTO mode not armable" unless AUTO_OPTIONS
    allows it, ModeAuto::allows_arming). With the takeoff item, GUIDED, arm and MISSION_START
    (which sets auto_armed, GCS_MAVLink_Copter.cpp handle_MAV_CMD_MISSION_START) take it up."""
    airborne = build_mission(ROUTE, replace(SHORT, route=replace(SHORT.route, airborne=True, takeoff_alt_m=None)))
    assert all(it.command != mav.MAV_CMD_NAV_TAKEOFF for it in airborne)
    with linked(ardupilot_sitl("arducopter")) as (sitl, link):
        c = client(link)
        c.upload(airborne, verify=True, ready_wait_s=30.0)
        commands.set_mode(link, "GUIDED")
        commands.arm(link, wait_s=90.0)
        t = time.monotonic()
        with pytest.raises(CommandError) as e:
            commands.set_mode(link, "AUTO", confirm_s=0.0)
        assert e.value.result == mav.MAV_RESULT_FAILED
        link.idle(0.5)
        assert any("Missing Takeoff" in s for s in link.watch.texts_since(t))
        commands.disarm(link)
        commands.set_mode(link, "AUTO")
        with pytest.raises(CommandError) as e:
            commands.arm(link)
        assert "AUTO mode not armable" in str(e.value)
        # the mission mavplan builds has the takeoff: the start of a flight as the copter needs it
        c.upload(MISSION_AP, verify=True)
        commands.request_telemetry(link)
        assert commands.start_flight(link, arm_wait_s=30.0) == ["current 1", "GUIDED", "armed", "MISSION_START"]
        deadline = time.monotonic() + 30
        while (link.watch.position is None or link.watch.position[2] < 5.0) and time.monotonic() < deadline:
            link.idle(0.2)
        assert link.watch.position[2] >= 5.0 and link.watch.in_mission


@pytest.mark.timeout(90)
@pytest.mark.parametrize("name", BOTH)
def test_mission_start_with_a_first_item_is_denied_and_the_state_is_not_started_outside_auto(name):
    """ArduPilot DENIES MISSION_START with a non-zero first item (handle_MAV_CMD_MISSION_START)
    and reports MISSION_STATE_NOT_STARTED whenever it is not in AUTO (GCS_Common.cpp
    mission_state), whatever it is doing: the mission state says nothing about being airborne."""
    with linked(ardupilot_sitl(name)) as (sitl, link):
        client(link).upload(MISSION_AP, verify=True, ready_wait_s=30.0)
        commands.request_telemetry(link)
        with pytest.raises(CommandError) as e:
            commands.send_command(link, mav.MAV_CMD_MISSION_START, (3, 0))
        assert e.value.result == mav.MAV_RESULT_DENIED
        commands.set_mode(link, "LOITER")
        link.recv(3.0, ("MISSION_CURRENT",))
        m = link.recv(3.0, ("MISSION_CURRENT",))
        assert m is not None and m.mission_state == mav.MISSION_STATE_NOT_STARTED
        assert m.total == len(MISSION_AP) - 1  # home is not counted


@pytest.mark.timeout(90)
@pytest.mark.parametrize("name", BOTH)
def test_an_upload_that_stops_leaves_a_mix_and_a_cancel_is_ignored(name):
    """ArduPilot's uploads are not atomic (MissionItemProtocol.cpp: handle_mission_count
    truncates, handle_mission_item writes each item as it comes; MISSION_ACK from the ground
    station is not used, GCS_Common.cpp handle_common_mission_message): an upload cut after
    five items leaves those five new and the rest old, cancelled or not, once ArduPilot gives up
    (8 s of its time). FENCE uploads are atomic (MissionItemProtocol_Fence.cpp complete())."""
    with linked(ardupilot_sitl(name)) as (sitl, link):
        c = client(link)
        old = build_mission(ROUTE, SHORT, "ardupilot")
        c.upload(old, verify=True, ready_wait_s=30.0)
        new = Mission.renumbered([replace(it, z=it.z + 7.0) if it.seq else it for it in old])
        link.mav.mission_count_send(link.target_system, link.target_component, len(new), MISSION)
        served = 0
        while served < 5:
            m = link.recv(3.0, ("MISSION_REQUEST", "MISSION_REQUEST_INT"))
            assert m is not None, "no request"
            assert m.get_type() == "MISSION_REQUEST"  # ArduPilot asks with the legacy message
            c._send_item(new[m.seq])
            served = max(served, m.seq + 1)
        link.mav.mission_ack_send(link.target_system, link.target_component, mav.MAV_MISSION_OPERATION_CANCELLED,
                                  MISSION)  # fmt: skip
        gave_up = link.recv(30.0, ("MISSION_ACK",))
        assert gave_up is not None and gave_up.type == mav.MAV_MISSION_OPERATION_CANCELLED
        held = c.download(MISSION)
        stored_new, stored_old = link.profile.stored_mission(new), link.profile.stored_mission(old)
        assert len(held) == len(old)
        assert not any(item_differences(a, b, z_tol_m=0.011) for a, b in zip(held.items[1:5], stored_new.items[1:5]))
        assert not any(item_differences(a, b, z_tol_m=0.011) for a, b in zip(held.items[5:], stored_old.items[5:]))
        assert [it.z for it in held.items[5:]] != [it.z for it in stored_new.items[5:]]  # the old tail, not the new


@pytest.mark.timeout(90)
def test_the_last_item_sent_again_is_an_error_and_the_client_reads_back_instead():
    """An item after the final MISSION_ACK gets MAV_MISSION_ERROR from ArduPilot
    (GCS_Common.cpp handle_mission_item: no upload open), not the ACK again as PX4 sends: the
    client must not take it as the upload failing when it only lost the ACK."""
    with linked(ardupilot_sitl("arducopter")) as (sitl, link):
        c = client(link)
        c.upload(MISSION_AP, verify=True, ready_wait_s=30.0)
        c._send_item(MISSION_AP[len(MISSION_AP) - 1])
        m = link.recv(3.0, ("MISSION_ACK",))
        assert m is not None and m.type == mav.MAV_MISSION_ERROR


@pytest.mark.timeout(90)
def test_copter_sends_no_position_until_asked_and_then_does():
    """ArduCopter's stream rates default to 0 (GCS_MAVLink_Parameters.cpp): on a fresh link no
    GLOBAL_POSITION_INT or MISSION_CURRENT comes until MAV_CMD_SET_MESSAGE_INTERVAL asks."""
    with linked(ardupilot_sitl("arducopter")) as (sitl, link):
        assert link.recv(1.5, ("GLOBAL_POSITION_INT", "MISSION_CURRENT")) is None
        outcome = commands.request_telemetry(link)
        assert outcome[mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT] == "ACCEPTED"
        assert link.recv(3.0, ("GLOBAL_POSITION_INT",)) is not None
        assert link.recv(3.0, ("MISSION_CURRENT",)) is not None


@pytest.mark.timeout(90)
def test_home_is_the_vehicles_own_and_an_uploaded_item_0_changes_nothing():
    """ArduPilot answers item 0 with its home (AP_Mission::read_cmd_from_storage index 0) and
    an uploaded item 0 never moves it; HOME_POSITION says where it is."""
    with linked(ardupilot_sitl("arduplane")) as (sitl, link):
        c = client(link)
        far = Mission.renumbered([replace(MISSION_AP[0], x=MISSION_AP[0].x + 200_000), *MISSION_AP.items[1:]])
        c.upload(far, verify=True, ready_wait_s=30.0)
        deadline = time.monotonic() + 30
        home = None
        while home is None and time.monotonic() < deadline:
            home = commands.vehicle_home(link, wait_s=1.0)
        assert home is not None
        got = c.download(MISSION)[0]
        assert abs(got.x - round(home[0] * 1e7)) <= 2 and abs(got.x - far[0].x) > 100_000
        assert abs(home[0] - sitl.home[0]) < 1e-5 and abs(home[1] - sitl.home[1]) < 1e-5


@pytest.mark.timeout(120)
@pytest.mark.parametrize("name", BOTH)
def test_an_upload_at_once_and_arming_wait_until_the_vehicle_is_ready(name):
    """Right after boot ArduPilot answers MISSION_COUNT with NO_SPACE ("Only 0 items are
    supported") until its mission store is up, and refuses to arm while its pre-arm checks
    fail (20-45 s of its time): upload and arm retry until it is ready; DO_SET_MISSION_CURRENT
    then moves the current item (GCS_Common.cpp handle_command_do_set_mission_current)."""
    with linked(ardupilot_sitl(name)) as (sitl, link):
        c = client(link)
        rep = c.upload(MISSION_AP, verify=True, ready_wait_s=30.0)
        assert rep.verified
        commands.arm(link, wait_s=90.0)
        assert link.watch.armed
        assert c.set_current(4).operation == "set_current"
        with pytest.raises(MissionTransferError) as e:
            c.set_current(40)
        assert e.value.result is TransferResult.DENIED
        commands.disarm(link)


@pytest.mark.timeout(60)
def test_a_fence_of_the_scenario_uploads_and_verifies():
    """FENCE items come back in frame GLOBAL with z 0 and autocontinue 0
    (MissionItemProtocol_Fence.cpp): the read-back compares with that."""
    with linked(ardupilot_sitl("arducopter")) as (sitl, link):
        rep = client(link).upload(fence_from_scenario(SHORT), verify=True, ready_wait_s=30.0)
        assert rep.verified and rep.count == len(SHORT.threats)
