"""Every failure mode of the simulated vehicle (after QGroundControl's MockLink), over loopback:
the client recovers where a retry can, or fails with the named TransferResult within a bounded
time. A PX4 vehicle then holds either the whole new mission or its old one, never a mix (two
storage slots, mavlink_mission.cpp); an ArduPilot vehicle holds what was written before the
fault stopped the upload, since it writes each item as it arrives (MissionItemProtocol.cpp),
as the real one does (measured on SITL, r06abc)."""

from __future__ import annotations

import time

import pytest
from support import wait_until

from mavplan.errors import InputError
from mavplan.mavlink.connection import mavlink, open_mavfile
from mavplan.mavlink.results import MissionTransferError, TransferResult
from mavplan.mission.items import FENCE, MISSION, Mission
from mavplan.sim.faults import DOWNLOAD_FAULTS, UPLOAD_FAULTS, FaultMode, parse_fault
from mavplan.sim.testkit import sample_mission, vehicle_link

CLIENT = dict(timeout_s=0.2, retries=2)  # gives up after 0.6 s without progress
VEHICLE = dict(upload_timeout_s=0.8, request_retry_s=0.08)
BOUND_S = 4.0  # no failure may take longer than this here

T = TransferResult
#: fault -> (result of upload(verify=True) or None for success, mission held afterwards)
EXPECTED = {
    FaultMode.NONE: (None, "new"),
    FaultMode.COUNT_NO_RESPONSE: ({T.TIMEOUT}, "old"),
    FaultMode.COUNT_FIRST_IGNORED: (None, "new"),
    FaultMode.NO_REQUEST_0: ({T.TIMEOUT, T.OPERATION_CANCELLED}, "old"),
    FaultMode.NO_REQUEST_1: ({T.TIMEOUT, T.OPERATION_CANCELLED}, "old"),
    FaultMode.WRONG_SEQ_0: (None, "new"),
    FaultMode.WRONG_SEQ_1: (None, "new"),
    FaultMode.ERROR_ACK_0: ({T.ERROR}, "old"),
    FaultMode.ERROR_ACK_1: ({T.ERROR}, "old"),
    FaultMode.NO_FINAL_ACK: (None, "new"),  # the read-back shows the vehicle has it
    FaultMode.ERROR_FINAL_ACK: ({T.ERROR}, "old"),
    FaultMode.EARLY_ACCEPT: ({T.PROTOCOL_ERROR}, "old"),
    # download faults: the upload itself goes through, its read-back fails or recovers
    FaultMode.LIST_NO_RESPONSE: ({T.TIMEOUT}, "new"),
    FaultMode.LIST_FIRST_IGNORED: (None, "new"),
    FaultMode.READ_NO_ITEM_1: ({T.TIMEOUT}, "new"),
    FaultMode.READ_ITEM_1_FIRST_IGNORED: (None, "new"),
    FaultMode.READ_WRONG_SEQ_1: ({T.PROTOCOL_ERROR}, "new"),
    FaultMode.READ_ERROR_ACK_1: ({T.ERROR}, "new"),
}
#: Where an ArduPilot vehicle differs (the rows of ``docs/link.md``): it writes items as they
#: arrive, so a fault after some items leaves them written; and an item sent again after the
#: end of an upload draws MISSION_ACK ERROR (GCS_MAVLINK::handle_mission_item, "not receiving";
#: measured on SITL, tests/test_sitl_ardupilot.py), which is what the client gets when it
#: resends the last item for a final ACK that never came: it reads back then, and the read-back
#: shows the vehicle has the mission.
ARDUPILOT_EXPECTED = {
    FaultMode.NO_FINAL_ACK: (None, "new"),
    FaultMode.ERROR_FINAL_ACK: ({T.ERROR}, "new"),  # every item was written before the error ACK
    FaultMode.EARLY_ACCEPT: ({T.PROTOCOL_ERROR}, "MIX"),  # items 0..2 written over the old ones
}


