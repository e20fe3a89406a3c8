"""Threat reports from the link: checks, fence circles, the threat set, rate limit and coalescing."""

from __future__ import annotations

import json
import math
import threading
import time

import numpy as np
import pytest

from mavplan.mavlink import dialect
from mavplan.mission.items import FENCE, MissionItem
from mavplan.planning.scenario import Threat, scenario_from_dict
from mavplan.planning.threat_model import exclusion_radius_km, sigma_from_exclusion_radius_km
from mavplan.threats.feed import Batch, ThreatFeed
from mavplan.threats.intake import REASONS, ThreatValidator
from mavplan.threats.pacing import Coalescer, RateLimiter, TokenBucket
from mavplan.threats.store import ThreatSet

mod = dialect.load()
ADD, UPDATE, REMOVE, CLEAR = (
    mod.MAVPLAN_THREAT_ACTION_ADD,
    mod.MAVPLAN_THREAT_ACTION_UPDATE,
    mod.MAVPLAN_THREAT_ACTION_REMOVE,
    mod.MAVPLAN_THREAT_ACTION_CLEAR_ALL,
)
LAT0, LON0 = 36.0, 127.0
R_KM = 6371.0088
GLOBAL_INT = mod.MAV_FRAME_GLOBAL_INT


def to_enu_km(lat_deg, lon_deg):
    """An independent stand-in for mavplan.geo (equirectangular about the origin; arrays too)."""
    lat = np.asarray(lat_deg, dtype=float)
    lon = np.asarray(lon_deg, dtype=float)
    x = R_KM * math.cos(math.radians(LAT0)) * np.radians(lon - LON0)
    y = R_KM * np.radians(lat - LAT0)
    return (float(x), float(y)) if x.ndim == 0 else (x, y)


def e7_of_km(x_km, y_km):
    """(lat degE7, lon degE7) of a point (km) under :func:`to_enu_km`."""
    lat = LAT0 + math.degrees(y_km / R_KM)
    lon = LON0 + math.degrees(x_km / (R_KM * math.cos(math.radians(LAT0))))
    return round(lat * 1e7), round(lon * 1e7)


SCENARIO = scenario_from_dict(
    {
        "origin": {"lat_deg": LAT0, "lon_deg": LON0},
        "area": {"x_km": [0, 30], "y_km": [0, 30]},
        "route": {"start_km": [1, 1], "goal_km": [29, 29], "altitude_m": 500},
        "threats": [
            {"x_km": 10, "y_km": 12, "sigma_km": 2, "pk_max": 0.8, "id": 1},
            {"x_km": 20, "y_km": 18, "sigma_km": 1.5},
        ],
    },
    name="t",
)


def threat_msg(
    threat_id=7,
    action=ADD,
    x_km=15.0,
    y_km=14.0,
    sigma_m=1500.0,
    pk=0.9,
    time_usec=0,
    src=(42, 1),
    target=(0, 0),
    lat=None,
    lon=None,
):
    """A THREAT as the link delivers it: packed by the generated code and decoded again."""
    la, lo = e7_of_km(x_km, y_km)
    msg = mod.MAVLink_threat_message(
        time_usec,
        target[0],
        target[1],
        threat_id,
        action,
        la if lat is None else lat,
        lo if lon is None else lon,
        sigma_m,
        pk,
    )
    buf = msg.pack(mod.MAVLink(None, srcSystem=src[0], srcComponent=src[1]))
    out = mod.MAVLink(None).parse_buffer(buf)
    assert out[0].get_type() == "THREAT"
    return out[0]


def fence_item(seq, radius_m, x_km, y_km, command=5004, frame=GLOBAL_INT):
    la, lo = e7_of_km(x_km, y_km)
    return MissionItem(seq=seq, frame=frame, command=command, param1=radius_m, x=la, y=lo, mission_type=FENCE)


@pytest.fixture
def validator():
    return ThreatValidator(SCENARIO.area, to_enu_km, own_system=255, own_component=190)


