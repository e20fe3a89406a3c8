"""The simulated vehicle as ArduCopter and ArduPlane, row by row of ``docs/link.md``: each test
talks to it over UDP on 127.0.0.1 as a bare ground station (tests/simgcs.py) and cites the
ArduPilot source and the measurement on its SITL (docs/measured-ardupilot.md, "AP row N")."""

from __future__ import annotations

import time

import pytest
from pymavlink.dialects.v20 import common as mav
from simgcs import HOME, RTL, TAKEOFF, Gcs, ap_mission, item, vehicle, wait_state

from mavplan.mission.items import FENCE, MISSION, RALLY, Mission

C = mav
FAST = dict(readiness=False)


def ten(z: float) -> Mission:
    return ap_mission(*[item(i, north_m=10.0 * i, z=z) for i in range(1, 10)])


@pytest.mark.timeout(10)
@pytest.mark.parametrize("kind, mav_type, mode", [("copter", 2, 0), ("plane", 1, 0)])
def test_heartbeat_type_and_boot_mode(kind, mav_type, mode):
    """HEARTBEAT.type of the kind (autopilots.MAV_TYPE_OF), Copter boots in STABILIZE (0),
    Plane in MANUAL (0) (AP row 3: mode numbers confirmed by HEARTBEAT)."""
    with vehicle(flavour="ardupilot", vehicle=kind, **FAST) as v, Gcs(v) as g:
        hb = g.recv("HEARTBEAT", 2.0)
        assert (hb.type, hb.autopilot, hb.custom_mode) == (mav_type, C.MAV_AUTOPILOT_ARDUPILOTMEGA, mode)


@pytest.mark.timeout(15)
@pytest.mark.parametrize(
    "count, expect", [(10, [22] * 4 + [11] * 5), (6, [22, 22, 11, 11, 11]), (14, [22] * 2 + [11] * 7)]
)
def test_an_interrupted_upload_leaves_new_items_over_the_old_ones(count, expect):
    """MissionItemProtocol::handle_mission_count truncates (AP_Mission::truncate only shrinks),
    handle_mission_item writes each item (replace_item / append_item): AP row 6(a), measured
    [home, 22 x4, 11 x5], [home, new, new, old, old, old], count 10 for a longer upload cut early."""
    with vehicle(vehicle="copter", upload_timeout_s=0.5, **FAST) as v, Gcs(v) as g:
        assert g.upload(ten(11.0)).type == C.MAV_MISSION_ACCEPTED
        new = ap_mission(*[item(i, north_m=10.0 * i, z=22.0) for i in range(1, count)])
        r = g.upload(new, stop_after=len([e for e in expect if e == 22]) + 1)
        assert r.get_type() == "MISSION_REQUEST"  # ArduPilot asks with the legacy request
        ack = g.recv("MISSION_ACK", 3.0)
        assert ack.type == C.MAV_MISSION_OPERATION_CANCELLED and g.text_seen("Mission upload timeout")
        assert [it.z for it in v.mission(MISSION).items[1:]] == expect


@pytest.mark.timeout(15)
def test_upload_timers_are_simulated_seconds_and_a_gcs_cancel_is_ignored():
    """MissionItemProtocol::update: re-request after 1000 ms, give up 8000 ms after the last
    item (AP row 6(c): 7 re-requests, ACK 15 at 8.0 s sim); the GCS's MISSION_ACK is "not used"
    (AP row 6(b)). At x6: re-requests 1/6 s apart, give-up at 1.33 s wall."""
    with vehicle(speedup=6.0, **FAST) as v, Gcs(v) as g:
        g.upload(ten(11.0), stop_after=2)
        t0 = time.monotonic()
        g.mav.mission_ack_send(1, 1, C.MAV_MISSION_OPERATION_CANCELLED, MISSION)
        requests = g.collect(1.0, ("MISSION_REQUEST",))
        assert 4 <= len(requests) <= 7 and {r.seq for r in requests} == {2}
        ack = g.recv("MISSION_ACK", 2.0)
        assert ack.type == C.MAV_MISSION_OPERATION_CANCELLED
        assert 1.1 < time.monotonic() - t0 < 1.8


