"""Scale (issue 12): the grid-culled survivability equals the full sum over every threat within
the stated bound, the grid finds every candidate pair, and a 20,000-threat plan runs. No timed
asserts (the benchmark is tools/bench_scale.py)."""

import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mavplan.planning.pipeline import plan_route
from mavplan.planning.survivability import PK_CUTOFF, ThreatField, candidate_pairs, path_cost, segments_cost

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tools"))
from make_scenarios import random_field


def closest_d2(a, b, xy):
    """Squared closest approach of every segment a[k] -> b[k] to every site: (n, m)."""
    e = (b - a)[:, None, :]
    r = xy[None, :, :] - a[:, None, :]
    L2 = np.broadcast_to((e**2).sum(-1), r.shape[:2])
    t = np.clip(np.divide((r * e).sum(-1), L2, out=np.zeros(r.shape[:2]), where=L2 > 0), 0.0, 1.0)
    return ((r - t[..., None] * e) ** 2).sum(-1)


def full_cost(a, b, field, worst=False):
    """J of each segment over every threat, nothing culled (the same capped Pk as the kernels)."""
    u = np.minimum(field.pk_max * np.exp(-field.kappa * closest_d2(a, b, field.xy_km)), 1.0 - 1e-12)
    Jij = -np.log1p(-u)
    return Jij.max(axis=1) if worst else Jij.sum(axis=1)


def culling_bound(field, worst=False):
    """The stated bound on |J_culled - J_full| of one segment: every culled pair has Pk below
    PK_CUTOFF, so adds at most -ln(1 - PK_CUTOFF) to J (at most one such pair counts when the
    worst threat is taken)."""
    return (1 if worst else len(field)) * -np.log1p(-PK_CUTOFF)


def make_field(seed, m, size, sigma_hi, cluster):
    rng = np.random.default_rng(seed)
    if cluster:  # most threats in a small patch, a few far out: cells of very unequal load
        k = min(3, m - 1)
        xy = np.vstack([rng.normal(0.5 * size, 0.02 * size + 0.01, (m - k, 2)), rng.uniform(-size, 2 * size, (k, 2))])
    else:
        xy = rng.uniform(0.0, size, (m, 2))
    return ThreatField.from_arrays(xy, rng.uniform(0.05, sigma_hi, m), rng.uniform(1e-13, 1.0, m))