def feed(**kw):
    kw.setdefault("to_enu_km", to_enu_km)
    return ThreatFeed(SCENARIO, clock=lambda: 0.0, **kw)


# --------------------------------------------------------------------------- THREAT checks


def test_a_valid_threat_becomes_a_scenario_threat_in_km(validator):
    up = validator.threat_message(threat_msg(7, ADD, 15.0, 14.0, 1500.0, 0.9, time_usec=123))
    assert up.action == "add" and up.threat_id == 7 and up.source == (42, 1) and up.time_usec == 123
    t = up.threat
    assert isinstance(t, Threat) and t.id == 7
    assert t.x_km == pytest.approx(15.0, abs=1e-4) and t.y_km == pytest.approx(14.0, abs=1e-4)  # degE7: ~1 cm
    assert t.sigma_km == 1.5 and t.pk_max == pytest.approx(0.9, abs=1e-7)  # float32 on the wire


@pytest.mark.parametrize(
    "kw, reason, field",
    [
        ({"sigma_m": float("nan")}, "not_finite", "THREAT.sigma"),
        ({"sigma_m": float("inf")}, "not_finite", "THREAT.sigma"),
        ({"pk": float("nan")}, "not_finite", "THREAT.pk_max"),
        ({"sigma_m": 0.0}, "out_of_range", "THREAT.sigma"),
        ({"sigma_m": -10.0}, "out_of_range", "THREAT.sigma"),
        ({"sigma_m": 1.0e9}, "out_of_range", "THREAT.sigma"),
        ({"pk": 0.0}, "out_of_range", "THREAT.pk_max"),
        ({"pk": 1.5}, "out_of_range", "THREAT.pk_max"),
        ({"lat": 900000001}, "out_of_range", "THREAT.lat"),
        ({"lon": -1800000001}, "out_of_range", "THREAT.lon"),
        ({"x_km": 15.0, "y_km": 200.0}, "outside_area", "THREAT.lat/lon"),  # 170 km north of the area
        ({"lat": 0, "lon": 0}, "outside_area", "THREAT.lat/lon"),  # lat/lon of 0: garbage
        ({"action": 0}, "unknown_action", "THREAT.action"),
        ({"action": 9}, "unknown_action", "THREAT.action"),
        ({"target": (7, 0)}, "not_for_us", "THREAT.target_system"),
        ({"target": (255, 1)}, "not_for_us", "THREAT.target_component"),
    ],
)
def test_bad_threat_fields_are_rejected_with_the_reason(validator, kw, reason, field):
    r = validator.threat_message(threat_msg(**kw))
    assert r.reason == reason and r.field == field, r
    assert reason in REASONS
    assert r.source == (42, 1) and r.threat_id == 7
    assert field in str(r) and r.detail in str(r)


def test_edges_that_are_accepted(validator):
    assert validator.threat_message(threat_msg(pk=1.0)).threat.pk_max == 1.0
    near = validator.threat_message(threat_msg(x_km=-40.0, y_km=15.0))  # 40 km outside, margin 50 km
    assert near.action == "add" and near.threat.x_km == pytest.approx(-40.0, abs=1e-3)
    assert validator.threat_message(threat_msg(target=(255, 190))).action == "add"
    # REMOVE and CLEAR_ALL ignore position, sigma and pk_max
    rm = validator.threat_message(threat_msg(action=REMOVE, sigma_m=float("nan"), lat=0, lon=0))
    assert (rm.action, rm.threat_id, rm.threat) == ("remove", 7, None)
    assert validator.threat_message(threat_msg(action=CLEAR, pk=float("nan"))).action == "clear"


def test_limits_follow_the_area_and_can_be_set():
    v = ThreatValidator(SCENARIO.area, to_enu_km, margin_km=5.0, max_sigma_km=3.0)
    assert v.threat_message(threat_msg(x_km=-6.0, y_km=15.0)).reason == "outside_area"
    assert v.threat_message(threat_msg(x_km=-4.0, y_km=15.0)).action == "add"
    assert v.threat_message(threat_msg(sigma_m=3500.0)).reason == "out_of_range"
    big = ThreatValidator(
        scenario_from_dict({**SCENARIO.to_dict(), "area": {"x_km": [0, 400], "y_km": [0, 400]}}).area, to_enu_km
    )
    assert big.margin_km == 400.0 and big.max_sigma_km == 800.0


