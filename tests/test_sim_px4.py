"""The simulated vehicle as PX4 (multicopter and fixed wing), row by row of ``docs/link.md``:
each test talks to it over UDP on 127.0.0.1 as a bare ground station (tests/simgcs.py) and
cites PX4's source and the measurement on its SIH SITL (docs/measured-px4.md, "PX4 row N")."""

from __future__ import annotations

import time

import pytest
from pymavlink.dialects.v20 import common as mav
from simgcs import LAND, RTL, TAKEOFF, Gcs, item, mission, vehicle, wait_state

from mavplan.mission.items import MISSION, Mission

C = mav
FAST = dict(flavour="px4", readiness=False)
AUTO_MISSION, HOLD = (1, 4, 4), (1, 4, 3)


def quad_mission(z: float = 30.0) -> Mission:
    return mission(
        item(0, TAKEOFF, z=z), item(1, north_m=250.0, z=z), item(2, north_m=250.0, east_m=300.0, z=z),
        item(3, east_m=300.0, z=z), item(4, RTL, z=0.0),
    )  # fmt: skip


@pytest.mark.timeout(10)
def test_atomic_upload_timeout_and_busy_download():
    """mavlink_mission.cpp: MISSION_REQUEST_INT, re-request every 250 ms, give up 5 s after the
    last message with "Operation timeout" and no ACK, the old mission kept (two dataman slots);
    a download meanwhile gets no MISSION_COUNT, "Mission download request ignored, already
    active" (PX4 row 3). At x10: 25 ms and 0.5 s, floored to 1 s of wall time."""
    with vehicle(speedup=10.0, **FAST) as v, Gcs(v) as g:
        old = quad_mission(25.0)
        assert g.upload(old).type == C.MAV_MISSION_ACCEPTED
        r = g.upload(quad_mission(77.0), stop_after=2)
        assert r.get_type() == "MISSION_REQUEST_INT"
        t0 = time.monotonic()
        g.mav.mission_request_list_send(1, 1, MISSION)
        assert g.recv("MISSION_COUNT", 0.3) is None
        assert g.text_seen("Mission download request ignored, already active")
        assert g.text_seen("Operation timeout", 2.0) and 0.9 < time.monotonic() - t0 < 1.6
        assert g.recv("MISSION_ACK", 0.2) is None and v.holds(old)


@pytest.mark.timeout(10)
def test_cancel_and_repeated_counts():
    """handle_mission_ack: the partner's OPERATION_CANCELLED ends the upload silently;
    handle_mission_count in GETLIST: before item 0 a repeat re-sends request 0, after items ERROR
    "WPM: REJ. CMD: Busy" and the transfer stays open (PX4 row 3)."""
    with vehicle(**FAST) as v, Gcs(v) as g:
        old = quad_mission(25.0)
        g.upload(old)
        g.upload(quad_mission(77.0), stop_after=1)
        g.mav.mission_ack_send(1, 1, C.MAV_MISSION_OPERATION_CANCELLED, MISSION)
        assert g.recv(("MISSION_ACK", "MISSION_REQUEST_INT"), 0.2) is None and v.holds(old)
        g.mav.mission_count_send(1, 1, 5, MISSION)
        assert g.recv("MISSION_REQUEST_INT", 1.0).seq == 0
        g.mav.mission_count_send(1, 1, 5, MISSION)
        assert g.recv("MISSION_REQUEST_INT", 1.0).seq == 0
        g.send_item(quad_mission(77.0)[0])
        assert g.recv("MISSION_REQUEST_INT", 1.0).seq == 1
        g.mav.mission_count_send(1, 1, 5, MISSION)
        assert g.recv("MISSION_ACK", 1.0).type == C.MAV_MISSION_ERROR and g.text_seen("WPM: REJ. CMD: Busy")
        assert v.server.busy


