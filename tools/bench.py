"""Planner benchmarks: the paper's Fig. 14, its two scenarios, and large threat fields.

    python tools/bench.py                 # prints markdown tables (about 30 s on 2 cores)
    python tools/bench.py --quick         # fewer repeats and restarts, for a smoke run
    python tools/bench.py --out docs/benchmarks.md   # keeps its "## Random fields" section
    python tools/bench_fields.py                       # that section: 30 random paper-like fields

Every time is the median of several in-process runs (time.perf_counter around the call, after a
warm-up run that loads the compiled kernels). Ratios compare methods measured in the same run.
(a) Fig. 14: start and goal varied in the paper-400km field to give 5-40 waypoints; the paper's
    initial waypoints (length-weighted Dijkstra) optimised by VVCO (the paper's nearest-minimum
    step, as in the paper's figure, and with the global scan), by SLSQP with the analytic
    gradient and by SLSQP with finite differences; J = -ln S of each.
(b) the two paper scenarios: the whole default plan (exposure roadmap, VVCO, pruning) and
    `--paper` (both searches), against the best of 50 randomly perturbed restarts and against
    SLSQP from the same start.
(c) 1,000 and 10,000 threats in proportionally larger areas (same density as 100 in 400 km),
    the planning core alone (arrays, no scenario file: its area would be beyond the tangent
    plane's 1000 km; tools/bench_scale.py has the stages and memory up to 100,000).
(d) `--paper` against SLSQP from the same start over random start/goal pairs in the paper-400km
    field (one scenario is one draw of which basin each local method ends in).
"""

from __future__ import annotations

import argparse
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tools"))

from doc_section import replace_section  # noqa: E402
from make_scenarios import random_field  # noqa: E402

from mavplan.planning.options import PlanOptions  # noqa: E402
from mavplan.planning.pipeline import plan, plan_route, warm_up  # noqa: E402
from mavplan.planning.prune import prune  # noqa: E402
from mavplan.planning.roadmap import build_roadmap, edge_costs, shortest_route  # noqa: E402
from mavplan.planning.scenario import load_scenario  # noqa: E402
from mavplan.planning.simultaneous import simultaneous  # noqa: E402
from mavplan.planning.survivability import ThreatField, path_cost  # noqa: E402
from mavplan.planning.vvco import vvco  # noqa: E402


def timed(fn, repeats):
    """(median seconds, last result) over ``repeats`` runs."""
    times, out = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