def test_a_conversion_failure_is_a_rejection():
    def broken(lat, lon):
        raise ValueError("too far from the origin for its tangent plane")

    r = ThreatValidator(SCENARIO.area, broken).threat_message(threat_msg())
    assert r.reason == "outside_area" and "tangent plane" in r.detail


def test_default_conversion_is_mavplan_geo():
    geo = pytest.importorskip("mavplan.geo")
    lat, lon = geo.enu_km_to_geodetic(12.5, 7.25, SCENARIO.origin)
    v = ThreatValidator.for_scenario(SCENARIO)
    up = v.threat_message(threat_msg(lat=round(lat * 1e7), lon=round(lon * 1e7)))
    assert up.threat.x_km == pytest.approx(12.5, abs=2e-5) and up.threat.y_km == pytest.approx(7.25, abs=2e-5)


# --------------------------------------------------------------------------- fence circles


def test_fence_exclusion_circles_map_to_sigma_by_the_inverse_of_the_plan_export(validator):
    items = [fence_item(0, 24477.5, 5.0, 6.0), fence_item(1, 3000.0, 25.0, 20.0)]
    circles, rejected = validator.fence_items(items, source=(255, 190))
    assert rejected == []
    assert [c.seq for c in circles] == [0, 1]
    # 24.4775 km is the 0.05 level of a pk_max 1, sigma 10 km threat: sqrt(2 ln 20) = 2.44775
    assert circles[0].threat.sigma_km == pytest.approx(10.0, abs=1e-4)
    for c in circles:
        assert c.threat.pk_max == 1.0 and c.threat.id is None
        assert c.threat.sigma_km == pytest.approx(float(sigma_from_exclusion_radius_km(c.radius_km, 1.0)))
        assert float(exclusion_radius_km(c.threat.sigma_km, 1.0)) == pytest.approx(c.radius_km, rel=1e-12)
    assert circles[1].threat.x_km == pytest.approx(25.0, abs=1e-4)
    assert circles[1].threat.y_km == pytest.approx(20.0, abs=1e-4)


def test_other_fence_items_and_bad_circles_are_rejected(validator):
    items = [
        fence_item(0, 2000.0, 10.0, 10.0, command=5003),  # inclusion circle
        fence_item(1, 4.0, 10.0, 10.0, command=5001),  # inclusion polygon vertex
        fence_item(2, 4.0, 10.0, 10.0, command=5002),  # exclusion polygon vertex
        fence_item(3, 0.0, 10.0, 10.0, command=5000),  # return point
        fence_item(4, 2000.0, 10.0, 10.0, frame=mod.MAV_FRAME_LOCAL_NED),
        fence_item(5, 0.0, 10.0, 10.0),
        fence_item(6, float("nan"), 10.0, 10.0),
        fence_item(7, 2000.0, 10.0, 400.0),
        fence_item(8, 2000.0, 10.0, 10.0),
    ]
    circles, rejected = validator.fence_items(items)
    assert [c.seq for c in circles] == [8]
    assert [(r.seq, r.reason) for r in rejected] == [
        (0, "not_exclusion_circle"),
        (1, "not_exclusion_circle"),
        (2, "not_exclusion_circle"),
        (3, "not_exclusion_circle"),
        (4, "bad_frame"),
        (5, "out_of_range"),
        (6, "not_finite"),
        (7, "outside_area"),
    ]
    assert rejected[7].field == "fence[7].lat/lon"


