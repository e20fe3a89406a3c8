"""A short loss sweep through the seeded LossyRelay on loopback (the long one is
``tools/bench_link.py``): at 20% loss each way every upload completes and verifies; at 50%
each either verifies or fails cleanly: a PX4 vehicle holds one whole mission, never a mix, an
ArduPilot vehicle what it wrote, the new items before the old ones (it writes items as they
arrive, MissionItemProtocol.cpp); duplication and reordering corrupt nothing."""

from __future__ import annotations

import time

import pytest

from mavplan.mavlink.results import MissionTransferError, TransferResult
from mavplan.mission.items import MISSION, Mission
from mavplan.sim.relay import Impairment, LossyRelay
from mavplan.sim.testkit import sample_mission, vehicle_link

VEHICLE = dict(upload_timeout_s=1.5, request_retry_s=0.1)


def _relay(loss=0.0, **kw):
    return dict(up=Impairment(loss=loss, **kw), down=Impairment(loss=loss, **kw), seed=42)


@pytest.mark.timeout(40)
@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_20_percent_loss_every_upload_verified(flavour):
    with vehicle_link(flavour=flavour, relay=_relay(0.2), client_kw=dict(timeout_s=0.5), **VEHICLE) as (v, link, c):
        for i in range(2):
            m = sample_mission(10, offset=i * 10_000, home=flavour == "ardupilot")
            assert c.upload(m, verify=True).verified
            assert v.holds(m)
        assert c.rtt.srtt is not None and c.rtt.srtt < 0.1  # loopback round trips were measured


def _prefix_mix(v, new: Mission, before: Mission) -> bool:
    """Whether ArduPilot's store is new[:k] + before[k:] for some k (truncated to len(new))."""
    n = len(new)
    return any(
        v.holds(Mission.renumbered(list(new.items[:k]) + list(before.items[k:n]), MISSION)) for k in range(n + 1)
    )


@pytest.mark.timeout(60)
@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_50_percent_loss_verified_or_clean_failure(flavour):
    """PX4 commits whole (two slots): never a mix. ArduPilot writes each item as it arrives and
    ignores the client's cancel (MissionItemProtocol.cpp; measured r06abc), so a failed upload
    leaves new items over old ones; and when its final ACK is lost, the client's resent last
    item draws MISSION_ACK ERROR ("not receiving", docs/measured-ardupilot.md row 7), which the
    client takes as the ACK lost (the read-back decides)."""
    ap = flavour == "ardupilot"
    outcomes = []
    with vehicle_link(
        flavour=flavour,
        relay=_relay(0.5),
        link_timeout_s=10,
        client_kw=dict(timeout_s=0.3, retries=3, deadline_s=5.0),
        **VEHICLE,
    ) as (v, link, c):
        missions = [sample_mission(5, offset=k * 10_000, home=ap) for k in range(2)]
        for i in range(2):
            before = v.mission(MISSION)
            new = missions[i % 2]
            try:
                c.upload(new, verify=True)
                outcomes.append("verified")
                assert v.holds(new)
            except MissionTransferError as e:
                outcomes.append(e.result.name)
                time.sleep(0.1)
                if ap:
                    assert _prefix_mix(v, new, before), f"not new items over old ones after {e}"
                else:  # a clean failure: the old mission, or the whole new one if only the ACK was lost
                    assert v.mission(MISSION) == before or v.holds(new), f"a mix after {e}"
        # loss can only make the client give up: no protocol error, no false verify. ERROR is a
        # vehicle's answer to a message of a transfer it no longer has open: ArduPilot's "not
        # receiving", PX4's "Busy" for a COUNT while an upload whose cancels were all lost is
        # still open (mavlink_mission.cpp handle_mission_count; docs/measured-px4.md row 3)
        assert set(outcomes) <= {"verified", "TIMEOUT", "ERROR"}, outcomes
        if not ap:
            assert any(v.holds(m) for m in [*missions, Mission((), MISSION)])  # never a part of one


@pytest.mark.timeout(30)
@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_duplication_and_reordering(flavour):
    imp = dict(duplicate=0.3, reorder=0.2, reorder_delay_s=0.01, jitter_s=0.002)
    with vehicle_link(flavour=flavour, relay=_relay(0.0, **imp), client_kw=dict(timeout_s=0.5), **VEHICLE) as (
        v,
        link,
        c,
    ):
        for i in range(4):
            before = v.mission(MISSION)
            m = sample_mission(15, offset=i * 10_000, home=flavour == "ardupilot")
            try:
                assert c.upload(m, verify=True).verified
                assert v.holds(m)
            except MissionTransferError as e:
                # Duplicates draw answers today's client takes for answers to what it is doing:
                # an item that arrives after its upload ended gets MISSION_ACK ERROR on both
                # (ArduPilot GCS_MAVLINK::handle_mission_item "not receiving", docs/measured-ardupilot.md row 7;
                # PX4 "IGN MISSION_ITEM: No transfer", docs/measured-px4.md 9), a read-back request that
                # arrives during the next upload DENIED on ArduPilot (handle_mission_request_int),
                # and PX4 stays busy after a download left without its MISSION_ACK (5 s,
                # docs/measured-px4.md 8), and PX4 answers a late duplicate of the last item ACCEPTED again
                # (docs/measured-px4.md 9), which may reach the client during its next upload. The
                # vehicle's store stays sound all the same.
                stray = (TransferResult.ERROR, TransferResult.DENIED, TransferResult.PROTOCOL_ERROR)
                assert e.result in stray, str(e)
                time.sleep(0.05)
                if flavour == "px4":
                    assert v.holds(m) or v.mission(MISSION) == before
                else:
                    assert _prefix_mix(v, m, before)


@pytest.mark.timeout(10)
def test_relay_is_seeded_and_loopback_only():
    from mavplan.errors import InputError

    with pytest.raises(InputError):
        LossyRelay(("192.0.2.1", 14550))
    with pytest.raises(InputError):
        Impairment(loss=1.5)
    a = LossyRelay(("127.0.0.1", 9), up=Impairment(loss=0.5), seed=7)
    b = LossyRelay(("127.0.0.1", 9), up=Impairment(loss=0.5), seed=7)
    for r in (a, b):
        for _ in range(200):
            r._schedule(b"x", "up", 0.0)
    assert a.stats.up.dropped == b.stats.up.dropped and 60 < a.stats.up.dropped < 140