@pytest.mark.timeout(10)
def test_during_an_upload_others_are_denied_the_sender_restarts_and_count_0_clears():
    """handle_mission_count (another sender DENIED, the same restarts), handle_mission_request_list
    and MISSION_CLEAR_ALL DENIED while receiving (AP row 6(a): ACK 14; the code's clear says
    ERROR, the binary 14); an item out of order INVALID_SEQUENCE (AP row 6(b))."""
    with vehicle(**FAST) as v, Gcs(v) as g, Gcs(v, sysid=254) as other:
        g.upload(ten(11.0))
        g.upload(ten(22.0), stop_after=2)
        other.mav.mission_request_list_send(1, 1, MISSION)
        assert other.recv("MISSION_ACK", 2.0).type == C.MAV_MISSION_DENIED
        other.mav.mission_clear_all_send(1, 1, MISSION)
        assert other.recv("MISSION_ACK", 2.0).type == C.MAV_MISSION_DENIED
        other.mav.mission_count_send(1, 1, 3, MISSION)
        assert other.recv("MISSION_ACK", 2.0).type == C.MAV_MISSION_DENIED
        g.send_item(ten(22.0)[5])  # out of order
        assert g.recv("MISSION_ACK", 2.0).type == C.MAV_MISSION_INVALID_SEQUENCE
        assert g.upload(ten(33.0)).type == C.MAV_MISSION_ACCEPTED  # the same sender restarts
        assert [it.z for it in v.mission(MISSION).items[1:]] == [33.0] * 9
        g.mav.mission_count_send(1, 1, 0, MISSION)
        assert g.recv("MISSION_ACK", 2.0).type == C.MAV_MISSION_ACCEPTED and len(v.mission(MISSION)) == 0


@pytest.mark.timeout(10)
def test_an_item_after_the_end_is_an_error():
    """GCS_MAVLINK::handle_mission_item: not receiving -> MISSION_ERROR (AP row 7)."""
    with vehicle(**FAST) as v, Gcs(v) as g:
        m = ten(11.0)
        assert g.upload(m).type == C.MAV_MISSION_ACCEPTED
        g.send_item(m[9])
        assert g.recv("MISSION_ACK", 2.0).type == C.MAV_MISSION_ERROR
        assert v.holds(m)


@pytest.mark.timeout(10)
def test_write_partial_list():
    """handle_mission_write_partial_list: start <= count, end <= count, end >= start, else
    ERROR + "Flight plan update rejected"; seq == count appends (AP row 6(e))."""
    with vehicle(**FAST) as v, Gcs(v) as g:
        g.upload(ten(11.0))
        g.mav.mission_write_partial_list_send(1, 1, 3, 4, MISSION)
        for seq in (3, 4):
            r = g.recv("MISSION_REQUEST", 2.0)
            assert r.seq == seq
            g.send_item(item(seq, north_m=99.0, z=44.0))
        assert g.recv("MISSION_ACK", 2.0).type == C.MAV_MISSION_ACCEPTED
        assert [it.z for it in v.mission(MISSION).items[1:6]] == [11.0, 11.0, 44.0, 44.0, 11.0]
        g.mav.mission_write_partial_list_send(1, 1, 10, 10, MISSION)
        assert g.recv("MISSION_REQUEST", 2.0).seq == 10
        g.send_item(item(10, z=55.0))
        assert g.recv("MISSION_ACK", 2.0).type == C.MAV_MISSION_ACCEPTED and len(v.mission(MISSION)) == 11
        for start, end in ((12, 13), (5, 3)):
            g.mav.mission_write_partial_list_send(1, 1, start, end, MISSION)
            assert g.recv("MISSION_ACK", 2.0).type == C.MAV_MISSION_ERROR
        assert g.text_seen("Flight plan update rejected")


@pytest.mark.timeout(10)
def test_no_space_before_ready_then_ready():
    """MissionItemProtocol::handle_mission_count: count > max_items() (0 before AP_Mission is
    ready) -> NO_SPACE + "Only 0 items are supported"; "ArduPilot Ready" at ~2.5 s sim (AP row 10)."""
    with vehicle(vehicle="copter", speedup=5.0) as v, Gcs(v) as g:
        assert g.upload(ten(11.0)).type == C.MAV_MISSION_NO_SPACE
        assert g.text_seen("Only 0 items are supported")
        assert g.text_seen("ArduPilot Ready", 3.0)
        assert v.sim_now() >= 2.5
        assert g.upload(ten(11.0)).type == C.MAV_MISSION_ACCEPTED


