"""Properties of the planner and of the round trips, on generated inputs (hypothesis).

The planner: VVCO's J history never rises (both searches, with and without a length weight,
independent and worst-threat aggregation), the ends never move and every waypoint stays in the
box; pruning raises J by at most its tolerance per waypoint it removes and leaves no
self-crossing; the whole plan is never worse than its step-1 route; Dijkstra's route is the
cheapest path of the graph (against brute force on small graphs). The round trips: mission
items through .waypoints, .plan and .geojson; ENU <-> WGS84 about random origins.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mav

from mavplan import geo
from mavplan.mission.items import Mission, MissionItem
from mavplan.missionfiles import read_mission_file, write_mission
from mavplan.planning.options import DEFAULT_PRUNE_TOL, PlanOptions
from mavplan.planning.pipeline import plan_route
from mavplan.planning.prune import _first_crossing, prune
from mavplan.planning.roadmap import Roadmap, shortest_route
from mavplan.planning.scenario import Origin
from mavplan.planning.survivability import ThreatField, candidate_pairs, path_cost, segments_cost
from mavplan.planning.vvco import vvco
from mavplan.planning.vvco._local import _pairwise_sum, _total
from mavplan.planning.vvco._scan import _point_bound, _scan_waypoint, _two_segment_cost

LO, HI = np.array([0.0, 0.0]), np.array([100.0, 100.0])
PROPS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])

coord = st.floats(0.0, 100.0, allow_nan=False)
threat = st.tuples(st.floats(5.0, 95.0), st.floats(5.0, 95.0), st.floats(2.0, 15.0), st.floats(0.1, 1.0))


@st.composite
def fields(draw, min_size=1, max_size=6):
    ts = draw(st.lists(threat, min_size=min_size, max_size=max_size))
    return ThreatField.from_arrays([(t[0], t[1]) for t in ts], [t[2] for t in ts], [t[3] for t in ts])


@st.composite
def paths(draw, min_points=3, max_points=8):
    pts = draw(st.lists(st.tuples(coord, coord), min_size=min_points, max_size=max_points))
    return np.array(pts, dtype=float)


# ------------------------------------------------------------------------------ the planner


@PROPS
@given(fields(), paths(), st.sampled_from(["nearest", "global"]), st.booleans(), st.sampled_from([0.0, 0.01]))
def test_vvco_never_raises_j_keeps_the_ends_and_stays_in_the_box(field, P, search, worst, lam):
    r = vvco(P, field, LO, HI, worst=worst, length_weight=lam, search=search)
    h = np.asarray(r.history)
    assert np.all(np.diff(h) <= 1e-9 * np.maximum(1.0, h[:-1])), h
    assert np.array_equal(r.path_km[[0, -1]], P[[0, -1]])
    assert np.all(r.path_km >= LO - 1e-9) and np.all(r.path_km <= HI + 1e-9)
    assert r.cost == pytest.approx(path_cost(r.path_km, field, worst, lam), rel=1e-9, abs=1e-12)
    assert r.cost <= path_cost(P, field, worst, lam) + 1e-9


@PROPS
@given(st.integers(0, 700), st.integers(0, 2**32 - 1), st.floats(0.0, 0.1))
def test_the_compiled_local_stage_sums_j_as_numpy_does(n, seed, lam):
    # the local stage stops on J's gain after each sweep; summed in numpy's order (pairwise),
    # it stops at the same sweep as the numpy sum did, so the plans are the same to the bit
    rng = np.random.default_rng(seed)
    seg = rng.random(n) * 10.0 ** rng.uniform(-6, 3, n)
    P = rng.uniform(0.0, 400.0, (n + 1, 2))
    assert _pairwise_sum(seg, 0, n) == seg.sum()
    assert _total(P, seg, lam) == seg.sum() + (lam * np.hypot(*np.diff(P, axis=0).T).sum() if lam else 0.0)


@PROPS
@given(
    fields(max_size=12), st.tuples(coord, coord), st.tuples(coord, coord), st.booleans(),
    st.sampled_from([0.0, 0.01]), st.floats(0.0, 3.0), st.integers(2, 12),
)  # fmt: skip
def test_the_scan_finds_the_grid_point_every_point_summed_in_full_finds(field, a, b, worst, lam, extra, max_n):
    # the scan sums a point costliest threat first to stop early, then in index order once it is
    # below the best: it must pick the point and the cost of summing every point in full
    margin, step = 30.0, 7.0
    ptr, idx = candidate_pairs(np.array([a]), np.array([b]), field, margin_km=margin + step)
    tx, ty = field.sites_km
    ax, ay, bx, by = *a, *b
    seg = segments_cost(np.array([a, b]), np.array([b, a]), field, worst)[0]  # (any cap will do)
    cap = float(seg[0]) + extra
    x, y, f = _scan_waypoint(
        ax, ay, bx, by, tx, ty, field.kappa, field.pk_max, field.qcut, idx, 0, ptr[1], worst, lam,
        LO[0], HI[0], LO[1], HI[1], margin, step, max_n, cap,
    )  # fmt: skip
    # every grid point of the scan, in its order, summed in full over the same candidates
    x0, x1 = max(min(ax, bx) - margin, LO[0]), min(max(ax, bx) + margin, HI[0])
    y0, y1 = max(min(ay, by) - margin, LO[1]), min(max(ay, by) + margin, HI[1])
    nx = int(min(float(max_n), np.ceil(max(x1 - x0, 0.0) / step) + 1.0))
    ny = int(min(float(max_n), np.ceil(max(y1 - y0, 0.0) / step) + 1.0))
    pairs = (np.array([0, ptr[1]]), idx)
    best, at = cap, None
    for i in range(nx):
        gx = min(max(x0 + (x1 - x0) * i / max(nx - 1, 1), LO[0]), HI[0])
        for k in range(ny):
            gy = min(max(y0 + (y1 - y0) * k / max(ny - 1, 1), LO[1]), HI[1])
            ex, ey = bx - ax, by - ay
            L2 = ex * ex + ey * ey
            t = min(1.0, max(0.0, ((gx - ax) * ex + (gy - ay) * ey) / L2)) if L2 > 0.0 else 0.0
            if np.hypot(gx - ax - t * ex, gy - ay - t * ey) > margin:
                continue  # (the scan's own test: the points within the margin of a -> b)
            w = np.array([gx, gy])
            J1 = segments_cost(np.array([a]), w[None], field, worst, pairs=pairs)[0][0]
            J2 = segments_cost(w[None], np.array([b]), field, worst, pairs=pairs)[0][0]
            c = lam * (np.hypot(gx - ax, gy - ay) + np.hypot(bx - gx, by - gy)) if lam > 0 else 0.0
            c = c + J1 + J2  # (with worst: each segment's worst threat, the two added, as the scan does)
            if c < best:
                best, at = c, (gx, gy)
    if at is None:
        assert f == np.inf
    else:
        assert (x, y) == at and f == best


@PROPS
@given(
    fields(max_size=12), st.tuples(coord, coord), st.tuples(coord, coord), st.tuples(coord, coord), st.booleans(),
    st.sampled_from([0.0, 0.01]),
)  # fmt: skip
def test_a_threats_term_at_the_waypoint_bounds_its_two_segments_cost_from_below(field, a, w, b, worst, lam):
    # the scan skips a grid point when this bound is over the best (by 1e-9, for rounding): it
    # must never be over the point's cost by more, or the scan could skip the best point
    arrays = [np.ascontiguousarray(x, dtype=float) for x in (*field.sites_km, field.kappa, field.pk_max, field.qcut)]
    cost, _ = _two_segment_cost(*a, *w, *b, *arrays, worst, lam, np.inf)
    for m in range(len(field)):
        assert _point_bound(*a, *w, *b, *arrays, m, lam) <= cost * (1.0 + 1e-9), m


@PROPS
@given(fields(), paths(4, 10), st.booleans(), st.sampled_from([0.0, 0.01]))
def test_prune_raises_j_by_at_most_its_tolerance_and_leaves_no_crossing(field, P, worst, lam):
    before = path_cost(P, field, worst, lam)
    r = prune(P, field, LO, HI, worst=worst, length_weight=lam)
    after = path_cost(r.path_km, field, worst, lam)
    assert after <= before + DEFAULT_PRUNE_TOL * max(1, r.removed) + 1e-9
    assert r.cost == pytest.approx(after, rel=1e-9, abs=1e-12)
    assert np.array_equal(r.path_km[[0, -1]], P[[0, -1]])
    assert _first_crossing(r.path_km) is None


@PROPS
@given(
    fields(0, 8),
    st.tuples(coord, coord),
    st.tuples(coord, coord),
    st.sampled_from(["nearest", "global"]),
    st.booleans(),
    st.booleans(),
)
def test_the_plan_is_never_worse_than_its_step_1_route(field, start, goal, search, worst, paper):
    assume(math.dist(start, goal) > 1.0)
    r = plan_route(field, LO, HI, start, goal, worst=worst, options=PlanOptions(search=search, paper=paper))
    j0 = path_cost(r.initial.waypoints_km, field, worst)
    j1 = path_cost(r.optimized.waypoints_km, field, worst)
    assert j1 <= j0 + DEFAULT_PRUNE_TOL * max(1, r.pruned) + 1e-9
    assert np.allclose(r.optimized.waypoints_km[[0, -1]], [start, goal])


@st.composite
def graphs(draw):
    n = draw(st.integers(3, 7))
    nodes = np.array(draw(st.lists(st.tuples(coord, coord), min_size=n, max_size=n)))
    pairs = list(itertools.combinations(range(n), 2))
    chosen = draw(st.lists(st.sampled_from(pairs), min_size=1, max_size=len(pairs), unique=True))
    chain = [(i, i + 1) for i in range(n - 1)]  # a path through every node keeps the graph connected
    edges = np.array(sorted(set(chosen) | (set(chain) if draw(st.booleans()) else set())))
    weights = np.array(draw(st.lists(st.floats(0.01, 10.0), min_size=len(edges), max_size=len(edges))))
    start, goal = draw(st.sampled_from([(0, n - 1), (n - 1, 0), (1, 2)]))
    return nodes, edges, weights, start, goal


def _brute_force_cost(n, edges, weights, start, goal) -> float:
    w = {}
    for (i, j), c in zip(edges.tolist(), weights):
        w[(i, j)] = w[(j, i)] = c
    best = math.inf
    others = [k for k in range(n) if k not in (start, goal)]
    for r in range(len(others) + 1):
        for mid in itertools.permutations(others, r):
            path = (start, *mid, goal)
            if all(p in w for p in zip(path, path[1:])):
                best = min(best, sum(w[p] for p in zip(path, path[1:])))
    return best


@settings(max_examples=60, deadline=None)
@given(graphs())
def test_dijkstra_finds_the_cheapest_path_of_small_graphs(g):
    nodes, edges, weights, start, goal = g
    best = _brute_force_cost(len(nodes), edges, weights, start, goal)
    rm = Roadmap(nodes, edges, np.full((len(edges), 2), -1), np.zeros((0, 2)), start, goal)
    if not math.isfinite(best):
        with pytest.raises(RuntimeError, match="does not connect"):
            shortest_route(rm, weights)
        return
    route = shortest_route(rm, weights)
    index = {tuple(p): k for k, p in enumerate(nodes.tolist())}
    assume(len(index) == len(nodes))  # distinct nodes, so the route's points name their nodes
    ids = [index[tuple(p)] for p in route.tolist()]
    w = {}
    for (i, j), c in zip(edges.tolist(), weights):
        w[(i, j)] = w[(j, i)] = c
    assert ids[0] == start and ids[-1] == goal
    assert sum(w[p] for p in zip(ids, ids[1:])) == pytest.approx(best, rel=1e-12)


# ------------------------------------------------------------------------------ round trips

lat_e7 = st.integers(-899_999_999, 899_999_999)
lon_e7 = st.integers(-1_799_999_999, 1_799_999_999)
f32ish = st.floats(-1e6, 1e6, allow_nan=False, width=32)


@st.composite
def missions(draw):
    n = draw(st.integers(1, 8))
    items = [
        MissionItem(
            0,
            mav.MAV_FRAME_GLOBAL,
            mav.MAV_CMD_NAV_WAYPOINT,
            current=1,
            x=draw(lat_e7),
            y=draw(lon_e7),
            z=draw(st.floats(-400, 9000, width=32)),
        )
    ]
    kinds = [
        (mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mav.MAV_CMD_NAV_WAYPOINT),
        (mav.MAV_FRAME_GLOBAL_RELATIVE_ALT, mav.MAV_CMD_NAV_LOITER_TIME),
        (mav.MAV_FRAME_GLOBAL_INT, mav.MAV_CMD_NAV_LAND),
        (mav.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT, mav.MAV_CMD_NAV_LOITER_UNLIM),
        (mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mav.MAV_CMD_NAV_TAKEOFF),
        (mav.MAV_FRAME_MISSION, mav.MAV_CMD_DO_CHANGE_SPEED),
        (mav.MAV_FRAME_MISSION, mav.MAV_CMD_NAV_RETURN_TO_LAUNCH),
    ]
    for seq in range(1, n):
        frame, cmd = draw(st.sampled_from(kinds))
        positioned = frame != mav.MAV_FRAME_MISSION
        items.append(
            MissionItem(
                seq,
                frame,
                cmd,
                autocontinue=draw(st.sampled_from([0, 1])),
                param1=draw(f32ish),
                param2=draw(f32ish),
                param3=draw(f32ish),
                param4=draw(f32ish),
                x=draw(lat_e7) if positioned else 0,
                y=draw(lon_e7) if positioned else 0,
                z=draw(st.floats(-400, 9000, width=32)) if positioned else 0.0,
            )
        )
    return Mission(tuple(items))


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(missions(), st.sampled_from([".waypoints", ".plan", ".geojson"]))
def test_mission_items_round_trip_through_every_file_format(tmp_path, m, suffix):
    back = read_mission_file(write_mission(tmp_path / f"m{suffix}", m, flavour="ardupilot")).mission
    assert len(back) == len(m)
    for a, b in zip(m, back):
        for f in ("seq", "frame", "command", "autocontinue", "x", "y", "mission_type"):
            assert getattr(a, f) == getattr(b, f), (a.seq, f)
        for f in ("param1", "param2", "param3", "param4", "z"):
            assert getattr(a, f) == getattr(b, f), (a.seq, f, getattr(a, f), getattr(b, f))


@settings(max_examples=60, deadline=None)
@given(
    st.floats(-80.0, 80.0),
    st.floats(-179.9, 179.9),
    st.floats(-500.0, 3000.0),
    st.lists(st.tuples(st.floats(-400.0, 400.0), st.floats(-400.0, 400.0)), min_size=1, max_size=20),
)
def test_enu_to_wgs84_and_back_within_1cm_about_random_origins(lat, lon, alt, pts_km):
    o = Origin(lat, lon, alt)
    e, n = np.array(pts_km).T
    la, lo = geo.enu_km_to_geodetic(e, n, o)
    e2, n2 = geo.geodetic_to_enu_km(la, lo, o)
    assert np.max(np.hypot(e2 - e, n2 - n)) < 1e-5  # km: 1 cm