def test_mavplans_own_fence_export_sent_back_adds_no_threat():
    builder = pytest.importorskip("mavplan.mission.builder")
    fence = builder.fence_from_scenario(SCENARIO)
    assert len(fence) == 2
    f = ThreatFeed(SCENARIO, clock=lambda: 0.0)  # mavplan.geo, as in flight
    verdicts = f.offer_fence(fence.items, (255, 190), now_s=1.0)
    assert [v.outcome.kind for v in verdicts] == ["matched", "matched"]
    assert f.threats == SCENARIO.threats and f.time_until_due(1.0) is None and f.poll(9.0) is None
    # one more circle drawn by the operator is one new threat
    extra = fence_item(len(fence), 1500.0, 25.0, 5.0)
    verdicts = f.offer_fence(list(fence.items) + [extra], (255, 190), now_s=2.0)
    assert [v.outcome.kind for v in verdicts] == ["matched", "matched", "added"]
    b = f.poll(3.0)
    assert b is not None and len(b.threats) == 3 and b.threats[-1].pk_max == 1.0


# --------------------------------------------------------------------------- the threat set


def test_store_add_update_remove_clear(validator):
    s = ThreatSet(SCENARIO.threats)
    assert s.keys() == [1, ("scenario", 1)]
    o = s.apply(validator.threat_message(threat_msg(7, ADD, 15, 14)))
    assert o.kind == "added" and s.get(7).id == 7
    assert s.apply(validator.threat_message(threat_msg(7, ADD, 15, 14))).kind == "unchanged"
    assert s.apply(validator.threat_message(threat_msg(7, UPDATE, 16, 14))).kind == "replaced"
    assert s.get(7).x_km == pytest.approx(16.0, abs=1e-4)
    # an update of an unknown id adds it (its add may have been lost)
    assert s.apply(validator.threat_message(threat_msg(8, UPDATE, 5, 5))).kind == "added"
    # the scenario's threat with an id can be moved and removed by id; order is kept
    assert s.apply(validator.threat_message(threat_msg(1, UPDATE, 11, 12))).kind == "replaced"
    assert s.keys() == [1, ("scenario", 1), 7, 8]
    assert s.apply(validator.threat_message(threat_msg(1, REMOVE))).kind == "removed"
    assert s.apply(validator.threat_message(threat_msg(1, REMOVE))).kind == "unchanged"
    o = s.apply(validator.threat_message(threat_msg(0, CLEAR)))
    assert (o.kind, o.count, len(s)) == ("cleared", 3, 0)
    assert s.apply(validator.threat_message(threat_msg(0, CLEAR))).kind == "unchanged"


def test_store_keeps_scenario_threats_with_a_repeated_id():
    a, b = Threat(1, 1, 1, 1, 5), Threat(2, 2, 1, 1, 5)
    s = ThreatSet([a, b])
    assert s.threats() == (a, b) and s.keys() == [5, ("scenario", 1)]


def test_store_orders_by_timestamp_per_sender(validator):
    s = ThreatSet()
    m = lambda *a, **k: validator.threat_message(threat_msg(*a, **k))
    assert s.apply(m(7, UPDATE, 15, 14, time_usec=200)).kind == "added"
    assert s.apply(m(7, ADD, 10, 10, time_usec=100)).kind == "stale"  # delayed older add
    assert s.get(7).x_km == pytest.approx(15.0, abs=1e-4)
    assert s.apply(m(7, REMOVE, time_usec=300)).kind == "removed"
    assert s.apply(m(7, UPDATE, 15, 14, time_usec=250)).kind == "stale"  # no resurrection
    assert 7 not in s
    assert s.apply(m(7, ADD, 12, 12, time_usec=250, src=(43, 1))).kind == "added"  # another sender
    assert s.apply(m(9, ADD, 12, 12, time_usec=0)).kind == "added"  # no timestamp: arrival order
    assert s.apply(m(0, CLEAR, time_usec=500)).kind == "cleared"
    assert s.apply(m(5, ADD, 12, 12, time_usec=400)).kind == "stale"  # older than the clear
    assert s.apply(m(5, ADD, 12, 12, time_usec=600)).kind == "added"
    assert s.apply(m(0, CLEAR, time_usec=450)).kind == "stale"