def _expected(fault, flavour):
    return ARDUPILOT_EXPECTED.get(fault, EXPECTED[fault]) if flavour == "ardupilot" else EXPECTED[fault]


def test_every_fault_mode_has_an_expectation():
    assert set(EXPECTED) == set(FaultMode)
    assert UPLOAD_FAULTS | DOWNLOAD_FAULTS | {FaultMode.NONE} == set(FaultMode)


def _held(v, old, new, mission_type=MISSION) -> str:
    return "new" if v.holds(new) else "old" if v.holds(old) else "MIX"


@pytest.mark.timeout(10)
@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
@pytest.mark.parametrize("fault", list(FaultMode), ids=lambda f: f.value)
def test_upload_under_fault(fault, flavour):
    expected, held = _expected(fault, flavour)
    with vehicle_link(flavour=flavour, client_kw=CLIENT, **VEHICLE) as (v, link, c):
        old = sample_mission(6, home=flavour == "ardupilot")
        c.upload(old, verify=True)
        v.fault = fault
        new = sample_mission(9, offset=7_000, home=flavour == "ardupilot")
        t = time.monotonic()
        if expected is None:
            rep = c.upload(new, verify=True)
            assert rep.verified
            if fault is FaultMode.NO_FINAL_ACK:
                assert rep.warnings and "no final MISSION_ACK" in rep.warnings[0]
        else:
            with pytest.raises(MissionTransferError) as e:
                c.upload(new, verify=True)
            assert e.value.result in expected, str(e.value)
            assert e.value.result.name in str(e.value)
        assert time.monotonic() - t < BOUND_S
        wait_until(lambda: _held(v, old, new) == held, 1.0, what=f"the vehicle holding the {held} mission")
        # the vehicle is fine afterwards: with the fault gone, an upload goes through
        v.fault = FaultMode.NONE
        assert c.upload(new, verify=True).verified
        assert v.holds(new)


@pytest.mark.timeout(10)
@pytest.mark.parametrize(
    "fault", sorted(UPLOAD_FAULTS - {FaultMode.NO_FINAL_ACK}, key=lambda f: f.value), ids=lambda f: f.value
)
def test_fence_upload_faults_keep_the_old_fence(fault):
    """Fault modes apply to every mission type: a FENCE keeps its old items too (ArduPilot's FENCE
    upload is atomic as well: MissionItemProtocol_Fence buffers and writes in complete())."""
    expected, held = EXPECTED[fault]
    with vehicle_link(client_kw=CLIENT, **VEHICLE) as (v, link, c):
        old, new = sample_mission(5, FENCE), sample_mission(8, FENCE, offset=3_000)
        c.upload(old, verify=True)
        v.fault = fault
        try:
            c.upload(new, verify=True)
            outcome = None
        except MissionTransferError as e:
            outcome = e.result
        assert (outcome is None) == (expected is None)
        wait_until(lambda: _held(v, old, new, FENCE) == held, 1.0, what=f"the vehicle holding the {held} fence")


@pytest.mark.timeout(10)
@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_no_final_ack_without_verify_fails_but_the_vehicle_has_it(flavour):
    """PX4 answers the resent last item with nothing here (the fault keeps its final ACKs);
    ArduPilot answers it MISSION_ACK ERROR, not receiving any more (GCS_MAVLINK::
    handle_mission_item; measured on SITL, tests/test_sitl_ardupilot.py), which the client takes
    as the final ACK lost. Without a read-back both are a TIMEOUT that names the missing ACK;
    both vehicles have the mission."""
    with vehicle_link(flavour=flavour, client_kw=CLIENT, fault="no-final-ack", **VEHICLE) as (v, link, c):
        new = sample_mission(5, home=flavour == "ardupilot")
        with pytest.raises(MissionTransferError) as e:
            c.upload(new, verify=False)
        assert e.value.result is TransferResult.TIMEOUT and "no final MISSION_ACK" in str(e.value)
        assert v.holds(new)