@pytest.mark.timeout(10)
def test_busy_after_an_unacknowledged_download_and_resends_after_the_end():
    """After a download PX4 stays in SENDLIST until the GCS's MISSION_ACK: MISSION_COUNT refused
    ("WPM: IGN MISSION_COUNT: Busy"), MISSION_SET_CURRENT ignored ("WPM: IGN WP CURR CMD: Busy")
    (PX4 row 8); the last item sent again after the end -> ACCEPTED, nothing stored, another
    item ERROR "IGN MISSION_ITEM: No transfer" (handle_mission_item_both IDLE, PX4 row 9)."""
    with vehicle(**FAST) as v, Gcs(v) as g:
        m = quad_mission()
        g.upload(m)
        g.send_item(m[4])
        assert g.recv("MISSION_ACK", 1.0).type == C.MAV_MISSION_ACCEPTED
        g.send_item(m[1])
        assert g.recv("MISSION_ACK", 1.0).type == C.MAV_MISSION_ERROR and g.text_seen("No transfer")
        assert len(g.download(ack=False)) == 5
        g.mav.mission_set_current_send(1, 1, 3)
        assert g.text_seen("WPM: IGN WP CURR CMD: Busy") and v.state().current_seq == 0
        g.mav.mission_count_send(1, 1, 5, MISSION)
        assert g.recv("MISSION_ACK", 1.0).type == C.MAV_MISSION_ERROR
        g.mav.mission_ack_send(1, 1, C.MAV_MISSION_ACCEPTED, MISSION)
        time.sleep(0.05)
        g.mav.mission_set_current_send(1, 1, 3)
        wait_state(v, lambda s: s.current_seq == 3, 1.0, "current 3")


@pytest.mark.timeout(10)
def test_the_current_flag_and_an_unchanged_upload():
    """handle_mission_item_both: the last item flagged current wins; none keeps the old index
    clamped (MissionBase::updateMavlinkMission); an upload whose CRC equals the stored one
    (``current`` left out) commits nothing and is still ACCEPTED (PX4 row 4)."""
    with vehicle(**FAST) as v, Gcs(v) as g:
        m = quad_mission()
        g.upload(m)
        g.mav.mission_set_current_send(1, 1, 2)
        wait_state(v, lambda s: s.current_seq == 2, 1.0, "current 2")
        other = mission(*[item(i, north_m=10.0 * i) for i in range(5)])
        g.upload(other)
        assert v.state().current_seq == 2  # kept
        flagged = Mission.renumbered([*other.items[:3], item(3, north_m=31.0, current=1), other[4]], MISSION)
        assert g.upload(flagged).type == C.MAV_MISSION_ACCEPTED
        assert v.state().current_seq == 3
        version = v.state().mission_versions[0]
        again = Mission.renumbered([item(0, current=1), *flagged.items[1:3], item(3, north_m=31.0), other[4]], MISSION)
        assert g.upload(again).type == C.MAV_MISSION_ACCEPTED
        assert v.state().mission_versions[0] == version and v.state().current_seq == 3
        g.upload(mission(item(0, z=5.0), item(1)))
        assert v.state().current_seq == 1  # clamped to the new count