def test_store_is_bounded():
    s = ThreatSet(max_threats=3, max_tombstones=5, max_sources=4)
    for i in range(3):
        assert s.set_threat(i, Threat(1, 1, 1, 1, i), (1, 1), 10).kind == "added"
    assert s.set_threat(3, Threat(1, 1, 1, 1, 3), (1, 1), 10).kind == "full"
    assert s.set_threat(2, Threat(2, 1, 1, 1, 2), (1, 1), 11).kind == "replaced"  # replacing is fine
    for i in range(100):
        s.remove(1000 + i, (1, 1), 10)
        s.clear((i % 250, 7), 1 + i)
    assert s.memory_items <= 3 + (3 + 5) + 5 + 4


def test_fence_upload_replaces_the_fence_and_dedupes_exported_circles(validator):
    s = ThreatSet(SCENARIO.threats)
    known = SCENARIO.threats[0]
    r_m = float(exclusion_radius_km(known.sigma_km, known.pk_max)) * 1000.0
    circles, _ = validator.fence_items(
        [
            fence_item(0, r_m, known.x_km, known.y_km),  # mavplan's own export
            fence_item(1, 2000.0, 5.0, 25.0),
        ]
    )
    out = s.set_fence(circles)
    assert [o.kind for o in out.circles] == ["matched", "added"] and out.removed == ()
    assert out.circles[0].key == 1 and len(s) == 3
    again = s.set_fence(
        validator.fence_items([fence_item(0, r_m, known.x_km, known.y_km), fence_item(1, 2000.0, 5.0, 25.0)])[0]
    )
    assert not again.changed
    moved = s.set_fence(validator.fence_items([fence_item(0, 2500.0, 6.0, 24.0)])[0])
    assert [o.kind for o in moved.circles] == ["added"] and [o.key for o in moved.removed] == [("fence", 1)]
    assert s.get(("fence", 0)).x_km == pytest.approx(6.0, abs=1e-4) and len(s) == 3
    resized = s.set_fence(validator.fence_items([fence_item(0, 2600.0, 6.0, 24.0)])[0])
    assert [o.kind for o in resized.circles] == ["replaced"] and resized.removed == ()
    gone = s.set_fence([])
    assert [o.key for o in gone.removed] == [("fence", 0)] and len(s) == 2


# --------------------------------------------------------------------------- rate limit, coalescing


def test_token_bucket_and_rate_limiter():
    b = TokenBucket(10.0, 5, now_s=0.0)
    assert sum(b.allow(0.0) for _ in range(20)) == 5
    assert sum(b.allow(0.5) for _ in range(20)) == 5  # 0.5 s at 10/s refills 5
    lim = RateLimiter(rate_hz=10, burst=5, total_rate_hz=100, total_burst=8, max_sources=3)
    assert sum(lim.allow((1, 1), 0.0) for _ in range(10)) == 5
    assert sum(lim.allow((2, 1), 0.0) for _ in range(10)) == 3  # the shared bucket has 3 left
    for i in range(50):
        lim.allow((i, 9), 0.0)
    assert len(lim) == 3


def test_coalescer_timing():
    """The first change of a quiet period is due a settle time after the last change of its
    burst (the replan starts at once); what comes while a replan runs waits for the quiet time."""
    c = Coalescer(quiet_s=0.05, max_delay_s=0.25, min_interval_s=0.5, settle_s=0.005)
    assert c.take(0.0) is None and c.due_at() is None
    c.note(1.000)
    c.note(1.003)  # a burst: each message within the settle time of the one before
    assert c.due_at() == pytest.approx(1.008)
    assert c.take(1.007) is None
    assert c.take(1.008) == (1.000, 1.003)
    c.note(1.10)  # during the replan of that batch: coalesced
    assert c.due_at() == pytest.approx(1.508)  # not sooner than min_interval after the last batch
    assert c.take(1.508) == (1.10, 1.10)
    for t in np.arange(2.0, 2.5, 0.01):  # a steady trickle after a quiet period: due max_delay after its first
        c.note(float(t))
    assert c.due_at() == pytest.approx(2.25)
    c2 = Coalescer(quiet_s=0.05, max_delay_s=0.25, min_interval_s=0.5, settle_s=0.005)
    for t in np.arange(3.0, 3.5, 0.004):  # a trickle faster than the settle time: max_delay bounds it
        c2.note(float(t))
    assert c2.due_at() == pytest.approx(3.25)