@pytest.mark.timeout(10)
@pytest.mark.parametrize("fault", sorted(DOWNLOAD_FAULTS, key=lambda f: f.value), ids=lambda f: f.value)
def test_download_under_fault(fault):
    expected, _ = EXPECTED[fault]
    with vehicle_link(client_kw=CLIENT, **VEHICLE) as (v, link, c):
        m = sample_mission(7)
        v.set_mission(m)
        v.fault = fault
        t = time.monotonic()
        if expected is None:
            assert c.download(MISSION) == v.profile.stored_mission(m)
        else:
            with pytest.raises(MissionTransferError) as e:
                c.download(MISSION)
            assert e.value.result in expected
        assert time.monotonic() - t < BOUND_S
        assert v.holds(m)


@pytest.mark.timeout(10)
def test_error_ack_carries_the_vehicle_result():
    with vehicle_link(client_kw=CLIENT, fault="error-ack-0", fail_result=mavlink.MAV_MISSION_NO_SPACE, **VEHICLE) as (
        v,
        link,
        c,
    ):
        with pytest.raises(MissionTransferError) as e:
            c.upload(sample_mission(4))
        assert e.value.result is TransferResult.NO_SPACE
        assert "NO_SPACE" in str(e.value)


def test_fault_names_parse():
    assert parse_fault("no_final_ack") is FaultMode.NO_FINAL_ACK
    assert parse_fault(None) is FaultMode.NONE
    with pytest.raises(InputError) as e:
        parse_fault("gremlins", "--fail")
    assert e.value.field == "--fail" and "count-no-response" in str(e.value)


@pytest.mark.timeout(10)
@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_abandoned_upload_times_out_at_the_vehicle(flavour):
    """A ground station that sends MISSION_COUNT and two items, then goes silent. ArduPilot gives
    up after its timeout with MISSION_ACK OPERATION_CANCELLED and keeps the two items it wrote
    over the old ones (MissionItemProtocol::update, handle_mission_item; measured r06abc: "the
    stored mission is a mix"); PX4 drops the upload without an ACK and keeps its old mission
    (mavlink_mission.cpp send(): "Operation timeout"; measured s03)."""
    ap = flavour == "ardupilot"
    with vehicle_link(flavour=flavour, client_kw=CLIENT, **VEHICLE) as (v, link, c):
        old = sample_mission(4, home=ap)
        c.upload(old, verify=True)
        gcs = open_mavfile(v.connect_string, source_system=254, source_component=190)
        try:
            new = sample_mission(6, offset=9_000, home=ap)
            gcs.mav.mission_count_send(1, 1, len(new), MISSION)
            sent, ack = 0, None
            deadline = time.monotonic() + 4.0
            while time.monotonic() < deadline and ack is None and not v.stats.timed_out:
                m = gcs.recv_match(
                    type=["MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"], blocking=True, timeout=0.2
                )
                if m is None:
                    continue
                if m.get_type() == "MISSION_ACK":
                    ack = m
                elif m.seq == sent and sent < 2:
                    it = new[m.seq]
                    gcs.mav.mission_item_int_send(
                        1,
                        1,
                        it.seq,
                        it.frame,
                        it.command,
                        it.current,
                        it.autocontinue,
                        it.param1,
                        it.param2,
                        it.param3,
                        it.param4,
                        it.x,
                        it.y,
                        it.z,
                        MISSION,
                    )
                    sent += 1
            ack = ack or gcs.recv_match(type="MISSION_ACK", blocking=True, timeout=0.3)
        finally:
            gcs.close()
        assert sent == 2
        assert v.stats.timed_out == 1
        if ap:
            assert ack is not None and ack.type == mavlink.MAV_MISSION_OPERATION_CANCELLED
            assert v.holds(Mission.renumbered([new[0], new[1], old[2], old[3]], MISSION))
        else:
            assert ack is None
            assert v.holds(old)
