"""Survivability and its gradient against brute force and finite differences."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mavplan.planning.survivability import (
    _PK_CAP,
    ThreatField,
    path_cost,
    path_cost_grad,
    path_segment_costs,
    path_survivability,
)
from mavplan.planning.threat_model import exclusion_radius_km, kill_probability, sigma_from_exclusion_radius_km


def random_field(rng, m=30, size=100.0):
    return ThreatField.from_arrays(rng.uniform(0, size, (m, 2)), rng.uniform(2, 12, m), rng.uniform(0.2, 1.0, m))


def brute_force_segment_S(a, b, field, worst=False, n=20001):
    """Survivability of a segment from dense sampling of its points (closest approach by search).
    The samples include each threat's foot on the segment: near a pk_max-1 centre J is so steep
    that the grid's spacing alone (segment / n) moved it by half (hypothesis drew a segment
    through a centre: the model's capped 27.6 against the samples' 13.8)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    ab = b - a
    feet = np.clip(((field.xy_km - a) @ ab) / max(float(ab @ ab), 1e-300), 0.0, 1.0)
    t = np.concatenate([np.linspace(0, 1, n), feet])[:, None]
    pts = a + t * ab
    d = np.sqrt(((pts[:, None, :] - field.xy_km[None, :, :]) ** 2).sum(-1)).min(axis=0)
    # (a kill probability is capped below 1 as the model caps it, survivability._PK_CAP, so that
    # a segment through a centre with pk_max = 1 keeps a finite J)
    Sij = 1 - np.minimum(kill_probability(d, field.sigma_km, field.pk_max), _PK_CAP)
    return Sij.min() if worst else Sij.prod()


@pytest.mark.parametrize("worst", [False, True])
def test_segment_survivability_matches_dense_sampling(worst):
    rng = np.random.default_rng(1)
    field = random_field(rng)
    path = rng.uniform(0, 100, (8, 2))
    S_total, S_seg = path_survivability(path, field, worst)
    for i in range(len(path) - 1):
        ref = brute_force_segment_S(path[i], path[i + 1], field, worst)
        assert S_seg[i] == pytest.approx(ref, rel=1e-6, abs=1e-9)
    assert S_total == pytest.approx(np.prod(S_seg), rel=1e-12)


def test_kill_probability_formula():
    assert kill_probability(0.0, 5.0, 0.7) == pytest.approx(0.7)
    assert kill_probability(5.0, 5.0, 1.0) == pytest.approx(np.exp(-0.5))


def test_long_route_does_not_underflow():
    # 2,000 segments each with S ~ 0.5: S underflows a float product, J does not
    field = ThreatField.from_arrays([[0.0, 0.0]], [1.0], [0.5])
    path = np.zeros((2001, 2))
    J = path_cost(path, field)
    assert J == pytest.approx(2000 * np.log(2.0), rel=1e-9)


@pytest.mark.parametrize("worst", [False, True])
@pytest.mark.parametrize("lam", [0.0, 0.01])
def test_gradient_matches_finite_differences(worst, lam):
    rng = np.random.default_rng(2)
    field = random_field(rng, m=20, size=60)
    path = rng.uniform(5, 55, (6, 2))
    _, G = path_cost_grad(path, field, worst, lam)
    h = 1e-6
    for k in range(len(path)):
        for c in range(2):
            p1, p2 = path.copy(), path.copy()
            p1[k, c] += h
            p2[k, c] -= h
            fd = (path_cost(p1, field, worst, lam) - path_cost(p2, field, worst, lam)) / (2 * h)
            assert G[k, c] == pytest.approx(fd, rel=1e-4, abs=1e-7)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(0, 50), min_size=4, max_size=4), st.floats(0.5, 10), st.floats(0.01, 1.0))
def test_culling_keeps_the_value(coords, sigma, pk):
    field = ThreatField.from_arrays([[25.0, 25.0], [400.0, 400.0]], [sigma, 5.0], [pk, 1.0])
    a, b = np.array(coords[:2]), np.array(coords[2:])
    J = path_segment_costs(np.array([a, b]), field)[0]
    assert J == pytest.approx(-np.log(brute_force_segment_S(a, b, field, n=4001)), rel=1e-3, abs=1e-9)


def test_exclusion_radius_round_trip():
    r = exclusion_radius_km(7.5, 0.8, 0.05)
    assert kill_probability(r, 7.5, 0.8) == pytest.approx(0.05)
    assert sigma_from_exclusion_radius_km(r, 0.8, 0.05) == pytest.approx(7.5)
    assert exclusion_radius_km(7.5, 0.04, 0.05) == 0.0


def test_bad_field_rejected():
    with pytest.raises(ValueError):
        ThreatField.from_arrays([[0, 0]], [0.0])
    with pytest.raises(ValueError):
        ThreatField.from_arrays([[np.nan, 0]], [1.0])