@pytest.mark.timeout(10)
def test_item_0_is_home_and_an_uploaded_item_0_never_changes_it():
    """AP_Mission::read_cmd_from_storage (index 0 = AHRS home), get_item ("always allow HOME to
    be read"): frame GLOBAL, z = home AMSL; zeros before home is set; an empty mission lists
    count 0 (AP row 9, row 1)."""
    with vehicle(vehicle="copter", speedup=50.0) as v, Gcs(v) as g:
        g.mav.mission_request_int_send(1, 1, 0, MISSION)
        it = g.recv("MISSION_ITEM_INT", 2.0)
        assert (it.x, it.y, it.z, it.frame) == (0, 0, 0.0, C.MAV_FRAME_GLOBAL)  # home not set yet
        wait_state(v, lambda s: s.home is not None, 3.0, "home")  # ~19.8 s sim
        assert g.download() == []  # count 0
        far = ap_mission(item(1, z=30.0))
        far = Mission.renumbered([item(0, north_m=2000.0, z=999.0, frame=C.MAV_FRAME_GLOBAL), far[1]], MISSION)
        assert g.upload(far).type == C.MAV_MISSION_ACCEPTED
        got = g.download()
        assert (got[0].x, got[0].y, got[0].z, got[0].frame) == (round(HOME[0] * 1e7), round(HOME[1] * 1e7), 488.0, 0)
        assert v.state().home.lat_deg == HOME[0]


@pytest.mark.timeout(15)
@pytest.mark.parametrize("kind, after_clear", [("copter", 0), ("plane", 1)])
def test_plane_lists_home_again_after_a_clear_copter_does_not(kind, after_clear):
    """ArduPlane moves home to its GPS position every ~6 s sim while disarmed (Plane::update_home,
    AP_AHRS::set_home -> AP_Mission::write_home_to_storage): an empty mission then lists item 0,
    home, count 1 -- at home set and again after a clear, measured on ArduPlane SITL 4.7.0-dev
    (count 0 -> 1 at home set ~9.3 s sim, and 1.5-4.5 s sim after each clear; HOME_POSITION every
    6.0 s). ArduCopter sets home once: a cleared mission stays count 0."""
    with vehicle(vehicle=kind, speedup=10.0) as v, Gcs(v) as g:
        wait_state(v, lambda s: s.home is not None, 4.0, "home")  # 10 / 19.8 s sim
        time.sleep(0.1)
        assert len(g.download()) == after_clear
        assert g.upload(ap_mission(item(1, z=30.0))).type == C.MAV_MISSION_ACCEPTED
        g.mav.mission_clear_all_send(1, 1, MISSION)
        assert g.recv("MISSION_ACK", 2.0).type == C.MAV_MISSION_ACCEPTED
        assert g.download() == []  # at once: cleared
        time.sleep(6.5 / 10.0)  # one home update later
        got = g.download()
        assert len(got) == after_clear
        if got:
            assert (got[0].x, got[0].y, got[0].frame) == (round(HOME[0] * 1e7), round(HOME[1] * 1e7), 0)


@pytest.mark.timeout(10)
def test_fence_is_atomic_and_rally_is_not():
    """MissionItemProtocol_Fence buffers and writes in complete(); MissionItemProtocol_Rally
    truncates and writes each point (append_item/replace_item). AP row 2: a failed fence keeps
    the previous one."""
    circles = lambda n, r: Mission.renumbered(
        [item(i, C.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, north_m=50.0 * i, z=0.0, param1=r, mission_type=FENCE)
         for i in range(n)], FENCE)  # fmt: skip
    rally = lambda n, z: Mission.renumbered(
        [item(i, C.MAV_CMD_NAV_RALLY_POINT, north_m=50.0 * i, z=z, mission_type=RALLY) for i in range(n)], RALLY
    )
    with vehicle(upload_timeout_s=0.3, **FAST) as v, Gcs(v) as g:
        g.upload(circles(4, 100.0))
        g.upload(circles(4, 200.0), stop_after=2)
        assert g.recv("MISSION_ACK", 2.0).type == C.MAV_MISSION_OPERATION_CANCELLED
        assert [it.param1 for it in v.mission(FENCE).items] == [100.0] * 4
        g.upload(rally(4, 60.0))
        g.upload(rally(4, 70.0), stop_after=2)
        assert g.recv("MISSION_ACK", 2.0).type == C.MAV_MISSION_OPERATION_CANCELLED
        assert [it.z for it in v.mission(RALLY).items] == [70.0, 70.0, 60.0, 60.0]


