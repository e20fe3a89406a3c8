"""Before and after in one process: the default plan of this tree's ``mavplan`` against another
commit's, interleaved field by field, so that both share the machine's load.

    git archive REV mavplan | tar -x -C DIR          # another commit's package, into DIR
    python tools/bench_ab.py --baseline DIR          # paper-400km and fields 2000-2029
    python tools/bench_ab.py --baseline DIR --label REV --seeds 2000-2059 --reps 7 --out docs/benchmarks.md

The baseline package is copied to a temporary folder as ``mavplan_base`` (its imports are
relative, so it loads beside this tree's) and each of paper-400km and the paper-like random
fields of tools/bench_fields.py (100 threats in 400 x 400 km, sigma U[5, 20] km, pk_max 1) is
planned ``--reps`` times by each, in alternating order. Times are medians (ms) of
time.perf_counter around ``plan()``; the ratio is this tree's over the baseline's, per field
(the fields' median) and for paper-400km. ``same`` counts the fields where both plans are
identical to the bit (the waypoints compared with numpy.array_equal).
"""

from __future__ import annotations

import argparse
import importlib
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tools"))

from bench_fields import paper_like, parse_seeds  # noqa: E402
from doc_section import replace_section  # noqa: E402

import mavplan.planning.pipeline as this  # noqa: E402
from mavplan.planning.scenario import load_scenario  # noqa: E402

SECTION = "bench_ab"


def load_baseline(folder: Path, scratch: Path):
    """The pipeline module of the ``mavplan`` package in ``folder``, loaded as ``mavplan_base``."""
    src = folder / "mavplan"
    if not (src / "planning" / "pipeline.py").is_file():
        raise SystemExit(f"--baseline: {folder} holds no mavplan package (mavplan/planning/pipeline.py)")
    shutil.copytree(src, scratch / "mavplan_base")
    sys.path.insert(0, str(scratch))
    return importlib.import_module("mavplan_base.planning.pipeline")


def run(base, scenarios, reps):
    """Per scenario: (median s baseline, median s this tree, plans identical)."""
    rows = []
    for s in scenarios:
        times = {"base": [], "this": []}
        paths = {}
        for rep in range(reps):
            order = (("base", base), ("this", this)) if rep % 2 == 0 else (("this", this), ("base", base))
            for name, mod in order:
                t = time.perf_counter()
                r = mod.plan(s)
                times[name].append(time.perf_counter() - t)
                paths[name] = np.asarray(r.optimized.waypoints_km)
        same = paths["base"].shape == paths["this"].shape and np.array_equal(paths["base"], paths["this"])
        rows.append((statistics.median(times["base"]), statistics.median(times["this"]), bool(same)))
    return rows


def report(rows, seeds_text, reps, baseline, cmd) -> str:
    p400, fields = rows[0], rows[1:]
    ratios = [b / a for a, b, _ in fields]
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    return "\n".join(
        [
            "### Before and after in one process (tools/bench_ab.py)",
            "",
            f"`{cmd}`, DIR holding the `mavplan` of {baseline} (`git archive {baseline} mavplan | tar -x -C DIR`); "
            f"{reps} runs of each plan, alternating; "
            f"load average {load}.",
            "",
            "| case | baseline ms | this tree ms | ratio | plans identical |",
            "|---|---|---|---|---|",
            f"| paper-400km | {p400[0] * 1e3:.1f} | {p400[1] * 1e3:.1f} | {p400[1] / p400[0]:.3f} "
            f"| {'yes' if p400[2] else 'no'} |",
            f"| fields {seeds_text} (median of the fields' medians) "
            f"| {statistics.median(a for a, _, _ in fields) * 1e3:.1f} "
            f"| {statistics.median(b for _, b, _ in fields) * 1e3:.1f} | {statistics.median(ratios):.3f} "
            f"(per field: {min(ratios):.3f} to {max(ratios):.3f}) | {sum(s for _, _, s in fields)} of {len(fields)} |",
        ]
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="mavplan: the default plan of this tree against another commit's")
    ap.add_argument("--baseline", required=True, type=Path, help="a folder holding another commit's mavplan package")
    ap.add_argument("--label", help="what the baseline is, for the table (a commit; default: the folder's name)")
    ap.add_argument("--seeds", default="2000-2029", help="paper-like fields (default 2000-2029)")
    ap.add_argument("--reps", type=int, default=5, help="runs of each plan on each field (default 5)")
    ap.add_argument("--out", type=Path, help="also write the table into this markdown file")
    args = ap.parse_args(argv)
    if args.reps < 1:
        ap.error(f"--reps must be at least 1, got {args.reps}")
    if args.out is not None and not args.out.parent.is_dir():
        ap.error(f"--out: no folder {args.out.parent}")
    with tempfile.TemporaryDirectory(prefix="mavplan-ab-") as scratch:
        base = load_baseline(args.baseline, Path(scratch))
        base.warm_up()
        this.warm_up(helper=True)  # (as a planner that plans again: --paper's plan on a second core)
        scenarios = [load_scenario(ROOT / "missions" / "paper-400km.toml")]
        scenarios += [paper_like(seed) for seed in parse_seeds(args.seeds)]
        rows = run(base, scenarios, args.reps)
    label = args.label or args.baseline.name
    # (DIR, not the folder: a scratch path means nothing in the docs)
    cmd = f"python tools/bench_ab.py --baseline DIR --label {label} --seeds {args.seeds} --reps {args.reps}"
    text = report(rows, args.seeds, args.reps, label, cmd)
    print(text)
    if args.out is not None:
        replace_section(args.out, SECTION, text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
