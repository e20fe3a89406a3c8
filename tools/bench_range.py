"""Range limits and the survivability-length front (issue 12's targets), on the planning core.

    python tools/bench_range.py                       # about 4 minutes on 2 cores
    python tools/bench_range.py --fields 20 --runs 3  # a smoke run
    python tools/bench_range.py --out docs/benchmarks.md   # writes its section of the file

(a) Time on missions/paper-400km.toml, medians of ``--runs`` in-process runs after a warm-up,
    ratios to the default plan measured in the same run: the default plan, the plan within
    ``max_length_km`` = 1.1x and 1.3x the straight line, ``--pareto 8``.
(b) ``--fields`` random 400 km / 100-threat fields of the paper-like generator
    (tools/make_scenarios.py ``random_field``, seeds from 7000: not used in tests), start
    (20, 20), goal (380, 380), limits 1.1x and 1.3x the straight line: the plan within the limit
    is never over it, and its J = -ln S against the best route within the limit found by a sweep
    of 40 weights (full plans at w = 0 and 39 weights from 1e-4 to 1 per km, log-spaced).
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tools"))

from doc_section import replace_section  # noqa: E402
from make_scenarios import random_field, scenario_dict  # noqa: E402

from mavplan.planning.options import PlanOptions  # noqa: E402
from mavplan.planning.pipeline import RoutePlanner, plan, warm_up  # noqa: E402
from mavplan.planning.range_limit import pareto_front  # noqa: E402
from mavplan.planning.scenario import load_scenario, scenario_from_dict  # noqa: E402
from mavplan.planning.survivability import ThreatField  # noqa: E402

START, GOAL = (20.0, 20.0), (380.0, 380.0)
DIRECT_KM = math.dist(START, GOAL)
SWEEP = np.concatenate([[0.0], np.geomspace(1e-4, 1.0, 39)])


def median_s(fn, runs: int) -> float:
    times = []
    for _ in range(runs):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def planner_of(s, **kw) -> RoutePlanner:
    f = ThreatField.from_scenario(s)
    return RoutePlanner(
        f, s.area.lower_km, s.area.upper_km, s.route.start_km, s.route.goal_km, options=PlanOptions(**kw)
    )


def timing(runs: int) -> str:
    s = load_scenario(ROOT / "missions" / "paper-400km.toml")
    direct = math.dist(s.route.start_km, s.route.goal_km)
    rows = [("default plan", lambda: plan(s))]
    for k in (1.1, 1.3):
        rows.append(
            (f"within {k}x the straight line ({k * direct:.0f} km)", lambda k=k: plan(s, max_length_km=k * direct))
        )
    rows.append(("--pareto 8", lambda: pareto_front(planner_of(s), 8)))
    out = [
        "| paper-400km | median ms | x default | S | length km |",
        "|---|---|---|---|---|",
    ]
    base = None
    for name, fn in rows:
        t = median_s(fn, runs)
        base = base or t
        r = fn()
        if isinstance(r, list):
            S, L = (
                f"{r[0].optimized.survivability:.4f} .. {r[-1].optimized.survivability:.4f}",
                (f"{r[0].optimized.length_km:.0f} .. {r[-1].optimized.length_km:.0f} ({len(r)} routes)"),
            )
        else:
            S, L = f"{r.optimized.survivability:.4f}", f"{r.optimized.length_km:.1f}"
        out.append(f"| {name} | {t * 1e3:.1f} | {t / base:.2f} | {S} | {L} |")
    return "\n".join(out)


def field(seed: int):
    xy, sigma, pk = random_field(100, 400.0, seed)
    return scenario_from_dict(scenario_dict(f"random-{seed}", 400.0, START, GOAL, xy, sigma, pk, 1000.0, 100.0))


def sweep_best_j(s, limit: float) -> float:
    """-ln S of the most survivable full plan within ``limit`` over the 40 weights."""
    p = planner_of(s)
    best = np.inf
    for w in SWEEP:
        r = p.plan(float(w))
        if r.optimized.length_km <= limit:
            best = min(best, -math.log(max(r.optimized.survivability, 1e-300)))
    return best


def fields_table(n: int) -> tuple[str, dict]:
    out = [
        "| limit | fields | over the limit | J within 0.1 of the sweep | better than the sweep "
        "| gap median | gap worst | limit binding | plan median ms |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    facts = {}
    for k in (1.1, 1.3):
        limit = k * DIRECT_KM
        gaps, over, binding, times = [], 0, 0, []
        for seed in range(7000, 7000 + n):
            s = field(seed)
            t = time.perf_counter()
            r = plan(s, max_length_km=limit)
            times.append(time.perf_counter() - t)
            over += r.optimized.length_km > limit + 1e-9
            binding += r.length_weight > 0
            gaps.append(-math.log(max(r.optimized.survivability, 1e-300)) - sweep_best_j(s, limit))
        g = np.asarray(gaps)
        facts[k] = (over, int((g <= 0.1).sum()), float(g.max()))
        out.append(
            f"| {k}x ({limit:.0f} km) | {n} | {over} | {(g <= 0.1).sum()} | {(g < -1e-6).sum()} "
            f"| {np.median(g):+.3f} | {g.max():+.3f} | {binding} | {statistics.median(times) * 1e3:.0f} |"
        )
    return "\n".join(out), facts


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=7, help="runs per timing (median), default 7")
    ap.add_argument("--fields", type=int, default=200, help="random fields (seeds 7000 on), default 200")
    ap.add_argument("--out", type=Path, help="write the tables into this markdown file's bench_range section")
    args = ap.parse_args(argv)
    warm_up(helper=True)  # (the Pareto front's first plan makes --paper's on a second core)
    plan(load_scenario(ROOT / "missions" / "paper-400km.toml"))
    load = os.getloadavg()[0]
    t_tab = timing(args.runs)
    f_tab, _ = fields_table(args.fields)
    text = "\n\n".join(
        [
            "### (f) Range limits and the survivability-length front",
            f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, load {load:.1f} at the "
            f"start; Python {platform.python_version()}. "
            f"`python tools/bench_range.py --runs {args.runs} --fields {args.fields}`. Times: medians of "
            f"{args.runs} runs in one process; ratios to the default plan of the same run.",
            t_tab,
            "Random 400 km / 100-threat fields (paper-like generator, seeds 7000 on), start (20, 20), goal "
            "(380, 380): the plan within the limit against the best route within it of a sweep of 40 "
            "weights (gap = J of the plan - J of the sweep's best; negative: the plan is better). "
            "'limit binding': the unconstrained plan was over the limit.",
            f_tab,
        ]
    )
    print(text)
    if args.out:
        replace_section(args.out, "bench_range", text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