@pytest.mark.timeout(10)
def test_a_circles_only_fence_replacing_a_polygon_vanishes_3_s_later():
    """AC_PolyFence_loader::write_fence sets FENCE_TOTAL 0 below 3 polygon vertices and update()
    formats the fence when the total drops to 0 (AP row 2, r02c: poly -> circle ends at 0)."""
    poly = Mission.renumbered(
        [item(i, C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION, north_m=100.0 * (i % 2), east_m=100.0 * (i // 2),
              z=0.0, param1=4, mission_type=FENCE) for i in range(4)], FENCE)  # fmt: skip
    circle = Mission.renumbered([item(0, C.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, z=0.0, param1=50.0, mission_type=FENCE)],
                                FENCE)  # fmt: skip
    with vehicle(speedup=10.0, **FAST) as v, Gcs(v) as g:
        g.upload(poly)
        assert g.upload(circle).type == C.MAV_MISSION_ACCEPTED and len(v.mission(FENCE)) == 1
        wait_state(v, lambda s: len(v.mission(FENCE)) == 0, 2.0, "the fence erased")
        g.upload(circle)  # from an empty fence it stays
        time.sleep(0.5)
        assert len(v.mission(FENCE)) == 1


def _copter_mission(takeoff: bool = True) -> Mission:
    first = item(1, TAKEOFF, z=30.0) if takeoff else item(1, north_m=100.0, z=30.0)
    return ap_mission(first, item(2, north_m=200.0), item(3, north_m=200.0, east_m=200.0), item(4, RTL, z=0.0))


@pytest.mark.timeout(10)
def test_copter_arming_in_auto_and_auto_without_takeoff():
    """ModeAuto::allows_arming (AUTO_OPTIONS bit 0) -> FAILED "Arm: AUTO mode not armable";
    ModeAuto::init: armed on the ground without a NAV_TAKEOFF first -> FAILED "Auto: Missing
    Takeoff Cmd" (AP row 4)."""
    with vehicle(vehicle="copter", **FAST) as v, Gcs(v) as g:
        g.upload(_copter_mission(takeoff=False))
        assert g.command(C.MAV_CMD_DO_SET_MODE, 1, 3) == C.MAV_RESULT_ACCEPTED  # AUTO disarmed: fine
        assert g.command(C.MAV_CMD_COMPONENT_ARM_DISARM, 1) == C.MAV_RESULT_FAILED
        assert g.text_seen("Arm: AUTO mode not armable")
        assert g.command(C.MAV_CMD_DO_SET_MODE, 1, 4) == C.MAV_RESULT_ACCEPTED  # GUIDED
        assert g.command(C.MAV_CMD_COMPONENT_ARM_DISARM, 1) == C.MAV_RESULT_ACCEPTED
        assert g.command(C.MAV_CMD_DO_SET_MODE, 1, 3) == C.MAV_RESULT_FAILED
        assert g.text_seen("Auto: Missing Takeoff Cmd")
        assert g.command(C.MAV_CMD_MISSION_START, 0, 0) == C.MAV_RESULT_FAILED
    with vehicle(vehicle="copter", auto_options=1, **FAST) as v, Gcs(v) as g:
        g.upload(_copter_mission())
        assert g.command(C.MAV_CMD_DO_SET_MODE, 1, 3) == C.MAV_RESULT_ACCEPTED
        assert g.command(C.MAV_CMD_COMPONENT_ARM_DISARM, 1) == C.MAV_RESULT_ACCEPTED


@pytest.mark.timeout(15)
def test_copter_waits_for_mission_start_and_disarms_10_s_after_arming():
    """Takeoff waits for auto_armed (ModeAuto::takeoff_run); DISARM_DELAY 10 s (AP row 4:
    "it does not take off ... auto-disarms after exactly 10 s sim"); MISSION_START sets
    auto_armed and takes off (handle_MAV_CMD_MISSION_START; AP row 5), p1/p2 non-zero DENIED."""
    with vehicle(vehicle="copter", speedup=10.0, **FAST) as v, Gcs(v) as g:
        g.upload(_copter_mission())
        g.command(C.MAV_CMD_DO_SET_MODE, 1, 4)
        g.command(C.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        t0 = v.sim_now()
        assert g.command(C.MAV_CMD_DO_SET_MODE, 1, 3) == C.MAV_RESULT_ACCEPTED
        s = wait_state(v, lambda s: not s.armed, 3.0, "auto-disarm")
        assert s.alt_m == 0 and s.mode == "AUTO" and 9.5 <= v.sim_now() - t0 <= 12.0
        assert g.command(C.MAV_CMD_MISSION_START, 3, 0) == C.MAV_RESULT_DENIED
        g.command(C.MAV_CMD_COMPONENT_ARM_DISARM, 1, 21196)  # force: armed in AUTO
        assert g.command(C.MAV_CMD_MISSION_START, 0, 0) == C.MAV_RESULT_ACCEPTED
        wait_state(v, lambda s: s.alt_m > 1.0, 3.0, "take-off")


@pytest.mark.timeout(20)
def test_copter_mission_current_through_a_flight():
    """GCS_MAVLINK::send_mission_current / mission_state (AP row 5): total = count - 1; NOT_STARTED
    outside AUTO with the seq kept, ACTIVE in AUTO, after the RTL item lands and disarms seq 0,
    COMPLETE, mission_mode 1; MISSION_ITEM_REACHED once per NAV item, on every link (AP row 8)."""
    with vehicle(vehicle="copter", speedup=200.0, **FAST) as v, Gcs(v) as g, Gcs(v, sysid=250) as passive:
        g.upload(_copter_mission())
        c = g.ask_current()
        assert (c.seq, c.total, c.mission_state, c.mission_mode) == (0, 4, 2, 0)
        assert g.command(C.MAV_CMD_MISSION_START, 0, 0) == C.MAV_RESULT_ACCEPTED  # AUTO, disarmed
        c = g.ask_current()
        assert (c.seq, c.mission_state, c.mission_mode) == (1, 3, 1)
        g.command(C.MAV_CMD_DO_SET_MODE, 1, 4)
        g.command(C.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        g.command(C.MAV_CMD_MISSION_START, 0, 0)
        wait_state(v, lambda s: s.current_seq == 3, 5.0, "item 3")
        g.command(C.MAV_CMD_DO_SET_MODE, 1, 5)  # LOITER
        c = g.ask_current()
        assert (c.seq, c.mission_state, c.mission_mode) == (3, 2, 0)
        g.command(C.MAV_CMD_MISSION_START, 0, 0)  # resumes at 3
        s = wait_state(v, lambda s: s.mission_state == "COMPLETE", 10.0, "the end")
        assert not s.armed and s.mode == "AUTO"
        c = g.ask_current()
        assert (c.seq, c.mission_state, c.mission_mode) == (0, 5, 1)
        reached = [m.seq for m in passive.collect(0.3, ("MISSION_ITEM_REACHED",))]
        assert reached == [1, 2, 3, 4]


@pytest.mark.timeout(15)
def test_copter_in_flight_upload_restarts_the_current_command():
    """ModeAuto::run: mis_change_detector -> restart_current_nav_cmd, "Auto mission changed,
    restarted command"; the vehicle turns to the new item at the kept index (AP row 6(d))."""
    with vehicle(vehicle="copter", speedup=20.0, **FAST) as v, Gcs(v) as g:
        m = _copter_mission()
        g.upload(m)
        g.command(C.MAV_CMD_DO_SET_MODE, 1, 4)
        g.command(C.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        g.command(C.MAV_CMD_MISSION_START, 0, 0)
        wait_state(v, lambda s: s.current_seq == 2, 5.0, "item 2")
        moved = Mission.renumbered([m[0], m[1], item(2, east_m=-300.0), *m.items[3:]], MISSION)
        assert g.upload(moved).type == C.MAV_MISSION_ACCEPTED
        assert g.text_seen("Auto mission changed, restarted command")
        wait_state(v, lambda s: s.lon_deg < HOME[1] - 1e-4 and s.current_seq == 2, 5.0, "flying west to the new 2")


@pytest.mark.timeout(15)
def test_plane_takes_off_in_auto_only_with_a_takeoff_and_rtl_item_switches_to_rtl():
    """ArduPlane: arming in AUTO allowed; NAV_TAKEOFF first takes off at once, without one it
    does not move (Plane::suppress_throttle); AUTO with no mission -> RTL
    (Plane::exit_mission_callback); an RTL item sets mode RTL (Plane::start_command), no
    MISSION_ITEM_REACHED for it, state NOT_STARTED (AP rows 3, 4, 5, 11)."""
    with vehicle(vehicle="plane", **FAST) as v, Gcs(v) as g:
        assert g.command(C.MAV_CMD_DO_SET_MODE, 1, 10) == C.MAV_RESULT_ACCEPTED
        assert g.text_seen("Mission complete, changing mode to RTL") and wait_state(v, lambda s: s.mode == "RTL", 1)
    with vehicle(vehicle="plane", speedup=20.0, **FAST) as v, Gcs(v) as g:
        g.upload(ap_mission(item(1, north_m=700.0), item(2, RTL, z=0.0)))
        g.command(C.MAV_CMD_DO_SET_MODE, 1, 10)
        assert g.command(C.MAV_CMD_COMPONENT_ARM_DISARM, 1) == C.MAV_RESULT_ACCEPTED
        time.sleep(0.25)  # 5 s simulated
        s = v.state()
        assert s.armed and s.alt_m == 0 and s.groundspeed_m_s == 0
    with vehicle(vehicle="plane", speedup=100.0, **FAST) as v, Gcs(v) as g:
        g.upload(ap_mission(item(1, TAKEOFF, z=30.0), item(2, north_m=700.0), item(3, RTL, z=0.0)))
        g.command(C.MAV_CMD_DO_SET_MODE, 1, 10)
        g.command(C.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        s = wait_state(v, lambda s: s.mode == "RTL", 5.0, "RTL")
        assert s.mission_state == "NOT_STARTED" and s.current_seq == 3
        time.sleep(0.3)
        assert 3 not in [m.seq for m in g.collect(0.2, ("MISSION_ITEM_REACHED",))] and 3 not in v.state().reached
        assert v.state().mission_state != "COMPLETE"


@pytest.mark.timeout(10)
def test_set_current_command_and_message():
    """handle_command_do_set_mission_current: valid -> ACCEPTED + MISSION_CURRENT, out of range
    DENIED, param1 0 -> 1, param2 1 resets (ACTIVE); handle_mission_set_current: no ACK, an
    immediate MISSION_CURRENT echoing the seq, out of range ignored (AP row 10)."""
    with vehicle(vehicle="copter", **FAST) as v, Gcs(v) as g:
        g.upload(_copter_mission())
        assert g.command(C.MAV_CMD_DO_SET_MISSION_CURRENT, 3) == C.MAV_RESULT_ACCEPTED
        assert g.recv("MISSION_CURRENT", 1.0).seq == 3
        assert g.command(C.MAV_CMD_DO_SET_MISSION_CURRENT, 99) == C.MAV_RESULT_DENIED
        assert g.command(C.MAV_CMD_DO_SET_MISSION_CURRENT, 0) == C.MAV_RESULT_ACCEPTED
        assert g.recv("MISSION_CURRENT", 1.0).seq == 1
        assert g.command(C.MAV_CMD_DO_SET_MISSION_CURRENT, 2, 1) == C.MAV_RESULT_ACCEPTED
        c = g.recv("MISSION_CURRENT", 1.0)
        assert (c.seq, c.mission_state, c.mission_mode) == (2, 3, 0)
        g.mav.mission_set_current_send(1, 1, 4)
        assert g.recv("MISSION_CURRENT", 1.0).seq == 4
        g.mav.mission_set_current_send(1, 1, 99)
        assert g.recv(("MISSION_CURRENT", "COMMAND_ACK", "MISSION_ACK"), 0.3) is None


@pytest.mark.timeout(10)
def test_do_set_mode_needs_the_custom_flag_and_every_mode_is_taken_disarmed():
    """GCS_MAVLINK::handle_command_do_set_mode: param1 without CUSTOM_MODE_ENABLED -> DENIED;
    Copter::set_mode ignores the checks when disarmed (AP row 3)."""
    with vehicle(vehicle="copter", speedup=50.0, **FAST) as v, Gcs(v) as g:
        assert g.command(C.MAV_CMD_DO_SET_MODE, 0, 4) == C.MAV_RESULT_DENIED
        for number in (0, 2, 3, 4, 5, 6, 9, 16, 17):
            assert g.command(C.MAV_CMD_DO_SET_MODE, 1, number) == C.MAV_RESULT_ACCEPTED
            assert g.recv("HEARTBEAT", 2.0, lambda m, n=number: m.custom_mode == n) is not None
        assert g.command(C.MAV_CMD_DO_SET_MODE, 1, 99) == C.MAV_RESULT_FAILED


@pytest.mark.timeout(10)
def test_copter_streams_nothing_until_asked_plane_1_hz():
    """GCS_MAVLink_Parameters.cpp default stream rates (Copter 0, Plane 1 Hz: AP row 8);
    set_mavlink_message_id_interval in simulated time, unknown id DENIED; REQUEST_MESSAGE of
    HOME_POSITION before home ACK 0 and nothing (handle_command_request_message, AP row 9)."""
    with vehicle(vehicle="copter", speedup=10.0) as v, Gcs(v) as g:
        assert g.command(C.MAV_CMD_REQUEST_MESSAGE, 242) == C.MAV_RESULT_ACCEPTED
        got = {m.get_type() for m in g.collect(0.4, ("GLOBAL_POSITION_INT", "MISSION_CURRENT", "HOME_POSITION"))}
        assert got == set()
        assert g.command(C.MAV_CMD_SET_MESSAGE_INTERVAL, 9999, 1e6) == C.MAV_RESULT_DENIED
        assert g.command(C.MAV_CMD_SET_MESSAGE_INTERVAL, 42, 1e6) == C.MAV_RESULT_ACCEPTED  # 1 s sim = 0.1 s wall
        n = len(g.collect(0.6, ("MISSION_CURRENT",)))
        assert 4 <= n <= 8
        assert g.command(C.MAV_CMD_REQUEST_MESSAGE, 148) == C.MAV_RESULT_ACCEPTED
        assert g.recv("AUTOPILOT_VERSION", 1.0).flight_sw_version == 0x04070000
    with vehicle(vehicle="plane", speedup=10.0, **FAST) as v, Gcs(v) as g:
        n = len(g.collect(0.6, ("GLOBAL_POSITION_INT",)))
        assert 4 <= n <= 8


@pytest.mark.timeout(15)
@pytest.mark.parametrize("kind, home_s, arm_s", [("copter", 19.8, 42.5), ("plane", 10.06, 23.5)])
def test_readiness_home_and_arming(kind, home_s, arm_s):
    """r10_readiness (AP row 10): home at ~19.8 s (Copter) / ~10.1 s (Plane) sim, arming FAILED
    with an "Arm: ..." text until ~42.9 / ~23.5 s sim, then ACCEPTED."""
    with vehicle(vehicle=kind, speedup=50.0) as v, Gcs(v) as g:
        assert g.command(C.MAV_CMD_COMPONENT_ARM_DISARM, 1) == C.MAV_RESULT_FAILED
        assert any(t.startswith("Arm: ") for t in g.texts) or g.recv("STATUSTEXT", 1.0, lambda m: "Arm:" in m.text)
        g.recv("HOME_POSITION", 3.0)
        assert home_s - 0.5 <= v.sim_now() <= home_s + 5.0
        while g.command(C.MAV_CMD_COMPONENT_ARM_DISARM, 1) != C.MAV_RESULT_ACCEPTED:
            assert v.sim_now() < arm_s + 5.0
            time.sleep(0.02)
        assert v.sim_now() >= arm_s
