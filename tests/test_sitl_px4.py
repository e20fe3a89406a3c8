"""mavplan against real PX4 SITL (PX4 main towards v1.18, SIH quadrotor): each rule of the
autopilot that the ground-station side must follow, shown on the autopilot itself. The source
each test rests on is named in its docstring (``src/modules/mavlink/mavlink_mission.cpp``,
``commander/Commander.cpp``, ``navigator/``). Skipped without ``$PX4_SITL_DIR``."""

from __future__ import annotations

import time
from dataclasses import replace

import pytest
from pymavlink.dialects.v20 import common as mav
from sitlkit import SHORT, linked, px4_sitl

from mavplan.cli import main
from mavplan.mavlink import commands
from mavplan.mavlink.commands import CommandError
from mavplan.mavlink.transfer import MissionClient
from mavplan.mission.builder import build_mission, fence_from_scenario
from mavplan.mission.items import FENCE, MISSION, RALLY, Mission
from mavplan.missionfiles import MissionFile, read_mission_file, write_mission_file
from mavplan.missionfiles.model import circles_from_scenario
from mavplan.planning.pipeline import plan

pytestmark = pytest.mark.sitl
ROUTE = plan(SHORT).optimized.waypoints_km
MISSION_PX4 = build_mission(ROUTE, SHORT, "px4")


def client(link) -> MissionClient:
    return MissionClient(link, timeout_s=0.5, retries=6)


@pytest.mark.timeout(90)
def test_upload_download_clear_of_mission_fence_and_rally_verify(tmp_path):
    """``mavplan upload FILE --fence --rally`` sends a PX4 vehicle the file without its home item
    and verifies each type against what PX4 stores (frames as their _INT twins, fence items in
    GLOBAL_INT with autocontinue 0: format_mavlink_mission_item); ``download`` puts the home
    back from HOME_POSITION; ``clear --type all`` empties the three. A download ends with the
    ground station's MISSION_ACK, or PX4 refuses the next upload as busy (handle_mission_ack)."""
    f = tmp_path / "m.plan"
    ap = build_mission(ROUTE, SHORT, "ardupilot")
    lat, lon = SHORT.origin.lat_deg, SHORT.origin.lon_deg
    write_mission_file(f, MissionFile(mission=ap, flavour="px4", circles=circles_from_scenario(SHORT),
                                      rally=((lat + 0.001, lon, 60.0), (lat, lon + 0.002, 45.0))))  # fmt: skip
    with linked(px4_sitl()) as (sitl, link):
        at = sitl.connect_string
        link.close()  # the command line takes the port
        assert main(["upload", str(f), "--connect", at, "--fence", "--rally", "-q"]) == 0
        out = tmp_path / "back.plan"
        assert main(["download", "--connect", at, "-o", str(out), "-q"]) == 0
        back = read_mission_file(out)
        assert [it.command for it in back.mission] == [it.command for it in ap]
        assert abs(back.mission[0].x - ap[0].x) < 200  # home from HOME_POSITION, within ~2 m
        for kind in ("fence", "rally"):
            assert main(["download", "--connect", at, "--type", kind, "-o", str(tmp_path / f"{kind}.plan"), "-q"]) == 0
        assert len(read_mission_file(tmp_path / "fence.plan").circles) == len(SHORT.threats)
        assert len(read_mission_file(tmp_path / "rally.plan").rally) == 2
        assert main(["upload", str(f), "--connect", at, "-q"]) == 0  # right after a download: not busy
        assert main(["clear", "--connect", at, "--type", "all", "-q"]) == 0


