"""Threats known only roughly: the survivability of a route over sampled threat fields, and the
expected-kill-probability field a robust plan is made in.

A threat may carry ``position_sigma_km`` (its site is c + e, e ~ N(0, s^2 I), isotropic) and
``pk_max_sigma`` (its pk_max is N(pk_max, p^2) clipped to (0, 1]). Two uses:

- the judge (:func:`survivability_distribution`): S of a route in each of N threat fields drawn
  from those errors (seeded), summarised as mean, p5, p50, p95;
- the planning field (:func:`expected_field`): the closed-form expected Pk at a point. With a
  Gaussian position error a Gaussian threat stays Gaussian, wider and lower:

      E[pk exp(-|x - c - e|^2 / (2 sigma^2))] = E[pk] * sigma^2 / (sigma^2 + s^2)
                                                 * exp(-|x - c|^2 / (2 (sigma^2 + s^2)))

  so ``--robust`` plans in the field of threats with sigma' = sqrt(sigma^2 + s^2) and
  pk' = E[pk] sigma^2 / (sigma^2 + s^2) (E[pk] the mean of the clipped normal), then is judged by
  the Monte Carlo. It is exact for Pk at a fixed point; a segment's S uses its closest approach,
  which moves with e, so the plan is a good route for the expected field, not a proof of the best
  expected S.

Pure: arrays in, arrays out. Units: km.

>>> import numpy as np
>>> f = expected_field([[0.0, 0.0]], [3.0], [0.8], [4.0], [0.0])
>>> float(f.sigma_km[0]), round(float(f.pk_max[0]), 4)
(5.0, 0.288)
"""

from __future__ import annotations

import numpy as np
from scipy.special import ndtr

from ..errors import PlanningError
from .survivability import ThreatField, path_cost

#: pk_max of a sampled threat is clipped to [PK_FLOOR, 1] (a pk of 0 is no threat: this one is
#: below the survivability kernels' cut-off, so it counts for nothing).
PK_FLOOR = 1e-12


def _arrays(xy_km, sigma_km, pk_max, position_sigma_km, pk_max_sigma):
    xy = np.asarray(xy_km, dtype=float).reshape(-1, 2)
    arrs = [np.broadcast_to(np.asarray(a, dtype=float), (len(xy),)) for a in (sigma_km, pk_max)]
    errs = [np.broadcast_to(np.asarray(a, dtype=float), (len(xy),)) for a in (position_sigma_km, pk_max_sigma)]
    if any(np.any(~(e >= 0)) for e in errs):
        raise PlanningError("position_sigma_km and pk_max_sigma must be >= 0")
    return xy, *arrs, *errs


def clipped_normal_mean(mu, s, lo: float = 0.0, hi: float = 1.0) -> np.ndarray:
    """E[clip(X, lo, hi)] for X ~ N(mu, s^2) (``mu`` where s is 0).

    >>> clipped_normal_mean([0.9, 0.5], [0.2, 0.0]).round(4).tolist()
    [0.8604, 0.5]
    """
    mu, s = (np.atleast_1d(a) for a in np.broadcast_arrays(np.asarray(mu, dtype=float), np.asarray(s, dtype=float)))
    out = np.array(np.clip(mu, lo, hi), dtype=float)
    k = s > 0
    m, sd = mu[k], s[k]
    a, b = (lo - m) / sd, (hi - m) / sd
    phi = lambda z: np.exp(-0.5 * z * z) / np.sqrt(2 * np.pi)
    inside = m * (ndtr(b) - ndtr(a)) + sd * (phi(a) - phi(b))
    out[k] = lo * ndtr(a) + inside + hi * (1.0 - ndtr(b))
    return out


def expected_field(xy_km, sigma_km, pk_max, position_sigma_km, pk_max_sigma) -> ThreatField:
    """The field of expected kill probabilities (module doc)."""
    xy, sigma, pk, ps, pks = _arrays(xy_km, sigma_km, pk_max, position_sigma_km, pk_max_sigma)
    wide2 = sigma**2 + ps**2
    pk_mean = clipped_normal_mean(pk, pks, PK_FLOOR, 1.0)
    return ThreatField.from_arrays(xy, np.sqrt(wide2), np.maximum(pk_mean * sigma**2 / wide2, PK_FLOOR))


def sampled_fields(xy_km, sigma_km, pk_max, position_sigma_km, pk_max_sigma, samples: int, seed: int):
    """``samples`` threat fields drawn from the errors, seeded (numpy's default_rng(seed)): a
    list of :class:`~mavplan.planning.survivability.ThreatField`."""
    xy, sigma, pk, ps, pks = _arrays(xy_km, sigma_km, pk_max, position_sigma_km, pk_max_sigma)
    if int(samples) < 1:
        raise PlanningError(f"samples must be at least 1, got {samples!r}")
    sites, p = _draws(xy, pk, ps, pks, samples, seed)
    return [ThreatField.from_arrays(sites[i], sigma, p[i]) for i in range(len(sites))]


def _draws(xy, pk, ps, pks, samples: int, seed: int):
    """The sampled sites (n, M, 2) and pk_max (n, M): numpy's default_rng(seed), positions first."""
    rng = np.random.default_rng(int(seed))
    n = int(samples)
    e = rng.standard_normal((n, len(xy), 2)) * ps[None, :, None]
    p = np.clip(pk[None, :] + rng.standard_normal((n, len(xy))) * pks[None, :], PK_FLOOR, 1.0)
    return xy[None] + e, p