def test_one_message_gives_one_batch_after_the_settle_time():
    f = feed()
    v = f.offer(threat_msg(7, ADD, 15, 14), now_s=10.0)
    assert v.accepted and v.changed and v.outcome.kind == "added"
    assert f.time_until_due(10.0) == pytest.approx(0.005)
    assert f.poll(10.004) is None
    b = f.poll(10.005)
    assert b is not None and b.first_s == 10.0 and len(b.threats) == 3 and b.threats[-1].id == 7
    assert [c.kind for c in b.changes] == ["added"] and f.poll(10.1) is None
    ev = json.loads(json.dumps(v.as_event()))
    assert ev["event"] == "threat_accepted" and ev["outcome"] == "added" and ev["threat"]["id"] == 7
    assert json.loads(json.dumps(b.as_event()))["changes"] == {"added": 1}


def test_a_burst_of_100_messages_makes_one_batch():
    f = feed()
    for i in range(100):
        assert f.offer(threat_msg(100 + i, ADD, 1 + i * 0.25, 20), now_s=5.0 + i * 1e-4).changed
    batches = [b for t in np.arange(5.0, 7.0, 0.01) if (b := f.poll(float(t)))]
    assert len(batches) == 1 and len(batches[0].threats) == 102 and len(batches[0].changes) == 100


def test_changes_that_cancel_out_make_no_batch():
    f = feed()
    f.offer(threat_msg(7, ADD, 15, 14), now_s=1.0)
    f.offer(threat_msg(7, REMOVE), now_s=1.01)
    assert f.poll(2.0) is None and f.stats.batches_suppressed == 1 and f.stats.batches == 0
    # a repeat of a message already applied changes nothing and schedules nothing
    f.offer(threat_msg(9, ADD, 5, 5), now_s=3.0)
    assert f.poll(3.1) is not None
    assert f.offer(threat_msg(9, ADD, 5, 5), now_s=4.0).outcome.kind == "unchanged"
    assert f.time_until_due(4.0) is None and f.poll(5.0) is None


def test_rejections_show_in_verdicts_and_stats():
    f = feed()
    v = f.offer(threat_msg(sigma_m=float("nan")), now_s=0.0)
    assert not v.accepted and v.reason == "not_finite"
    ev = v.as_event()
    assert ev["event"] == "threat_rejected" and ev["reason"] == "not_finite" and ev["field"] == "THREAT.sigma"
    json.dumps(ev)
    assert f.stats.rejected == {"not_finite": 1} and f.poll(5.0) is None
    vs = f.offer_fence([fence_item(0, 2000.0, 5, 5), fence_item(1, 1.0, 5, 5, command=5001)], (255, 190), now_s=6.0)
    assert [(v.accepted, v.outcome.kind if v.outcome else v.reason) for v in vs] == [
        (True, "added"),
        (False, "not_exclusion_circle"),
    ]
    assert vs[0].as_event()["key"] == "fence[0]"
    b = f.poll(7.0)
    assert b is not None and len(b.threats) == 3 and f.stats.fence_uploads == 1
    # a stale message is refused with its reason, and shows what the set kept
    f.offer(threat_msg(7, ADD, 15, 14, time_usec=50), now_s=8.0)
    v = f.offer(threat_msg(7, UPDATE, 16, 14, time_usec=40), now_s=8.1)
    assert not v.accepted and v.reason == "stale" and v.outcome.kind == "stale"
    assert v.as_event()["reason"] == "stale" and v.as_event()["key"] == 7
    with pytest.raises(ValueError, match="HEARTBEAT"):
        f.offer(mod.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))


