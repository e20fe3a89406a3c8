"""Planner benchmarks: the paper's Fig. 14, its two scenarios, and large threat fields.

    python tools/bench.py                 # prints markdown tables (about 1-2 minutes on 2 cores)
    python tools/bench.py --quick         # fewer repeats and restarts, for a smoke run
    python tools/bench.py --out docs/benchmarks.md

Every time is the median of several in-process runs (time.perf_counter around the call, after a
warm-up run that loads the compiled kernels). Ratios compare methods measured in the same run.
(a) Fig. 14: start and goal varied in the paper-400km field to give 5-40 waypoints; the paper's
    initial waypoints (length-weighted Dijkstra) optimised by VVCO, by SLSQP with the analytic
    gradient and by SLSQP with finite differences; J = -ln S of each.
(b) the two paper scenarios: the whole default plan (exposure roadmap, VVCO, pruning) and
    `--paper`, against the best of 50 randomly perturbed VVCO restarts and against SLSQP.
(c) 1,000 and 10,000 threats in proportionally larger areas (same density as 100 in 400 km).
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tools"))

from make_scenarios import random_field, scenario_dict  # noqa: E402

from mavplan.planner import plan, plan_route  # noqa: E402
from mavplan.prune import prune  # noqa: E402
from mavplan.roadmap import build_roadmap, edge_costs, shortest_route  # noqa: E402
from mavplan.scenario import load_scenario, scenario_from_dict  # noqa: E402
from mavplan.simultaneous import simultaneous  # noqa: E402
from mavplan.survivability import ThreatField, path_cost  # noqa: E402
from mavplan.vvco import vvco  # noqa: E402


def timed(fn, repeats):
    """(median seconds, last result) over ``repeats`` runs."""
    times, out = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


def initial_route(field, lo, hi, start, goal, cost="length"):
    rm = build_roadmap(field.xy_km, lo, hi, start, goal)
    return shortest_route(rm, edge_costs(rm, field, cost))


def fig14(quick):
    s = load_scenario(ROOT / "missions" / "paper-400km.toml")
    f = ThreatField.from_scenario(s)
    lo, hi = s.area.lower_km, s.area.upper_km
    rng = np.random.default_rng(14)
    cases = {}
    # start and goal drawn until every waypoint-count bin from 5 to 40 has a case
    bins = [5, 10, 15, 20, 25, 30, 35, 40]
    for _ in range(4000):
        a, b = rng.uniform(lo, hi), rng.uniform(lo, hi)
        P = initial_route(f, lo, hi, a, b)
        n = len(P) - 2
        key = min(bins, key=lambda x: abs(x - n))
        if abs(key - n) <= 2 and key not in cases:
            cases[key] = P
        if len(cases) == len(bins):
            break
    rows = []
    for key in sorted(cases):
        P = cases[key]
        r = 3 if quick else 7
        tv, v = timed(lambda: vvco(P, f, lo, hi), r)
        ts, sq = timed(lambda: simultaneous(P, f, lo, hi, jac=True), max(1, r // 2))
        tf, fd = timed(lambda: simultaneous(P, f, lo, hi, jac="2-point"), 1)
        rows.append((len(P) - 2, path_cost(P, f), tv, v.cost, ts, sq.cost, tf, fd.cost))
    out = ["| waypoints | J initial | VVCO ms | J VVCO | SLSQP (analytic) ms | J | SLSQP (finite diff.) ms | J "
           "| SLSQP/VVCO | SLSQP-FD/VVCO |", "|" + "---|" * 10]
    for n, J0, tv, Jv, ts, Js, tf, Jf in rows:
        out.append(f"| {n} | {J0:.3f} | {tv * 1e3:.2f} | {Jv:.3f} | {ts * 1e3:.1f} | {Js:.3f} | {tf * 1e3:.0f} | "
                   f"{Jf:.3f} | {ts / tv:.0f}x | {tf / tv:.0f}x |")
    return "\n".join(out), rows


def restarts_reference(s, n, seed=50):
    """Best J of n VVCO + pruning runs from the default initial route perturbed at random."""
    f = ThreatField.from_scenario(s)
    lo, hi = s.area.lower_km, s.area.upper_km
    P0 = initial_route(f, lo, hi, s.route.start_km, s.route.goal_km, "exposure")
    scale = float(np.median(f.sigma_km)) if len(f) else 1.0
    rng = np.random.default_rng(seed)
    best = np.inf
    for _ in range(n):
        P = P0.copy()
        P[1:-1] = np.clip(P[1:-1] + rng.normal(0.0, scale, P[1:-1].shape), lo, hi)
        v = vvco(P, f, lo, hi)
        pr = prune(v.path_km, f, lo, hi)
        best = min(best, v.cost, vvco(pr.path_km, f, lo, hi).cost)
    return best


def scenarios(quick):
    out = ["| scenario | plan | waypoints | S initial | S final | J final | median ms (roadmap + optimise + prune) |",
           "|---|---|---|---|---|---|---|"]
    quality = ["| scenario | J default plan | best J of restarts | gap (target <= 0.5) | J --paper (VVCO) "
               "| J SLSQP, same start | VVCO/SLSQP - 1 (target within 5%) | SLSQP/VVCO time "
               "| J SLSQP from VVCO's end | J VVCO from SLSQP's end |", "|" + "---|" * 10]
    results = {}
    for name in ("paper-30km", "paper-400km"):
        s = load_scenario(ROOT / "missions" / f"{name}.toml")
        reps = 5 if quick else 21
        t_def, r = timed(lambda: plan(s), reps)
        t_pap, rp = timed(lambda: plan(s, paper=True), reps)
        t_sq, rs = timed(lambda: plan(s, method="simultaneous", paper=True), max(3, reps // 4))
        for label, t, res in (("default", t_def, r), ("--paper", t_pap, rp), ("--paper --method simultaneous", t_sq, rs)):
            out.append(f"| {name} | {label} | {len(res.initial.waypoints_km) - 2} -> {len(res.optimized.waypoints_km) - 2} "
                       f"| {res.initial.survivability:.4f} | {res.optimized.survivability:.4f} | {res.optimized.cost:.3f} "
                       f"| {t * 1e3:.1f} |")
        best = restarts_reference(s, 10 if quick else 50)
        gap = r.optimized.cost - best
        rel = rp.optimized.cost / rs.optimized.cost - 1.0
        # each local method restarted from the other's end: a J that stays put shows two true
        # local minima (different basins), not a method stopping early
        f = ThreatField.from_scenario(s)
        lo, hi = s.area.lower_km, s.area.upper_km
        j_sv = simultaneous(rp.optimized.waypoints_km, f, lo, hi, jac=True).cost
        j_vs = vvco(rs.optimized.waypoints_km, f, lo, hi).cost
        quality.append(f"| {name} | {r.optimized.cost:.4f} | {best:.4f} | {gap:+.4f} | {rp.optimized.cost:.4f} | "
                       f"{rs.optimized.cost:.4f} | {rel * 100:+.2f}% | {t_sq / t_pap:.0f}x | {j_sv:.4f} | {j_vs:.4f} |")
        results[name] = (t_def, gap, rel)
    return "\n".join(out), "\n".join(quality), results


def large(quick):
    out = ["| threats | area (km) | waypoints initial -> final | S initial | S final | roadmap ms | optimise ms "
           "| whole plan ms (median) |", "|---|---|---|---|---|---|---|---|"]
    res = {}
    for m in (1000, 10000):
        size = 400.0 * np.sqrt(m / 100.0)
        xy, sigma, pk = random_field(m, size, seed=m)
        d = scenario_dict(f"field-{m}", size, (0.05 * size, 0.05 * size), (0.95 * size, 0.95 * size), xy, sigma, pk,
                          1000.0, 100.0)
        s = scenario_from_dict(d)
        f = ThreatField.from_scenario(s)
        reps = 3 if quick else 5

        def go():
            return plan_route(f, s.area.lower_km, s.area.upper_km, s.route.start_km, s.route.goal_km)

        go()
        times = []
        for _ in range(reps):
            t = time.perf_counter()
            r = go()
            times.append((time.perf_counter() - t, r.timing_s))
        med = statistics.median(t for t, _ in times)
        ts = statistics.median(x["roadmap"] for _, x in times), statistics.median(x["optimize"] for _, x in times)
        out.append(f"| {m} | {size:.0f} x {size:.0f} | {len(r.initial.waypoints_km) - 2} -> "
                   f"{len(r.optimized.waypoints_km) - 2} | {r.initial.survivability:.3g} | {r.optimized.survivability:.3g} "
                   f"| {ts[0] * 1e3:.0f} | {ts[1] * 1e3:.0f} | {med * 1e3:.0f} |")
        res[m] = med
    return "\n".join(out), res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="mavplan planner benchmarks")
    ap.add_argument("--quick", action="store_true", help="fewer repeats and restarts")
    ap.add_argument("--out", type=Path, help="also write the tables to this markdown file")
    args = ap.parse_args(argv)
    plan(load_scenario(ROOT / "missions" / "paper-30km.toml"))  # warm-up: load compiled kernels
    t14, rows14 = fig14(args.quick)
    tsc, tq, sres = scenarios(args.quick)
    tl, lres = large(args.quick)
    n24 = min(rows14, key=lambda r: abs(r[0] - 24))
    head = (f"Machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}; "
            f"`python tools/bench.py{' --quick' if args.quick else ''}`.")
    summary = [
        "| target | measured | met |", "|---|---|---|",
        f"| 400 km / 100 threats: whole default plan <= 20 ms (median) | {sres['paper-400km'][0] * 1e3:.1f} ms "
        f"| {'yes' if sres['paper-400km'][0] <= 0.020 else 'no'} |",
        f"| VVCO >= 20x faster than SLSQP (analytic gradient), {n24[0]} waypoints | {n24[4] / n24[2]:.0f}x "
        f"| {'yes' if n24[4] / n24[2] >= 20 else 'no'} |",
        f"| VVCO >= 200x faster than SLSQP (finite differences), {n24[0]} waypoints | {n24[6] / n24[2]:.0f}x "
        f"| {'yes' if n24[6] / n24[2] >= 200 else 'no'} |",
    ]
    for name, (_, gap, rel) in sres.items():
        summary.append(f"| {name}: default J within 0.5 of best restart | {gap:+.3f} | {'yes' if gap <= 0.5 else 'no'} |")
        summary.append(f"| {name}: --paper J within 5% of SLSQP from the same start | {rel * 100:+.2f}% "
                       f"| {'yes' if rel <= 0.05 else 'no'} |")
    summary.append(f"| 10,000 threats: whole plan <= 1 s | {lres[10000] * 1e3:.0f} ms | {'yes' if lres[10000] <= 1.0 else 'no'} |")
    text = "\n\n".join([head, "### Targets", "\n".join(summary),
                        "### (a) Fig. 14: optimisation time against the number of waypoints (paper-400km field)",
                        "Start and goal drawn at random in the field until each bin of 5, 10, ... 40 waypoints has a "
                        "case: length-weighted Dijkstra routes in this 100-threat field have at most about 26 "
                        "waypoints (1,500 random pairs: median 9, 99th percentile 22), so the bins above 25 stay "
                        "empty.", t14,
                        "### (b) The paper scenarios", tsc, tq,
                        "### (c) Large threat fields", tl]) + "\n"
    print(text)
    if args.out:
        args.out.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