def timed_options(s, reps, *options):
    """Median seconds of a plan of scenario ``s`` with each of ``options``, interleaved (a
    machine whose speed drifts slows them alike); the last results."""
    times, results = [[] for _ in options], [None] * len(options)
    for _ in range(reps):
        for k, o in enumerate(options):
            t = time.perf_counter()
            results[k] = plan(s, o)
            times[k].append(time.perf_counter() - t)
    return [statistics.median(t) for t in times], results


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
    # length-weighted routes in this field stop at about 26 waypoints; the larger bins get the
    # longest route found with midpoints inserted in its longest segments (marked "densified")
    longest = cases[max(cases)]
    for key in bins:
        if key not in cases and key > len(longest) - 2:
            cases[key] = densified(longest, key)
    rows = []
    for key in sorted(cases):
        P = cases[key]
        r = 3 if quick else 7
        tv, v = timed(lambda: vvco(P, f, lo, hi, search="nearest"), r)
        tg, g = timed(lambda: vvco(P, f, lo, hi, search="global"), r)
        ts, sq = timed(lambda: simultaneous(P, f, lo, hi, jac=True), max(1, r // 2))
        tf, fd = timed(lambda: simultaneous(P, f, lo, hi, jac="2-point"), 1)
        rows.append(
            (len(P) - 2, path_cost(P, f), tv, v.cost, ts, sq.cost, tf, fd.cost, tg, g.cost, len(P) > len(longest))
        )
    out = [
        "| waypoints | J initial | VVCO nearest ms | J | VVCO global ms | J | SLSQP (analytic) ms | J "
        "| SLSQP (finite diff.) ms | J | SLSQP/VVCO nearest | SLSQP-FD/VVCO nearest | SLSQP/VVCO global |",
        "|" + "---|" * 13,
    ]
    for n, J0, tv, Jv, ts, Js, tf, Jf, tg, Jg, dense in rows:
        out.append(
            f"| {n}{' (densified)' if dense else ''} | {J0:.3f} | {tv * 1e3:.2f} | {Jv:.3f} "
            f"| {tg * 1e3:.1f} | {Jg:.3f} | {ts * 1e3:.1f} "
            f"| {Js:.3f} | {tf * 1e3:.0f} | {Jf:.3f} | {ts / tv:.0f}x | {tf / tv:.0f}x | {ts / tg:.1f}x |"
        )
    return "\n".join(out), rows


def densified(P, n):
    """``P`` with midpoints inserted, one at a time in its longest segment, until it has ``n``
    interior waypoints: the same route, its J a little higher (each new segment counts the
    threats near it once more)."""
    P = np.asarray(P, dtype=float)
    while len(P) - 2 < n:
        i = int(np.argmax(np.hypot(*np.diff(P, axis=0).T)))
        P = np.insert(P, i + 1, 0.5 * (P[i] + P[i + 1]), axis=0)
    return P


def restarts_reference(s, n, seed=50):
    """Best J of n runs of the default pipeline's optimiser (VVCO, pruning, VVCO with the global
    scan) from the default initial route perturbed at random."""
    f = ThreatField.from_scenario(s)
    lo, hi = s.area.lower_km, s.area.upper_km
    P0 = initial_route(f, lo, hi, s.route.start_km, s.route.goal_km, "exposure")
    scale = float(np.median(f.sigma_km)) if len(f) else 1.0
    rng = np.random.default_rng(seed)
    best = np.inf
    for _ in range(n):
        P = P0.copy()
        P[1:-1] = np.clip(P[1:-1] + rng.normal(0.0, scale, P[1:-1].shape), lo, hi)
        v = vvco(P, f, lo, hi, search="nearest")
        pr = prune(v.path_km, f, lo, hi)
        best = min(best, v.cost, vvco(pr.path_km, f, lo, hi, search="global").cost)
    return best


def scenarios(quick):
    out = [
        "| scenario | plan | waypoints | S initial | S final | J final | median ms (roadmap + optimise + prune) |",
        "|---|---|---|---|---|---|---|",
    ]
    quality = [
        "| scenario | J default plan | best J of restarts | gap (target <= 0.5) | J --paper "
        "| J --paper --search nearest | J SLSQP, same start | --paper/SLSQP - 1 (target within 5%) "
        "| nearest/SLSQP - 1 | J SLSQP from nearest's end | J nearest from SLSQP's end |",
        "|" + "---|" * 11,
    ]
    results = {}
    for name in ("paper-30km", "paper-400km"):
        s = load_scenario(ROOT / "missions" / f"{name}.toml")
        reps = 5 if quick else 21
        (t_def, t_nps), (r, r_nps) = timed_options(s, 2 * reps, PlanOptions(), PlanOptions(paper_start=False))
        t_pap, rp = timed(lambda: plan(s, paper=True), reps)
        t_near, rn = timed(lambda: plan(s, paper=True, search="nearest"), reps)
        t_sq, rs = timed(lambda: plan(s, method="simultaneous", paper=True), max(3, reps // 4))
        for label, t, res in (
            ("default", t_def, r),
            ("--no-paper-start", t_nps, r_nps),
            ("--paper", t_pap, rp),
            ("--paper --search nearest", t_near, rn),
            ("--paper --method simultaneous", t_sq, rs),
        ):
            out.append(
                f"| {name} | {label} | {len(res.initial.waypoints_km) - 2} -> {len(res.optimized.waypoints_km) - 2} "
                f"| {res.initial.survivability:.4f} | {res.optimized.survivability:.4f} | {res.optimized.cost:.3f} "
                f"| {t * 1e3:.1f} |"
            )
        best = restarts_reference(s, 10 if quick else 50)
        gap = r.optimized.cost - best
        rel = rp.optimized.cost / rs.optimized.cost - 1.0
        rel_near = rn.optimized.cost / rs.optimized.cost - 1.0
        # each local method restarted from the other's end: a J that stays put shows two true
        # local minima (different basins), not a method stopping early
        f = ThreatField.from_scenario(s)
        lo, hi = s.area.lower_km, s.area.upper_km
        j_sv = simultaneous(rn.optimized.waypoints_km, f, lo, hi, jac=True).cost
        j_vs = vvco(rs.optimized.waypoints_km, f, lo, hi, search="nearest").cost
        quality.append(
            f"| {name} | {r.optimized.cost:.4f} | {best:.4f} | {gap:+.4f} | {rp.optimized.cost:.4f} | "
            f"{rn.optimized.cost:.4f} | {rs.optimized.cost:.4f} | {rel * 100:+.2f}% | {rel_near * 100:+.2f}% "
            f"| {j_sv:.4f} | {j_vs:.4f} |"
        )
        results[name] = (t_def, gap, rel, rel_near, t_sq / t_pap, t_nps, one_core_s(name, reps))
    return "\n".join(out), "\n".join(quality), results


_ONE_CORE = """
import os, statistics, sys, time
os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
from mavplan.planning.pipeline import plan, warm_up
from mavplan.planning.scenario import load_scenario
warm_up(helper=True)  # (no helper on one core: the paper start is made in turn)
s = load_scenario(sys.argv[1])
times = []
for _ in range(int(sys.argv[2])):
    t = time.perf_counter()
    plan(s)
    times.append(time.perf_counter() - t)
print(statistics.median(times))
"""


def one_core_s(name, reps):
    """Median seconds of the default plan of ``missions/NAME.toml`` in a process bound to one
    core (no helper: the paper start made in turn)."""
    path = str(ROOT / "missions" / f"{name}.toml")
    out = subprocess.run([sys.executable, "-c", _ONE_CORE, path, str(reps)], capture_output=True, text=True,
                         timeout=600, check=True, cwd=ROOT)  # fmt: skip
    return float(out.stdout.split()[-1])


def paper_vs_slsqp(quick, n_pairs=None, seed=4):
    """(d): --paper (both searches) against SLSQP from the same length-weighted start, over
    random start/goal pairs at least 150 km apart in the paper-400km field."""
    s = load_scenario(ROOT / "missions" / "paper-400km.toml")
    f = ThreatField.from_scenario(s)
    lo, hi = np.asarray(s.area.lower_km), np.asarray(s.area.upper_km)
    rng = np.random.default_rng(seed)
    n_pairs = n_pairs or (8 if quick else 40)
    rel = {"global": [], "nearest": []}
    times = {"global": [], "nearest": [], "slsqp": []}
    while len(times["slsqp"]) < n_pairs:
        a, b = rng.uniform(lo + 10, hi - 10), rng.uniform(lo + 10, hi - 10)
        if np.hypot(*(a - b)) < 150.0:
            continue
        P = initial_route(f, lo, hi, a, b)
        t, sq = timed(lambda: simultaneous(P, f, lo, hi, jac=True), 1)
        times["slsqp"].append(t)
        for search in rel:
            t, v = timed(lambda: vvco(P, f, lo, hi, search=search), 3)
            times[search].append(t)
            rel[search].append(v.cost / sq.cost - 1.0)
    out = [
        f"{n_pairs} start/goal pairs (seed {seed}), VVCO/SLSQP - 1 in J (negative: VVCO better):",
        "",
        "| VVCO search | median | best | worst | pairs beyond +5% | pairs better than SLSQP by > 5% "
        "| median ms | SLSQP median ms |",
        "|" + "---|" * 8,
    ]
    for search, r in rel.items():
        r = np.asarray(r)
        out.append(
            f"| {search} | {np.median(r) * 100:+.1f}% | {r.min() * 100:+.1f}% | {r.max() * 100:+.1f}% "
            f"| {(r > 0.05).sum()} | {(r < -0.05).sum()} | {statistics.median(times[search]) * 1e3:.1f} "
            f"| {statistics.median(times['slsqp']) * 1e3:.0f} |"
        )
    return "\n".join(out), {k: float(np.max(v)) for k, v in rel.items()}


def large(quick):
    out = [
        "| threats | area (km) | waypoints initial -> final | S initial | S final | roadmap ms | optimise ms "
        "| whole plan ms (median) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    res = {}
    for m in (1000, 10000):
        size = 400.0 * np.sqrt(m / 100.0)
        xy, sigma, pk = random_field(m, size, seed=m)
        # the planning core alone: a scenario file refuses areas beyond the tangent plane's 1000 km
        f = ThreatField.from_arrays(xy, sigma, pk)
        lo, hi, start, goal = (0.0, 0.0), (size, size), (0.05 * size, 0.05 * size), (0.95 * size, 0.95 * size)
        reps = 3 if quick else 5

        def go():
            return plan_route(f, lo, hi, start, goal)

        go()
        times = []
        for _ in range(reps):
            t = time.perf_counter()
            r = go()
            times.append((time.perf_counter() - t, r.timing_s))
        med = statistics.median(t for t, _ in times)
        ts = statistics.median(x["roadmap"] for _, x in times), statistics.median(x["optimize"] for _, x in times)
        out.append(
            f"| {m} | {size:.0f} x {size:.0f} | {len(r.initial.waypoints_km) - 2} -> "
            f"{len(r.optimized.waypoints_km) - 2} | {r.initial.survivability:.3g} | {r.optimized.survivability:.3g} "
            f"| {ts[0] * 1e3:.0f} | {ts[1] * 1e3:.0f} | {med * 1e3:.0f} |"
        )
        res[m] = med
    return "\n".join(out), res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="mavplan planner benchmarks")
    ap.add_argument("--quick", action="store_true", help="fewer repeats and restarts")
    ap.add_argument("--out", type=Path, help="also write the tables to this markdown file")
    args = ap.parse_args(argv)
    # warm-up: load the compiled kernels, start the helper process (the paper start's second core)
    helper = warm_up(helper=True)
    plan(load_scenario(ROOT / "missions" / "paper-30km.toml"))
    t14, rows14 = fig14(args.quick)
    tsc, tq, sres = scenarios(args.quick)
    tl, lres = large(args.quick)
    tpv, worst_pv = paper_vs_slsqp(args.quick)
    n24 = min(rows14, key=lambda r: abs(r[0] - 24))
    head = (
        f"Machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}; "
        f"`python tools/bench.py{' --quick' if args.quick else ''}`; the paper start "
        f"{'in the helper process (a second core)' if helper else 'made in turn (no helper process)'}."
    )
    p4 = sres["paper-400km"]
    summary = [
        "| target | measured | met |",
        "|---|---|---|",
        f"| 400 km / 100 threats: whole default plan <= 20 ms (median) | {p4[0] * 1e3:.1f} ms ({p4[0] / p4[5]:.2f}x "
        f"the plan without --paper's, `--no-paper-start`, {p4[5] * 1e3:.1f} ms, interleaved in the same run) "
        f"| {'yes' if p4[0] <= 0.020 else 'no'} |",
        f"| (the same plan in a process bound to one core, --paper's plan made in turn; no target) "
        f"| {p4[6] * 1e3:.1f} ms | - |",
        f"| VVCO (nearest, the paper's Fig. 14) >= 20x faster than SLSQP (analytic gradient), {n24[0]} waypoints "
        f"| {n24[4] / n24[2]:.0f}x | {'yes' if n24[4] / n24[2] >= 20 else 'no'} |",
        f"| VVCO (nearest) >= 200x faster than SLSQP (finite differences), {n24[0]} waypoints | {n24[6] / n24[2]:.0f}x "
        f"| {'yes' if n24[6] / n24[2] >= 200 else 'no'} |",
        f"| (VVCO with the global scan against SLSQP (analytic), {n24[0]} waypoints; no target) "
        f"| {n24[4] / n24[8]:.1f}x | - |",
    ]
    for name, (_, gap, rel, rel_near, *_) in sres.items():
        summary.append(
            f"| {name}: default J within 0.5 of best restart | {gap:+.3f} | {'yes' if gap <= 0.5 else 'no'} |"
        )
        summary.append(
            f"| {name}: --paper J within 5% of SLSQP from the same start | {rel * 100:+.2f}% "
            f"| {'yes' if rel <= 0.05 else 'no'} |"
        )
        summary.append(
            f"| ({name}: --paper --search nearest, the paper's rule exactly, against SLSQP) "
            f"| {rel_near * 100:+.2f}% | {'yes' if rel_near <= 0.05 else 'no'} |"
        )
    summary.append(
        f"| (d) random pairs: worst --paper/SLSQP - 1 (global; nearest) "
        f"| {worst_pv['global'] * 100:+.1f}%; {worst_pv['nearest'] * 100:+.1f}% "
        f"| {'yes' if worst_pv['global'] <= 0.05 else 'no'}; {'yes' if worst_pv['nearest'] <= 0.05 else 'no'} |"
    )
    summary.append(
        f"| 10,000 threats: whole plan <= 1 s | {lres[10000] * 1e3:.0f} ms | {'yes' if lres[10000] <= 1.0 else 'no'} |"
    )
    text = (
        "\n\n".join(
            [
                head,
                "### Targets",
                "\n".join(summary),
                "### (a) Fig. 14: optimisation time against the number of waypoints (paper-400km field)",
                "Start and goal drawn at random in the field until each bin of 5, 10, ... 40 waypoints has a "
                "case: length-weighted Dijkstra routes in this 100-threat field have at most about 26 "
                "waypoints (1,500 random pairs: median 9, 99th percentile 22). The rows marked densified "
                "extend the curve: the longest route found, with midpoints inserted in its longest "
                "segments up to 30, 35 and 40 waypoints.",
                t14,
                "### (b) The paper scenarios",
                tsc,
                tq,
                "### (c) Large threat fields",
                tl,
                "### (d) --paper against SLSQP over random start/goal pairs (paper-400km field)",
                tpv,
            ]
        )
        + "\n"
    )
    print(text)
    if args.out:
        replace_section(args.out, "bench", text)  # the other tools' sections are theirs: kept
    return 0


if __name__ == "__main__":
    sys.exit(main())