@pytest.fixture(scope="module")
def flood():
    """10,000 decoded THREAT messages: (all for id 7, each a new id)."""
    same = [threat_msg(7, UPDATE, 1 + (i % 28), 1 + (i * 7 % 28)) for i in range(10_000)]
    distinct = [threat_msg(i, UPDATE, 1 + (i % 28), 1 + (i * 7 % 28)) for i in range(10_000)]
    return same, distinct


def n_accepted(f):
    return f.stats.offered - f.stats.rate_limited


@pytest.mark.parametrize("same_id", [True, False])
def test_a_flood_of_10000_messages_is_bounded(flood, same_id):
    f = feed(rate_hz=50, burst=200, total_rate_hz=200, total_burst=400, max_link_threats=500)
    msgs = flood[0] if same_id else flood[1]
    n, duration = len(msgs), 2.0
    batches = peak = 0
    for i, m in enumerate(msgs):
        now = i * duration / n
        f.offer(m, now_s=now)
        if i % 50 == 0:
            batches += f.poll(now) is not None
            peak = max(peak, f.memory_items)
    assert n_accepted(f) <= 200 + 50 * duration + 1  # one sender's bucket: burst + rate x time
    assert f.stats.rate_limited >= n - 301
    assert len(f.threats) <= 2 + (1 if same_id else 301)
    assert batches <= duration / 0.25 + 2  # at most one batch per min_interval
    assert peak <= 2 * (2 + 301) + 1 + Batch.MAX_CHANGES


def test_a_flood_of_new_ids_stops_at_the_store_limit(flood):
    f = feed(rate_hz=1e9, burst=1e9, total_rate_hz=1e9, total_burst=1e9, max_link_threats=500)
    for i, m in enumerate(flood[1]):
        f.offer(m, now_s=i * 1e-4)
    assert len(f.threats) == 2 + 500
    # id 1 is the scenario's: replaced; 500 new ids fit; the rest are refused as full
    assert (f.stats.outcomes["added"], f.stats.outcomes["replaced"], f.stats.outcomes["full"]) == (500, 1, 9499)
    assert f.memory_items <= 2 * 502 + 1 + Batch.MAX_CHANGES
    b = f.poll(10.0)
    assert len(b.changes) == Batch.MAX_CHANGES and b.omitted == 501 - Batch.MAX_CHANGES


