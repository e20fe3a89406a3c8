"""Scale benchmark of the planning core (issue 12, "Scale"): the whole default plan on large
threat fields, stage by stage, with the peak memory of each size.

    python tools/bench_scale.py                          # the issue's three cases, 3 runs each
    python tools/bench_scale.py --sizes 1000 3000 10000 30000 100000 --runs 5
    python tools/bench_scale.py --case dense --sizes 20000
    python tools/bench_scale.py --profile 20000 --case dense   # cProfile and tracemalloc, one size
    git archive main mavplan | tar -x -C /tmp/base             # then, before/after in one run:
    python tools/bench_scale.py --baseline /tmp/base

Fields come from the paper-like generator (``tools/make_scenarios.py``'s ``random_field``,
seeded with the size). ``--case paper``: the paper's density (100 threats per 400 x 400 km,
so the square's side grows as sqrt(N)), sigma 5-20 km; ``--case dense``: a 400 x 400 km
square, sigma 0.5-3 km. Start and goal at 5% and 95% of the diagonal; pk_max 0.2-0.6.

Each size runs in a fresh subprocess, so its peak RSS (the child's ``ru_maxrss``) is its own;
in it the kernels are warmed up, the field is built, and ``plan_route`` runs ``--runs`` times
(median of each stage reported). Stages are timed by wrapping the pipeline's own calls:
field (``ThreatField``, its k-d tree), voronoi (``build_roadmap``), exposure (``edge_costs``, the
exposure of every roadmap edge), dijkstra (``shortest_route``), segments (the segment graph's
routes, on roadmaps of up to its MAX_NODES nodes), vvco (step 2 and the polish),
prune, and other (the rest: the final evaluation of both routes). The planning core alone: no
scenario files, no geodesy. The growth exponent is the least-squares slope of log(total time)
against log(N) over the sizes run. ``--baseline DIR``: each size is also run (just before) with
the ``mavplan`` package imported from DIR (an export of another commit), so that a before/after
comparison shares one run and one machine load.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tools"))

from doc_section import replace_section  # noqa: E402

STAGES = ("field", "voronoi", "exposure", "dijkstra", "segments", "vvco", "prune", "other")
CASES = {
    # name: (side of the square (km) for n threats, sigma range (km))
    "paper": (lambda n: 400.0 * math.sqrt(n / 100.0), (5.0, 20.0)),
    "dense": (lambda n: 400.0, (0.5, 3.0)),
}
#: The issue's targets: (case, threats) -> (seconds, MB of peak RSS or None).
TARGETS = {("paper", 10000): (1.0, None), ("dense", 20000): (2.0, 500.0), ("paper", 100000): (15.0, 2000.0)}


def make_field(case: str, n: int):
    from make_scenarios import random_field

    side_of, sigma = CASES[case]
    size = side_of(n)
    xy, sig, pk = random_field(n, size, seed=n, sigma_km=sigma)
    return size, xy, sig, pk


def run_one(case: str, n: int, runs: int) -> dict:
    """In this process: plan ``runs`` times on the field of ``n`` threats; stage medians (s)."""
    from mavplan.planning import pipeline
    from mavplan.planning.survivability import ThreatField

    acc = dict.fromkeys(STAGES, 0.0)

    def timed(stage, fn):
        def wrapper(*a, **kw):
            t = time.perf_counter()
            try:
                return fn(*a, **kw)
            finally:
                acc[stage] += time.perf_counter() - t

        return wrapper

    for stage, name in (
        ("voronoi", "build_roadmap"),
        ("exposure", "edge_costs"),
        ("dijkstra", "shortest_route"),
        ("vvco", "vvco"),
        ("prune", "prune"),
    ):
        setattr(pipeline, name, timed(stage, getattr(pipeline, name)))
    try:  # the default's escapes (drop-and-rescan, basin hops) call VVCO and pruning from here
        from mavplan.planning import basin
    except ImportError:  # (a baseline from before it)
        basin = None
    for stage, name in (("vvco", "vvco"), ("prune", "prune")):
        if basin is not None and hasattr(basin, name):
            setattr(basin, name, timed(stage, getattr(basin, name)))
    if hasattr(pipeline.RoutePlanner, "segment_routes"):  # (a baseline from before it has none)
        pipeline.RoutePlanner.segment_routes = timed("segments", pipeline.RoutePlanner.segment_routes)
    pipeline.warm_up()
    size, xy, sig, pk = make_field(case, n)
    lo, hi = (0.0, 0.0), (size, size)
    start, goal = (0.05 * size, 0.05 * size), (0.95 * size, 0.95 * size)
    rows = []
    result = None
    for _ in range(runs):
        for k in acc:
            acc[k] = 0.0
        t0 = time.perf_counter()
        field = ThreatField.from_arrays(xy, sig, pk)
        acc["field"] = time.perf_counter() - t0
        result = pipeline.plan_route(field, lo, hi, start, goal)
        total = time.perf_counter() - t0
        acc["other"] = total - sum(acc[k] for k in STAGES if k != "other")
        rows.append(dict(acc, total=total))
        del field
    out = {k: statistics.median(r[k] for r in rows) for k in (*STAGES, "total")}
    out.update(
        threats=n,
        case=case,
        size_km=size,
        runs=runs,
        waypoints=[len(result.initial.waypoints_km) - 2, len(result.optimized.waypoints_km) - 2],
        S=[result.initial.survivability, result.optimized.survivability],
        edges=int(len(result.roadmap.edges)),
        mavplan=str(Path(pipeline.__file__).parents[2]),
        peak_rss_mb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
    )
    return out


def run_child(case: str, n: int, runs: int, tree: Path | None = None) -> dict:
    """One size in a fresh interpreter (``mavplan`` from ``tree`` if given): its results."""
    cmd = [sys.executable, __file__, "--child", case, str(n), str(runs)]
    env = dict(os.environ)
    if tree is not None:
        env["PYTHONPATH"] = os.pathsep.join([str(tree), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False, env=env)
    if proc.returncode != 0:
        raise SystemExit(f"size {n} failed:\n{proc.stderr}")
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    out["tree"] = "baseline" if tree is not None else "this tree"
    return out


def exponent(sizes, totals) -> float:
    if len(sizes) < 2:
        return float("nan")
    return float(np.polyfit(np.log(sizes), np.log(totals), 1)[0])


def table(results) -> str:
    head = "| threats | area (km) | edges | waypoints | S initial | S final | " + " | ".join(STAGES)
    lines = [head + " | total s | peak RSS MB | target | met |", "|" + "---|" * (len(STAGES) + 10)]
    for r in results:
        tgt = TARGETS.get((r["case"], r["threats"]))
        met = "-"
        tgt_s = "-"
        if tgt:
            secs, mb = tgt
            tgt_s = f"<= {secs:g} s" + (f", <= {mb:g} MB" if mb else "")
            met = "yes" if r["total"] <= secs and (mb is None or r["peak_rss_mb"] <= mb) else "no"
        lines.append(
            f"| {r['threats']} | {r['size_km']:.0f} x {r['size_km']:.0f} | {r['edges']} "
            f"| {r['waypoints'][0]} -> {r['waypoints'][1]} | {r['S'][0]:.4g} | {r['S'][1]:.4g} | "
            + " | ".join(f"{r[k]:.3f}" for k in STAGES)
            + f" | {r['total']:.3f} | {r['peak_rss_mb']:.0f} | {tgt_s} | {met} |"
        )
    return "\n".join(lines)


def profile(case: str, n: int, top: int) -> None:
    """cProfile of one plan (after a warm-up) and tracemalloc's largest allocation sites."""
    import cProfile
    import pstats
    import tracemalloc

    from mavplan.planning import pipeline
    from mavplan.planning.survivability import ThreatField

    pipeline.warm_up()
    size, xy, sig, pk = make_field(case, n)
    args = ((0.0, 0.0), (size, size), (0.05 * size, 0.05 * size), (0.95 * size, 0.95 * size))
    pr = cProfile.Profile()
    pr.enable()
    pipeline.plan_route(ThreatField.from_arrays(xy, sig, pk), *args)
    pr.disable()
    pstats.Stats(pr).sort_stats("cumulative").print_stats(top)
    tracemalloc.start(25)
    pipeline.plan_route(ThreatField.from_arrays(xy, sig, pk), *args)
    snap = tracemalloc.take_snapshot()
    cur, peak = tracemalloc.get_traced_memory()
    print(f"tracemalloc: current {cur / 1e6:.0f} MB, peak {peak / 1e6:.0f} MB (numpy buffers included)")
    for st in snap.statistics("lineno")[:top]:
        print(st)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="mavplan scale benchmark (planning core, one subprocess per size)")
    ap.add_argument("--case", choices=sorted(CASES), help="field family (default: the issue's three cases)")
    ap.add_argument("--sizes", type=int, nargs="+", help="numbers of threats (default per case)")
    ap.add_argument("--runs", type=int, default=3, help="plans per size; medians are reported (default 3)")
    ap.add_argument("--json", action="store_true", help="print the results as JSON too")
    ap.add_argument("--out", type=Path, help=f"write the tables as the section '{SECTION}' of this markdown file")
    ap.add_argument("--baseline", type=Path, metavar="DIR", help="also run each size with mavplan from DIR")
    ap.add_argument("--profile", type=int, metavar="N", help="profile one plan of N threats instead")
    ap.add_argument("--top", type=int, default=25, help="lines of profile output")
    ap.add_argument("--child", nargs=3, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        case, n, runs = args.child
        print(json.dumps(run_one(case, int(n), int(runs))))
        return 0
    if args.profile:
        profile(args.case or "dense", args.profile, args.top)
        return 0
    if args.case:
        plans = [(args.case, args.sizes or ([20000] if args.case == "dense" else [1000, 10000, 100000]))]
    else:
        plans = [("paper", args.sizes or [1000, 3000, 10000, 30000, 100000]), ("dense", [20000])]
    load0 = os.getloadavg()
    everything, sections = [], []
    for case, sizes in plans:
        base, results = [], []
        for n in sizes:
            if args.baseline:
                base.append(run_child(case, n, args.runs, args.baseline.resolve()))
            results.append(run_child(case, n, args.runs))
        everything += base + results
        lo, hi = CASES[case][1]
        area = "400 x 400 km" if case == "dense" else "the paper's density, 100 threats per 400 x 400 km"
        sections.append(f"#### Case `{case}`: {area}, sigma {lo:g}-{hi:g} km")
        for label, rows in (("Before (`--baseline`)", base), ("This tree" if base else "", results)):
            if not rows:
                continue
            if label:
                sections.append(f"{label}:")
            sections.append(table(rows))
            if len(sizes) > 1:
                sections.append(exponents(sizes, rows))
    load1 = os.getloadavg()
    command = "python tools/bench_scale.py" + (" " + " ".join(argv_shown(argv)) if argv_shown(argv) else "")
    text = "\n\n".join(
        [
            SECTION,
            f"Machine: {platform.machine()}, {os.cpu_count()} cores (shared), Python {platform.python_version()}; "
            f"load average {load0[0]:.2f} at the start, {load1[0]:.2f} at the end; `{command}` "
            f"(each size in a fresh process, the median of {args.runs} plan(s); times in s)."
            + (
                " Before: `--baseline DIR`, DIR holding the `mavplan` package of the commit compared"
                " against (`git archive COMMIT mavplan | tar -x -C DIR`)."
                if args.baseline
                else ""
            ),
            *sections,
        ]
    )
    print(text)
    if args.json:
        print(json.dumps(everything))
    if args.out:
        replace_section(args.out, "bench_scale", text)
    return 0


#: The heading of the section ``--out`` writes (it replaces that section, up to the next heading).
SECTION = "### Scale (tools/bench_scale.py)"


def argv_shown(argv):
    """The options as given, without ``--out`` and its file, the baseline's folder as DIR."""
    a = list(sys.argv[1:] if argv is None else argv)
    if "--out" in a:
        i = a.index("--out")
        del a[i : i + 2]
    if "--baseline" in a and a.index("--baseline") + 1 < len(a):
        a[a.index("--baseline") + 1] = "DIR"
    return a


def exponents(sizes, rows) -> str:
    """Growth exponents (least-squares log-log slopes) of the total and of each stage."""
    parts = [f"total **{exponent(sizes, [r['total'] for r in rows]):.2f}**"]
    top = [i for i, n in enumerate(sizes) if n >= sizes[-1] / 10.0]
    if 1 < len(top) < len(sizes):
        k = exponent([sizes[i] for i in top], [rows[i]["total"] for i in top])
        parts.append(f"total over {sizes[top[0]]}-{sizes[-1]} {k:.2f}")
    for st in STAGES[1:-1]:
        v = [r[st] for r in rows]
        if min(v) > 1e-3 * max(v) > 0:  # (a stage that does not run at some size has no slope)
            parts.append(f"{st} {exponent(sizes, v):.2f}")
    return f"Growth exponents over {sizes[0]}-{sizes[-1]} threats (time ~ N^k): " + ", ".join(parts) + "."


if __name__ == "__main__":
    raise SystemExit(main())
