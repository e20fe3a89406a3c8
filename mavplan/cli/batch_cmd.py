"""``mavplan batch JOBS -o RESULTS.parquet``: many plans on Dask, each judged over sampled
threat fields, one result row per job (:mod:`mavplan.batch`)."""

from __future__ import annotations

import math
from pathlib import Path

from ..errors import InputError
from .outputs import check_output, check_plot

RESULT_SUFFIXES = (".parquet", ".csv")


def register(sub) -> None:
    p = sub.add_parser(
        "batch",
        help="plan many jobs on Dask (a folder of scenarios, or a table of start/goal pairs)",
        description="Plan every job of JOBS on Dask (a LocalCluster on this machine by default, or "
        "--scheduler tcp://HOST:8786), judge each over sampled threat fields, and stream one row "
        "per job into RESULTS (.parquet and/or .csv).",
    )
    p.add_argument(
        "jobs", metavar="JOBS", help="a folder of scenario files, or a .csv/.parquet table of start/goal pairs"
    )
    p.add_argument(
        "-o", "--output", action="append", required=True, metavar="RESULTS",
        help="results file, .parquet or .csv (repeatable: both); parts stream to RESULTS.parts/ first",
    )  # fmt: skip
    p.add_argument("--scenario", metavar="SCENARIO", help="the base scenario of a table of jobs (area, threats, route)")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="an existing Dask cluster's scheduler")
    p.add_argument("--workers", type=int, metavar="N", help="LocalCluster worker processes (default: one per core)")
    p.add_argument(
        "--chunk-size",
        type=int,
        metavar="N",
        help="jobs per Dask task (default: about 4 tasks per worker, at most 200)",
    )
    p.add_argument(
        "--samples", type=int, metavar="N", help="sampled threat fields per job (default: the scenario's [uncertainty])"
    )
    p.add_argument("--seed", type=int, metavar="S", help="the samples' seed (default: the scenario's, else 0)")
    p.add_argument("--robust", action="store_true", help="plan each job in the expected kill-probability field")
    p.add_argument(
        "--length-weight", type=float, default=0.0, metavar="PER_KM", help="as in `mavplan plan` (default 0)"
    )
    p.add_argument("--missions", metavar="DIR", help="write each ok job's mission as DIR/<job>.waypoints")
    p.add_argument(
        "--resume", action="store_true", help="keep the rows an earlier run of the same JOBS and RESULTS left"
    )
    p.add_argument("--plot", metavar="FILE.png", help="a figure: S over the jobs, and the routes on the field")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.set_defaults(func=run)


def check_args(args) -> list[Path]:
    """Every option and output, before any work (exit 2 naming the option)."""
    from ..batch.jobs import kind_of

    outs = [check_output(o, "--output", RESULT_SUFFIXES) for o in args.output]
    if len({o.resolve() for o in outs}) != len(outs):
        raise InputError("--output", args.output, "names the same file twice")
    for key, v, lo in (
        ("--workers", args.workers, 1),
        ("--chunk-size", args.chunk_size, 1),
        ("--samples", args.samples, 1),
    ):
        if v is not None and not lo <= v <= 1_000_000:
            raise InputError(key, v, f"must be from {lo} to 1000000")
    if args.seed is not None and args.seed < 0:
        raise InputError("--seed", args.seed, "must be >= 0")
    if not (math.isfinite(args.length_weight) and args.length_weight >= 0):
        raise InputError("--length-weight", args.length_weight, "must be a finite number >= 0")
    if args.scheduler and args.workers:
        raise InputError(
            "--workers", args.workers, "sets a LocalCluster's size; an existing cluster (--scheduler) has its own"
        )
    if args.scheduler:
        from ..batch.cluster import check_scheduler

        check_scheduler(args.scheduler)
    if args.plot:
        check_plot(args.plot)
        if not any(o.suffix.lower() == ".parquet" for o in outs):
            raise InputError("--plot", args.plot, "is drawn from the .parquet results: give a .parquet --output too")
    if args.missions and not Path(args.missions).is_dir():
        raise InputError("--missions", args.missions, "must be an existing folder")
    kind = kind_of(args.jobs)
    if kind == "table" and not args.scenario:
        raise InputError("--scenario", None, "a table of jobs needs the base scenario they are planned in")
    if kind == "folder" and args.scenario:
        raise InputError("--scenario", args.scenario, "a folder of scenarios has a scenario per job")
    if not args.resume:
        from ..batch.results import parts_dir

        if parts_dir(outs[0]).exists():
            raise InputError(
                "--output", str(outs[0]), f"{parts_dir(outs[0])} holds an unfinished run: give --resume, or remove it"
            )
    return outs


def run(args) -> int:
    from ..batch import cluster, results
    from ..batch.jobs import count_jobs, iter_jobs
    from ..batch.summary import plot_batch, summary_table
    from ..batch.work import BatchConfig

    outs = check_args(args)
    base = base_scenario = None
    if args.scenario:
        from ..planning.scenario import load_scenario

        base_scenario = load_scenario(args.scenario)
        base = base_scenario.to_dict()
    n_jobs = count_jobs(args.jobs)  # also checks a table's columns
    if args.resume:
        results.adopt_output(outs[0])
    done = results.done_rows(outs[0]) if args.resume else {}
    todo = (j for j in iter_jobs(args.jobs) if j.index not in done)
    config = BatchConfig(args.samples, args.seed, args.robust, args.length_weight, args.missions)
    client, local = cluster.open_client(args.scheduler, args.workers)
    try:
        stats = cluster.run_batch(
            todo, n_jobs - len(done), base, config, outs[0], client,
            chunk_size=args.chunk_size, progress=not args.no_progress,
        )  # fmt: skip
    finally:
        client.close()
        if local is not None:
            local.close()
    rows = results.merge(outs)
    print(summary_table(stats, n_jobs, len(done)))
    for o in outs:
        print(f"wrote {o} ({rows} rows)")
    if args.plot:
        parquet = next(o for o in outs if o.suffix.lower() == ".parquet")
        print(f"wrote {plot_batch(args.plot, [parquet], base_scenario)}")
    return 0 if rows == n_jobs else 1
