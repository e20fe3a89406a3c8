"""Threats known only roughly (mavplan/planning/uncertainty.py, issue 14): the expected-Pk field
against a Monte Carlo of Pk itself, seeded samples, the judge's distribution, the scenario
fields, and `mavplan plan --robust`."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mavplan.cli import main
from mavplan.errors import ScenarioError
from mavplan.planning.scenario import load_scenario, scenario_from_dict
from mavplan.planning.survivability import ThreatField, path_cost
from mavplan.planning.uncertainty import (
    clipped_normal_mean,
    expected_field,
    judge,
    sampled_fields,
    survivability_distribution,
)

MISSIONS = Path(__file__).resolve().parent.parent / "missions"


def test_the_clipped_normal_mean_is_what_sampling_gives():
    rng = np.random.default_rng(3)
    for mu, s in ((0.9, 0.2), (0.1, 0.3), (0.5, 0.05), (1.0, 0.5)):
        mc = np.clip(rng.normal(mu, s, 400_000), 0, 1).mean()
        assert clipped_normal_mean(mu, s)[0] == pytest.approx(mc, abs=2e-3)


def test_the_expected_field_is_the_mean_kill_probability_at_each_point():
    xy, sigma, pk, ps = np.array([[10.0, 5.0]]), np.array([3.0]), np.array([0.7]), np.array([4.0])
    f = expected_field(xy, sigma, pk, ps, [0.0])
    rng = np.random.default_rng(5)
    sites = xy + rng.normal(0, ps[0], (200_000, 2))
    for x in ([10.0, 5.0], [14.0, 5.0], [10.0, -3.0]):
        mc = (pk[0] * np.exp(-np.sum((np.asarray(x) - sites) ** 2, axis=1) / (2 * sigma[0] ** 2))).mean()
        d2 = np.sum((np.asarray(x) - f.xy_km[0]) ** 2)
        closed = f.pk_max[0] * np.exp(-d2 / (2 * f.sigma_km[0] ** 2))
        assert closed == pytest.approx(mc, rel=1e-2)


def test_samples_are_seeded_and_without_errors_every_sample_is_the_nominal_field():
    xy, sigma, pk = np.array([[0.0, 0.0], [5.0, 5.0]]), np.array([2.0, 2.0]), np.array([0.8, 0.5])
    a = sampled_fields(xy, sigma, pk, [3.0, 3.0], [0.1, 0.1], 20, seed=9)
    b = sampled_fields(xy, sigma, pk, [3.0, 3.0], [0.1, 0.1], 20, seed=9)
    c = sampled_fields(xy, sigma, pk, [3.0, 3.0], [0.1, 0.1], 20, seed=10)
    assert all(np.array_equal(x.xy_km, y.xy_km) and np.array_equal(x.pk_max, y.pk_max) for x, y in zip(a, b))
    assert not np.array_equal(a[0].xy_km, c[0].xy_km)
    route = np.array([[-5.0, 0.0], [2.0, 2.0], [10.0, 5.0]])
    d = survivability_distribution(route, a)
    assert d["p5"] <= d["p50"] <= d["p95"] and len(d["values"]) == 20
    assert min(d["values"]) < max(d["values"])
    same = sampled_fields(xy, sigma, pk, 0.0, 0.0, 5, seed=1)
    nominal = np.exp(-path_cost(route, ThreatField.from_arrays(xy, sigma, pk), False))
    assert survivability_distribution(route, same)["values"] == pytest.approx([nominal] * 5)


def base(**extra):
    d = {
        "origin": {"lat_deg": 36.0, "lon_deg": 127.0},
        "area": {"x_km": [0, 30], "y_km": [0, 30]},
        "route": {"start_km": [2, 2], "goal_km": [28, 28], "altitude_m": 500},
        "threats": [{"x_km": 15, "y_km": 15, "sigma_km": 2, "position_sigma_km": 2.0, "pk_max_sigma": 0.1}],
    }
    d.update(extra)
    return d


def test_scenario_fields_are_read_checked_and_round_trip():
    s = scenario_from_dict(base(uncertainty={"samples": 50, "seed": 4}))
    assert (s.threats[0].position_sigma_km, s.threats[0].pk_max_sigma) == (2.0, 0.1)
    assert (s.uncertainty.samples, s.uncertainty.seed) == (50, 4)
    assert scenario_from_dict(s.to_dict()) == s
    for bad, where in (
        ({"uncertainty": {"samples": 0}}, "uncertainty.samples"),
        ({"uncertainty": {"samples": 2.5}}, "uncertainty.samples"),
        ({"uncertainty": {"samples": 10, "seed": -1}}, "uncertainty.seed"),
        ({"uncertainty": {"seed": 1}}, "uncertainty.samples"),
    ):
        with pytest.raises(ScenarioError) as e:
            scenario_from_dict(base(**bad))
        assert where in str(e.value)
    d = base()
    d["threats"][0]["position_sigma_km"] = -1
    with pytest.raises(ScenarioError, match=r"threats\[0\]\.position_sigma_km"):
        scenario_from_dict(d)
    r = judge(s, [[2, 2], [28, 28]])
    assert (r["samples"], r["seed"]) == (50, 4) and set(r) == {"samples", "seed", "mean", "p5", "p50", "p95"}


@pytest.mark.timeout(120)
def test_plan_reports_the_distribution_and_robust_gains_p5_on_the_400km_example(capsys):
    path = str(MISSIONS / "paper-400km-uncertain.toml")
    assert main(["plan", path, "--json"]) == 0
    nominal = json.loads(capsys.readouterr().out)
    u = nominal["uncertainty"]
    assert (u["samples"], u["seed"], u["robust"]) == (200, 1, False)
    assert u["p5"] <= u["p50"] <= u["p95"] and u["mean"] < nominal["optimized"]["survivability"]
    assert main(["plan", path, "--json", "--robust"]) == 0
    robust = json.loads(capsys.readouterr().out)["uncertainty"]
    assert robust["robust"] and robust["nominal_plan"]["p5"] == pytest.approx(u["p5"])
    assert robust["p5"] > u["p5"]  # measured: 0.0731 against 0.0612 with 200 samples, seed 1
    s = load_scenario(path)
    assert judge(s, robust and nominal["optimized"]["waypoints_km"])["p5"] == pytest.approx(u["p5"])


def test_robust_without_threat_errors_is_exit_2_naming_it(capsys):
    assert main(["plan", str(MISSIONS / "paper-30km.toml"), "--robust"]) == 2
    assert "--robust" in capsys.readouterr().err


@pytest.mark.parametrize("worst", [False, True])
def test_the_vectorised_judge_equals_the_kernels_field_by_field(worst):
    s = load_scenario(MISSIONS / "paper-400km-uncertain.toml")
    from mavplan.planning.pipeline import plan
    from mavplan.planning.uncertainty import sampled_survivability, threat_arrays

    route = plan(s).optimized.waypoints_km
    arrays = threat_arrays(s)
    fast = sampled_survivability(route, *arrays, 40, 11, worst)
    slow = survivability_distribution(route, sampled_fields(*arrays, 40, 11), worst)["values"]
    assert np.max(np.abs(np.log(fast) - np.log(slow))) < 1e-9  # J, each sample: the kernels' cut-off