def test_a_flood_from_spoofed_senders_is_bounded_by_the_shared_bucket():
    f = feed(max_sources=64)
    for i in range(10_000):
        f.offer(threat_msg(i % 300, UPDATE, 5, 5, src=(i % 250 + 1, i // 250 + 1)), now_s=i * 1e-4)
    assert n_accepted(f) <= 400 + 200 * 1.0 + 1
    assert len(f.limiter) <= 64 and len(f.threats) <= 2 + 300


# --------------------------------------------------------------------------- over real loopback UDP


@pytest.fixture
def udp_link():
    opened = []
    rx = dialect.connect("udpin:127.0.0.1:0", source_system=255, source_component=190)
    opened.append(rx)
    tx = dialect.connect(f"udpout:127.0.0.1:{rx.port.getsockname()[1]}", source_system=42, source_component=1)
    opened.append(tx)
    yield rx, tx
    for c in opened:
        c.close()


def drain(rx, f, until_id, budget=20_000):
    """Read THREATs into the feed until the marker id arrives (a loop with a message budget)."""
    for _ in range(budget):
        m = rx.recv_match(type="THREAT", blocking=True, timeout=5)
        assert m is not None
        v = f.offer(m)
        if m.threat_id == until_id:
            return v
    raise AssertionError("budget exhausted")


def test_threats_over_udp_burst_of_100_is_one_batch(udp_link):
    rx, tx = udp_link
    f = ThreatFeed(SCENARIO, to_enu_km=to_enu_km, own_system=255)
    for i in range(100):
        la, lo = e7_of_km(2 + i * 0.25, 15)
        tx.mav.threat_send(0, 255, 0, 1000 + i, ADD, la, lo, 800.0, 0.7)
    drain(rx, f, until_id=1099)
    assert f.stats.offered == 100 and f.stats.outcomes["added"] == 100
    wait = f.time_until_due()
    assert wait is not None and wait <= 0.25
    b = f.poll(now_s=time.monotonic() + wait + 0.01)  # the feed's clock, moved on past the window
    assert b is not None and len(b.threats) == 102 and f.poll() is None
    assert sorted(t.id for t in b.threats if t.id and t.id >= 1000) == list(range(1000, 1100))


def test_threats_over_udp_flood_is_shed_and_the_loop_keeps_up(udp_link):
    """10,000 THREATs from one sender: the loop keeps its turns, the feed takes burst + rate,
    and a threat from another sender still gets through."""
    rx, tx = udp_link
    other = dialect.connect(f"udpout:127.0.0.1:{rx.port.getsockname()[1]}", source_system=43, source_component=1)
    f = ThreatFeed(SCENARIO, to_enu_km=to_enu_km, rate_hz=50, burst=200)
    la, lo = e7_of_km(15, 15)
    seen_marker = threading.Event()

    def flood_then_marker():
        for i in range(10_000):
            tx.mav.threat_send(0, 0, 0, 7, UPDATE, la, lo, 800.0 + (i % 100), 0.7)
        for _ in range(500):  # repeat the marker until the loop has it (datagrams may drop)
            if seen_marker.is_set():
                return
            other.mav.threat_send(0, 0, 0, 8, ADD, la, lo, 900.0, 0.7)
            time.sleep(0.005)

    sender = threading.Thread(target=flood_then_marker)
    sender.start()
    received = 0
    try:
        deadline = time.monotonic() + 20
        while not seen_marker.is_set() and time.monotonic() < deadline:
            for _ in range(100):  # the loop's budget per turn; it would do its other work here
                m = rx.recv_match(type="THREAT", blocking=True, timeout=0.05)
                if m is None:
                    break
                received += 1
                f.offer(m)
                if m.threat_id == 8:
                    seen_marker.set()
                    break
            f.poll()
    finally:
        seen_marker.set()
        sender.join(timeout=30)
        other.close()
    assert not sender.is_alive()
    assert 8 in {t.id for t in f.threats}  # the marker got through the flood
    assert received > 0
    elapsed = max(1.0, time.monotonic() - (deadline - 20))
    flood_accepted = n_accepted(f) - 1
    assert flood_accepted <= 200 + 50 * elapsed + 1  # burst + rate x time, whatever arrived
    assert f.stats.rate_limited == received - n_accepted(f)
    print(f"flood over UDP: {received} received, {n_accepted(f)} accepted, {f.stats.rate_limited} rate-limited")
    assert len(f.threats) <= 4 and f.memory_items < 400


def test_with_signing_only_signed_threats_reach_the_feed(udp_link):
    from mavplan.mavlink import signing

    rx, tx = udp_link
    key = bytes(range(7, 39))
    signing.setup_signing(rx, key)
    signing.setup_signing(tx, key)
    plain = dialect.connect(f"udpout:127.0.0.1:{rx.port.getsockname()[1]}", source_system=43, source_component=1)
    try:
        f = ThreatFeed(SCENARIO, to_enu_km=to_enu_km)
        la, lo = e7_of_km(15, 15)
        plain.mav.threat_send(0, 0, 0, 66, ADD, la, lo, 900.0, 0.7)  # unsigned: dropped
        msg = tx.mav.threat_encode(0, 0, 0, 67, ADD, la, lo, 900.0, 0.7)  # signed: taken
        tx.mav.send(msg)
        tx.write(bytes(msg.get_msgbuf()))  # replayed: dropped
        tx.mav.threat_send(0, 0, 0, 68, REMOVE, 0, 0, 0.0, 0.0)  # signed marker
        drain(rx, f, until_id=68)
    finally:
        plain.close()
    assert f.stats.offered == 2 and f.stats.outcomes == {"added": 1, "unchanged": 1}
    assert [t.id for t in f.threats][-1] == 67 and 66 not in {t.id for t in f.threats}
    g = signing.guard_of(rx).counters
    assert (g.unsigned_rejected, g.replay_rejected, g.signed_accepted) == (1, 1, 2)