def make_segments(seed, n, size):
    rng = np.random.default_rng(seed + 1)
    a = rng.uniform(-0.5 * size, 1.5 * size, (n, 2))
    b = a + rng.normal(0.0, 0.3 * size, (n, 2)) * rng.choice([0.0, 0.01, 1.0, 5.0], (n, 1))
    b[: n // 8, 0] = a[: n // 8, 0]  # vertical segments
    b[n // 8 : n // 4, 1] = a[n // 8 : n // 4, 1]  # horizontal ones
    return a, b


fields = st.tuples(
    st.integers(0, 10**6),
    st.integers(1, 300),
    st.sampled_from([1.0, 30.0, 400.0]),
    st.sampled_from([0.5, 3.0, 20.0]),
    st.booleans(),
)


@settings(max_examples=60, deadline=None)
@given(fields, st.booleans())
def test_grid_culled_cost_equals_the_full_sum_within_the_bound(spec, worst):
    seed, m, size, sigma_hi, cluster = spec
    field = make_field(seed, m, size, sigma_hi, cluster)
    a, b = make_segments(seed, 40, size)
    J, _ = segments_cost(a, b, field, worst)
    ref = full_cost(a, b, field, worst)
    assert np.all(J <= ref + 1e-12 * np.maximum(ref, 1.0))  # culling only leaves terms out
    assert np.all(ref - J <= culling_bound(field, worst) + 1e-12 * np.maximum(ref, 1.0))


@settings(max_examples=40, deadline=None)
@given(fields, st.floats(0.0, 50.0))
def test_grid_finds_every_candidate_pair(spec, margin):
    seed, m, size, sigma_hi, cluster = spec
    field = make_field(seed, m, size, sigma_hi, cluster)
    a, b = make_segments(seed, 30, size)
    ptr, idx = candidate_pairs(a, b, field, margin_km=margin)
    d2 = closest_d2(a, b, field.xy_km)
    r2 = (field.rcut_km + margin) ** 2
    for k in range(len(a)):
        got = idx[ptr[k] : ptr[k + 1]]
        assert np.all(np.diff(got) > 0)  # increasing threat order, no repeats
        sure = np.flatnonzero(d2[k] <= r2 * (1 - 1e-9))  # (pairs on the radius itself: either way)
        maybe = np.flatnonzero(d2[k] <= r2 * (1 + 1e-9))
        assert set(sure) <= set(got) <= set(maybe)


def test_lists_and_grid_give_the_same_cost():
    field = make_field(7, 500, 100.0, 3.0, False)
    a, b = make_segments(7, 200, 100.0)
    for worst in (False, True):
        J1, G1 = segments_cost(a, b, field, worst)
        J2, G2 = segments_cost(a, b, field, worst, pairs=candidate_pairs(a, b, field))
        np.testing.assert_allclose(J1, J2, rtol=1e-12, atol=1e-300)
        np.testing.assert_allclose(G1, G2, rtol=1e-9, atol=1e-12)


def test_threats_of_very_different_sizes_are_searched_in_layers():
    """One sigma-50 km threat among 2,000 of 0.5-3 km: the small ones are not searched with its
    reach (a layer each), and the costs are still the full sums within the bound."""
    rng = np.random.default_rng(3)
    xy = rng.uniform(0.0, 200.0, (2000, 2))
    sigma = rng.uniform(0.5, 3.0, 2000)
    sigma[17] = 50.0
    field = ThreatField.from_arrays(xy, sigma, rng.uniform(0.2, 0.6, 2000))
    g = field.grid
    assert len(g.reach_km) >= 2 and g.reach_km[0] == field.rcut_km.max() and g.reach_km[1] < 0.2 * g.reach_km[0]
    assert sorted(g.members.tolist()) == list(range(2000))
    a, b = make_segments(3, 300, 200.0)
    J, _ = segments_cost(a, b, field)
    ref = full_cost(a, b, field)
    assert np.all(np.abs(J - ref) <= culling_bound(field) + 1e-12 * np.maximum(ref, 1.0))
    ptr, idx = candidate_pairs(a, b, field)
    np.testing.assert_allclose(segments_cost(a, b, field, pairs=(ptr, idx))[0], J, rtol=1e-12, atol=0)


def test_a_far_or_empty_field():
    assert len(ThreatField.from_arrays(np.zeros((0, 2)), []).grid.members) == 0
    f = ThreatField.from_arrays([[0.0, 0.0], [1e6, 1e6]], [1.0, 1.0])  # two cells across a huge span
    J = segments_cost(np.array([[-2.0, 0.0], [1e6 - 1, 1e6]]), np.array([[2.0, 0.0], [1e6 + 1, 1e6]]), f)[0]
    np.testing.assert_allclose(J, -np.log1p(-(1.0 - 1e-12)) * np.ones(2))
    far = segments_cost(np.array([[5e5, -1e150]]), np.array([[5e5, 1e150]]), f)[0]  # (past any cell)
    assert far[0] == 0.0


def test_a_20000_threat_plan_runs():
    """The issue's dense case: 20,000 threats, sigma 0.5-3 km, in 400 x 400 km."""
    xy, sigma, pk = random_field(20000, 400.0, seed=20000, sigma_km=(0.5, 3.0))
    field = ThreatField.from_arrays(xy, sigma, pk)
    r = plan_route(field, (0.0, 0.0), (400.0, 400.0), (20.0, 20.0), (380.0, 380.0))
    assert len(r.roadmap.edges) > 50000
    assert 0.0 < r.initial.survivability <= r.optimized.survivability
    P = r.optimized.waypoints_km
    J_lists = float(segments_cost(P[:-1], P[1:], field, pairs=candidate_pairs(P[:-1], P[1:], field))[0].sum())
    assert path_cost(P, field) == pytest.approx(J_lists, rel=1e-12)