@pytest.mark.timeout(20)
def test_mission_start_arms_flies_and_ends_as_px4():
    """Commander::handle_command MISSION_START: arms ("Armed by mission start"), AUTO.MISSION from
    Hold, param1 the first item; DENIED without a valid mission or param1 out of range (PX4 row
    6); MISSION_CURRENT total 65535 without a mission, 1 -> 2 at the first upload (PX4 row 5);
    REACHED repeated ~10 times at the slow rate and never for the item before RTL; the RTL item
    -> AUTO.RTL, lands, "Disarmed by landing", back in AUTO.LOITER (PX4 rows 7, 10, 13)."""
    with vehicle(speedup=200.0, **FAST) as v, Gcs(v) as g:
        c = g.ask_current()
        assert (c.seq, c.total, c.mission_state, c.mission_mode) == (0, 65535, 1, 2)
        assert g.command(C.MAV_CMD_MISSION_START, 0, 0) == C.MAV_RESULT_DENIED
        g.upload(quad_mission())
        c = g.ask_current()
        assert (c.total, c.mission_state, c.mission_mode) == (5, 2, 2)
        assert g.command(C.MAV_CMD_MISSION_START, 9, 0) == C.MAV_RESULT_DENIED
        assert g.command(C.MAV_CMD_MISSION_START, 0, 0) == C.MAV_RESULT_ACCEPTED
        assert g.text_seen("Armed by mission start")
        hb = g.recv("HEARTBEAT", 1.0, lambda m: m.custom_mode == 0x04040000)
        assert hb.base_mode & C.MAV_MODE_FLAG_SAFETY_ARMED
        deadline = time.monotonic() + 15.0
        while not ((s := v.state()).alt_m == 0 and not s.armed and 4 in s.reached):  # read all the way
            assert time.monotonic() < deadline, s
            g.recv("MISSION_ITEM_REACHED", 0.05)
        assert s.mode == "LOITER" and s.mission_state == "COMPLETE"
        g.collect(0.3, ("MISSION_ITEM_REACHED",))
        seqs = [m.seq for _, m in g.log if m.get_type() == "MISSION_ITEM_REACHED"]
        assert 3 not in seqs and sorted(set(seqs)) == [0, 1, 2, 4]
        assert all(6 <= seqs.count(q) <= 11 for q in (0, 1, 2, 4)), seqs


@pytest.mark.timeout(10)
def test_modes_and_set_current_commands():
    """DO_SET_MODE: ACCEPTED even when nothing changes (PX4 row 7: check the HEARTBEAT); Hold
    mid-mission -> state PAUSED (4), mission_mode 2 (PX4 row 5); DO_SET_MISSION_CURRENT
    UNSUPPORTED in this build (Commander's default branch, PX4 row 8), supported as PR #28105
    when asked; MISSION_SET_CURRENT works when idle."""
    with vehicle(speedup=50.0, **FAST) as v, Gcs(v) as g:
        g.upload(quad_mission())
        assert g.command(C.MAV_CMD_DO_SET_MODE, 0, 4, 4) == C.MAV_RESULT_ACCEPTED  # no custom flag
        assert g.command(C.MAV_CMD_DO_SET_MODE, 1, 9, 0) == C.MAV_RESULT_ACCEPTED  # no such mode
        assert v.state().mode == "LOITER"
        assert g.command(C.MAV_CMD_DO_SET_MISSION_CURRENT, 2) == C.MAV_RESULT_UNSUPPORTED
        g.command(C.MAV_CMD_MISSION_START, 0, 0)
        wait_state(v, lambda s: s.current_seq == 2, 5.0, "item 2")
        assert g.command(C.MAV_CMD_DO_SET_MODE, *HOLD) == C.MAV_RESULT_ACCEPTED
        c = g.ask_current()
        assert (c.seq, c.mission_state, c.mission_mode) == (2, 4, 2)
        assert g.command(C.MAV_CMD_DO_SET_MODE, 1, 3, 0) == C.MAV_RESULT_ACCEPTED  # POSCTL in flight
        assert g.text_seen("currently not available") and v.state().mode == "LOITER"
    with vehicle(px4_set_mission_current=True, **FAST) as v, Gcs(v) as g:
        g.upload(quad_mission())
        assert g.command(C.MAV_CMD_DO_SET_MISSION_CURRENT, 2) == C.MAV_RESULT_ACCEPTED
        assert v.state().current_seq == 2