def sampled_survivability(route_km, xy_km, sigma_km, pk_max, position_sigma_km, pk_max_sigma, samples, seed,
                          worst: bool = False) -> np.ndarray:  # fmt: skip
    """S of ``route_km`` in each of the fields :func:`sampled_fields` draws (the same draws),
    computed at once in numpy (closest approach of every segment to every sampled site) instead
    of one field at a time: the same J to the kernels' cut-off (a pair below Pk 1e-12 counts 0
    there, its -ln(1 - Pk) here, less than 1e-12 each). Blocks of samples bound the memory."""
    xy, sigma, pk, ps, pks = _arrays(xy_km, sigma_km, pk_max, position_sigma_km, pk_max_sigma)
    P = np.asarray(route_km, dtype=float).reshape(-1, 2)
    sites, pks_s = _draws(xy, pk, ps, pks, samples, seed)
    a, d = P[:-1], np.diff(P, axis=0)  # (K, 2)
    L2 = np.maximum((d * d).sum(axis=1), 1e-300)
    kappa = 1.0 / (2.0 * sigma**2)
    out = np.empty(len(sites))
    block = max(1, 2_000_000 // max(1, len(xy) * len(d)))
    for s0 in range(0, len(sites), block):
        c = sites[s0 : s0 + block, :, None, :] - a[None, None]  # (b, M, K, 2)
        t = np.clip((c * d).sum(axis=-1) / L2, 0.0, 1.0)
        v = c - t[..., None] * d
        u = pks_s[s0 : s0 + block, :, None] * np.exp(-kappa[None, :, None] * (v * v).sum(axis=-1))
        J = -np.log1p(-np.minimum(u, 1.0 - 1e-12))  # (b, M, K)
        seg = J.max(axis=1) if worst else J.sum(axis=1)
        out[s0 : s0 + block] = np.exp(-seg.sum(axis=1))
    return out


def survivability_distribution(route_km, fields, worst: bool = False) -> dict:
    """S of ``route_km`` in each of ``fields``: ``mean``, ``p5``, ``p50``, ``p95`` and the
    ``values`` (one per field, in order)."""
    P = np.asarray(route_km, dtype=float).reshape(-1, 2)
    return summarise(np.exp(-np.array([path_cost(P, f, worst) for f in fields])))


def summarise(S) -> dict:
    """``mean``, ``p5``, ``p50``, ``p95`` and the ``values`` of the survivabilities ``S``."""
    S = np.asarray(S, dtype=float)
    p5, p50, p95 = np.percentile(S, [5, 50, 95])
    return {"mean": float(S.mean()), "p5": float(p5), "p50": float(p50), "p95": float(p95), "values": S}


def has_uncertainty(position_sigma_km, pk_max_sigma) -> bool:
    """Whether any threat carries an error."""
    return bool(np.any(np.asarray(position_sigma_km) > 0) or np.any(np.asarray(pk_max_sigma) > 0))


#: The judge's default when a scenario has threat errors but no ``[uncertainty]`` table.
DEFAULT_SAMPLES, DEFAULT_SEED = 100, 0


def threat_arrays(scenario):
    """(xy_km, sigma_km, pk_max, position_sigma_km, pk_max_sigma) of the scenario's threats."""
    ts = scenario.threats
    return (
        scenario.threat_xy_km,
        scenario.threat_sigma_km,
        scenario.threat_pk_max,
        np.array([t.position_sigma_km for t in ts], dtype=float),
        np.array([t.pk_max_sigma for t in ts], dtype=float),
    )


def judge(scenario, route_km, samples: int | None = None, seed: int | None = None) -> dict:
    """The ``uncertainty`` report of ``route_km`` in the scenario: ``samples``, ``seed`` (the
    scenario's ``[uncertainty]`` unless given, else 100 and 0), ``mean``, ``p5``, ``p50``, ``p95``."""
    u = scenario.uncertainty
    n = samples if samples is not None else (u.samples if u else DEFAULT_SAMPLES)
    s = seed if seed is not None else (u.seed if u else DEFAULT_SEED)
    d = summarise(sampled_survivability(route_km, *threat_arrays(scenario), n, s, scenario.aggregation == "worst"))
    d.pop("values")
    return {"samples": int(n), "seed": int(s), **d}


def plan_robust(scenario, options=None):
    """The plan made in the expected-Pk field (module doc), its routes scored in the nominal
    field as every plan's are; and the planned route's S in the expected field."""
    from dataclasses import replace

    from .pipeline import plan_route
    from .results import RouteEval

    if not has_uncertainty(*threat_arrays(scenario)[3:]):
        raise PlanningError("a robust plan needs threats with position_sigma_km or pk_max_sigma")
    from .options import PlanOptions

    opts = (options or PlanOptions()).resolved()
    if opts.max_length_km is None and scenario.route.length_limit_km is not None:
        opts = replace(opts, max_length_km=scenario.route.length_limit_km)
    worst = scenario.aggregation == "worst"
    wide = expected_field(*threat_arrays(scenario))
    r = plan_route(
        wide, scenario.area.lower_km, scenario.area.upper_km, scenario.route.start_km, scenario.route.goal_km,
        worst=worst, options=opts, name=scenario.name,
    )  # fmt: skip
    nominal = ThreatField.from_scenario(scenario)
    expected_s = r.optimized.survivability
    return replace(
        r,
        initial=RouteEval.of(r.initial.waypoints_km, nominal, worst, r.length_weight),
        optimized=RouteEval.of(r.optimized.waypoints_km, nominal, worst, r.length_weight),
    ), expected_s