@pytest.mark.timeout(90)
def test_the_flagged_item_becomes_current_and_set_current_falls_back_to_the_message():
    """PX4 makes the item flagged ``current`` in an upload the current one at commit, and keeps
    its index when none is flagged (handle_mission_item_both: _transfer_current_seq;
    MissionBase::updateMavlinkMission). MAV_CMD_DO_SET_MISSION_CURRENT is UNSUPPORTED in this
    PX4 (Commander::handle_command default branch; added after early 2026): the client falls
    back to MISSION_SET_CURRENT, confirmed by MISSION_CURRENT."""
    with linked(px4_sitl()) as (sitl, link):
        c = client(link)
        flagged = Mission(tuple(replace(it, current=int(it.seq == 3)) for it in MISSION_PX4.items))
        c.upload(flagged, verify=True)
        m = link.recv(5.0, ("MISSION_CURRENT",), lambda m: m.seq == 3)
        assert m is not None
        assert c.set_current(2).operation == "set_current"
        assert link.watch.progress.seq == 2
        with pytest.raises(CommandError) as e:
            commands.send_command(link, mav.MAV_CMD_DO_SET_MISSION_CURRENT, (1, 0))
        assert e.value.result == mav.MAV_RESULT_UNSUPPORTED
        unflagged = Mission(tuple(replace(it, current=0, z=it.z + 1.0) for it in MISSION_PX4.items))
        c.upload(unflagged, verify=True)
        link.idle(1.0)
        assert link.watch.progress.seq == 2  # kept


@pytest.mark.timeout(90)
def test_mission_start_arms_and_takes_over_from_hold():
    """PX4's MISSION_START arms the vehicle and switches it to AUTO.MISSION by itself, from any
    mode, Hold included (Commander::handle_command VEHICLE_CMD_MISSION_START): so mavplan sends
    it once, on the ground, never in flight."""
    with linked(px4_sitl()) as (sitl, link):
        client(link).upload(MISSION_PX4, verify=True)
        commands.set_mode(link, "LOITER")
        assert not link.watch.armed
        deadline = time.monotonic() + 30
        while True:  # until the pre-arm checks pass (~4 s of PX4's time)
            try:
                commands.mission_start(link)
                break
            except CommandError:
                assert time.monotonic() < deadline
                link.idle(0.5)
        link.idle(1.0)
        assert link.watch.armed and link.watch.in_mission


@pytest.mark.timeout(90)
def test_an_interrupted_upload_leaves_the_old_mission_and_a_repeat_of_the_last_item_is_acked():
    """PX4 commits an upload only when its last item came (two dataman slots) and drops it 5 s
    of its time after the last message (mavlink_mission.cpp); an item sent again after the final
    ACK is answered with the ACK again (handle_mission_item_both, the IDLE branch)."""
    with linked(px4_sitl()) as (sitl, link):
        c = client(link)
        c.upload(MISSION_PX4, verify=True)
        new = Mission(tuple(replace(it, z=it.z + 9.0) for it in MISSION_PX4.items))
        link.mav.mission_count_send(link.target_system, link.target_component, len(new), MISSION)
        for _ in range(3):
            m = link.recv(3.0, ("MISSION_REQUEST_INT", "MISSION_REQUEST"))
            assert m is not None and m.get_type() == "MISSION_REQUEST_INT"
            c._send_item(new[m.seq])
        link.idle(1.5)  # > 5 s of PX4's time at x10
        held = c.download(MISSION)
        assert [it.z for it in held] == [it.z for it in MISSION_PX4]
        c.upload(new, verify=True)
        c._send_item(new[len(new) - 1])
        m = link.recv(3.0, ("MISSION_ACK",))
        assert m is not None and m.type == mav.MAV_MISSION_ACCEPTED


@pytest.mark.timeout(60)
def test_fence_and_arming_wait_for_readiness():
    """A fence of the scenario verifies (GLOBAL_INT, autocontinue 0); arming is TEMPORARILY
    REJECTED until the estimator is ready (~4 s of PX4's time) and the retry gets there."""
    with linked(px4_sitl()) as (sitl, link):
        c = client(link)
        assert c.upload(fence_from_scenario(SHORT), verify=True).verified
        assert len(c.download(FENCE)) == len(SHORT.threats) and len(c.download(RALLY)) == 0
        commands.arm(link, wait_s=30.0)
        assert link.watch.armed
        commands.disarm(link)
