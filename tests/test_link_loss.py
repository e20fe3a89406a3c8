"""A short loss sweep through the seeded LossyRelay on loopback (the long one is
``tools/bench_link.py``): at 20% loss each way every upload completes and verifies; at 50%
each either verifies or fails cleanly, and the vehicle holds one whole mission, never a mix;
duplication and reordering change nothing."""

from __future__ import annotations

import time

import pytest

from mavplan.mavlink.results import MissionTransferError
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


@pytest.mark.timeout(60)
def test_50_percent_loss_verified_or_clean_failure_never_a_mix():
    outcomes = []
    with vehicle_link(
        relay=_relay(0.5), link_timeout_s=10, client_kw=dict(timeout_s=0.3, retries=3, deadline_s=5.0), **VEHICLE
    ) as (v, link, c):
        missions = [sample_mission(5, offset=k * 10_000) for k in range(2)]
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
                # a clean failure: the old mission, or the whole new one if only the ACK was lost
                assert v.mission(MISSION) == before or v.holds(new), f"a mix after {e}"
        # loss can only make the client give up: no refusal, no protocol error, no false verify
        assert set(outcomes) <= {"verified", "TIMEOUT"}, outcomes
        assert any(v.holds(m) for m in [*missions, Mission((), MISSION)])  # never a part of one


@pytest.mark.timeout(30)
def test_duplication_and_reordering():
    imp = dict(duplicate=0.3, reorder=0.2, reorder_delay_s=0.01, jitter_s=0.002)
    with vehicle_link(relay=_relay(0.0, **imp), client_kw=dict(timeout_s=0.5), **VEHICLE) as (v, link, c):
        for i in range(4):
            m = sample_mission(15, offset=i * 10_000)
            assert c.upload(m, verify=True).verified
            assert v.holds(m)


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