@pytest.mark.timeout(10)
def test_readiness_arming_disarm_and_texts_need_a_gcs():
    """Arming TEMPORARILY_REJECTED, "Arming denied: ..." until ~4 s sim (PX4 row 12); auto-disarm
    11 s sim after arming without take-off (COM_DISARM_PRFLT); STATUSTEXT only once a GCS
    HEARTBEAT was heard (streams/STATUSTEXT.hpp, PX4 row 0)."""
    with vehicle(flavour="px4", speedup=10.0) as v, Gcs(v, heartbeat=False) as g:
        g.mav.command_long_send(1, 1, C.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        assert g.recv("COMMAND_ACK", 1.0).result == C.MAV_RESULT_TEMPORARILY_REJECTED
        assert g.recv("STATUSTEXT", 0.2) is None  # no GCS heard yet
        g.heartbeat()
        assert g.command(C.MAV_CMD_COMPONENT_ARM_DISARM, 1) == C.MAV_RESULT_TEMPORARILY_REJECTED
        assert g.text_seen("Arming denied")
        while g.command(C.MAV_CMD_COMPONENT_ARM_DISARM, 1) != C.MAV_RESULT_ACCEPTED:
            time.sleep(0.02)
        t0 = v.sim_now()
        assert t0 >= 4.0
        wait_state(v, lambda s: not s.armed, 3.0, "auto-disarm")
        assert 10.5 <= v.sim_now() - t0 <= 13.0 and g.text_seen("Disarmed by auto preflight disarming")


@pytest.mark.timeout(10)
def test_streams_and_set_message_interval():
    """s10 (PX4 row 10): GLOBAL_POSITION_INT 50 Hz sim (capped at 50 a second of wall time),
    MISSION_CURRENT ~1 Hz, HOME_POSITION 0.5 Hz; SET_MESSAGE_INTERVAL works for streams, in
    simulated time, and FAILS for MISSION_CURRENT and MISSION_ITEM_REACHED (not streams)."""
    with vehicle(speedup=10.0, **FAST) as v, Gcs(v) as g:
        got = g.collect(1.0, ("GLOBAL_POSITION_INT", "MISSION_CURRENT", "HOME_POSITION"))  # 10 s simulated
        n = {
            t: sum(1 for m in got if m.get_type() == t)
            for t in ("GLOBAL_POSITION_INT", "MISSION_CURRENT", "HOME_POSITION")
        }
        assert 35 <= n["GLOBAL_POSITION_INT"] <= 55 and 7 <= n["MISSION_CURRENT"] <= 13 and 3 <= n["HOME_POSITION"] <= 7
        assert g.command(C.MAV_CMD_SET_MESSAGE_INTERVAL, 42, 1e6) == C.MAV_RESULT_FAILED
        assert g.command(C.MAV_CMD_SET_MESSAGE_INTERVAL, 46, 1e6) == C.MAV_RESULT_FAILED
        assert g.command(C.MAV_CMD_SET_MESSAGE_INTERVAL, 33, 500000) == C.MAV_RESULT_ACCEPTED  # 2 Hz sim
        assert 8 <= len(g.collect(0.6, ("GLOBAL_POSITION_INT",))) <= 16


@pytest.mark.timeout(10)
def test_fixed_wing_mission_needs_a_landing():
    """rc.fw_defaults MIS_TKO_LAND_REQ 2: no landing, no valid mission (state 1, MISSION_START
    DENIED "Mission start denied! No valid mission"); with a NAV_LAND it starts (PX4 row 13)."""
    with vehicle(vehicle="plane", **FAST) as v, Gcs(v) as g:
        g.upload(mission(item(0, TAKEOFF, north_m=300.0, z=50.0), item(1, north_m=550.0), item(2, RTL, z=0.0)))
        assert g.ask_current().mission_state == 1
        assert g.command(C.MAV_CMD_MISSION_START, 0, 0) == C.MAV_RESULT_DENIED
        assert g.text_seen("No valid mission")
        g.upload(mission(item(0, TAKEOFF, north_m=300.0, z=50.0), item(1, north_m=550.0), item(2, LAND, z=0.0)))
        assert g.ask_current().mission_state == 2
        assert g.command(C.MAV_CMD_MISSION_START, 0, 0) == C.MAV_RESULT_ACCEPTED
