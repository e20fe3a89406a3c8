"""Benchmarks of the MAVLink link against the simulated vehicle, over 127.0.0.1 only.

(a) a 500-item MISSION upload plus read-back over loopback: median of several runs (target < 1 s);
(b) 20% loss each direction through the seeded LossyRelay: 100 uploads of a 50-item mission,
    each with read-back; all must complete and verify; median and p95 time;
(c) 50% loss each direction: N uploads; counts verified vs failed cleanly, and after every
    failure checks that the vehicle holds one whole mission (its old one, or the new one when
    only the acknowledgement was lost); a mix of the two is reported as a failure;
(d) as (c) with an impatient client (resend wait 0.1-0.3 s, 3 retries: it gives up after
    1.2 s without progress), so that many uploads fail midway and the old mission must stay.

The client runs with its defaults (1.5 s longest resend wait, 5 retries, resend wait adapted
to the measured round trip from 0.03 s) except in (c), where the deadline of one operation is
20 s so a failure does not take the default 42 s. The vehicle runs with its defaults (5 s
upload timeout, 0.25 s re-request).

    .venv/bin/python tools/bench_link.py               # full run (about 15 minutes)
    .venv/bin/python tools/bench_link.py --quick       # a fast run (about 2 minutes)
    .venv/bin/python tools/bench_link.py --out FILE    # also write the markdown table to FILE

Exit code 0 when every target holds ((a) < 1 s, all of (b) verified, no mix in (c) or (d)), else 1.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from mavplan.atomic import write_atomic
from mavplan.mavlink.results import MissionTransferError
from mavplan.mission.items import MISSION
from mavplan.sim.relay import Impairment
from mavplan.sim.testkit import sample_mission, vehicle_link


def pct(values, q: float) -> float:
    """The q-quantile (0..1) of ``values``, nearest rank."""
    s = sorted(values)
    return s[max(0, min(len(s) - 1, int(round(q * len(s) + 0.5)) - 1))]


def bench_loopback(runs: int, n: int = 500) -> dict:
    times, up, ver = [], [], []
    with vehicle_link() as (v, link, c):
        for i in range(runs):
            m = sample_mission(n, offset=(i % 2) * 10_000)
            t = time.perf_counter()
            rep = c.upload(m, verify=True)
            times.append(time.perf_counter() - t)
            up.append(rep.elapsed_s)
            ver.append(rep.verify_s)
            assert rep.verified and v.mission(MISSION) == m
    return {
        "runs": runs,
        "n": n,
        "median_s": statistics.median(times),
        "max_s": max(times),
        "upload_median_s": statistics.median(up),
        "verify_median_s": statistics.median(ver),
    }


def _lossy(loss: float, seed: int) -> dict:
    return dict(up=Impairment(loss=loss), down=Impairment(loss=loss), seed=seed)


def bench_loss(loss: float, uploads: int, n: int, seed: int, client_kw=None, progress=None) -> dict:
    """``uploads`` uploads alternating between two ``n``-item missions through a relay with
    ``loss`` each way; every outcome classified."""
    missions = [sample_mission(n, offset=k * 10_000) for k in range(2)]
    times, verified_times = [], []
    counts = {"verified": 0, "failed, old kept": 0, "failed, new whole": 0, "mix": 0, "verified but vehicle differs": 0}
    results: dict[str, int] = {}
    with vehicle_link(relay=_lossy(loss, seed), link_timeout_s=30, client_kw=client_kw) as (v, link, c):
        for i in range(uploads):
            before = v.mission(MISSION)
            new = missions[i % 2]
            t = time.perf_counter()
            try:
                c.upload(new, verify=True)
                dt = time.perf_counter() - t
                ok = v.mission(MISSION) == new
                counts["verified" if ok else "verified but vehicle differs"] += 1
                verified_times.append(dt)
            except MissionTransferError as e:
                dt = time.perf_counter() - t
                results[e.result.name] = results.get(e.result.name, 0) + 1
                time.sleep(0.2)  # let the last messages land
                held = v.mission(MISSION)
                if held == before:
                    counts["failed, old kept"] += 1
                elif held == new:
                    counts["failed, new whole"] += 1
                else:
                    counts["mix"] += 1
            times.append(dt)
            if progress:
                progress(i + 1, uploads, dt)
    return {
        "loss": loss,
        "uploads": uploads,
        "n": n,
        "counts": counts,
        "results": results,
        "median_s": statistics.median(times),
        "p95_s": pct(times, 0.95),
        "max_s": max(times),
        "verified_median_s": statistics.median(verified_times) if verified_times else float("nan"),
    }


def _loss_row(label: str, c: dict) -> str:
    cc = c["counts"]
    res = ", ".join(f"{k} {v}" for k, v in sorted(c["results"].items())) or "none"
    ok = cc["mix"] == 0 and not cc["verified but vehicle differs"]
    return (
        f"| {label} {c['n']}-item upload + read-back, {c['loss']:.0%} loss each way{c.get('note', '')} | "
        f"{c['uploads']} | {cc['verified']} verified; {cc['failed, old kept']} failed with the old "
        f"mission kept, {cc['failed, new whole']} failed with the new one whole (its final ACK or "
        f"read-back lost); {cc['mix']} mixed (failures: {res}) | {c['median_s']:.2f} s | "
        f"{c['p95_s']:.2f} s | {c['max_s']:.2f} s | no mix: {'met' if ok else 'NOT met'} |"
    )


def table(parts: dict, cmd: str, wall_s: float) -> str:
    lines = [
        f"Measured {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())} on {platform.machine()}, "
        f"{os.cpu_count()} CPUs, Python {platform.python_version()} (`{cmd}`, {wall_s:.0f} s in all).",
        "",
        "| benchmark | runs | result | median | p95 | max | target |",
        "|---|---|---|---|---|---|---|",
    ]
    if "a" in parts:
        a = parts["a"]
        lines.append(
            f"| (a) {a['n']}-item upload + read-back, loopback | {a['runs']} | all verified "
            f"(upload {a['upload_median_s']:.3f} s + read-back {a['verify_median_s']:.3f} s) | "
            f"{a['median_s']:.3f} s | | {a['max_s']:.3f} s | < 1 s: "
            f"{'met' if a['median_s'] < 1.0 else 'NOT met'} |"
        )
    if "b" in parts:
        b = parts["b"]
        bc = b["counts"]
        lines.append(
            f"| (b) {b['n']}-item upload + read-back, {b['loss']:.0%} loss each way | {b['uploads']} | "
            f"{bc['verified']} verified, {b['uploads'] - bc['verified']} not | {b['median_s']:.2f} s | "
            f"{b['p95_s']:.2f} s | {b['max_s']:.2f} s | all verified: "
            f"{'met' if bc['verified'] == b['uploads'] else 'NOT met'} |"
        )
    if "c" in parts:
        lines.append(_loss_row("(c)", parts["c"]))
    if "d" in parts:
        lines.append(_loss_row("(d)", parts["d"]))
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--quick", action="store_true", help="fewer runs: (a) 3, (b) 10, (c) 3 and (d) 5 uploads of a 20-item mission"
    )
    ap.add_argument("--out", metavar="FILE", help="also write the markdown table to FILE")
    ap.add_argument("--seed", type=int, default=1, help="relay seed (default 1)")
    ap.add_argument("--uploads-50", type=int, default=None, metavar="N", help="uploads in (c) (default 10)")
    ap.add_argument("--parts", default="abcd", help="which benchmarks to run (default abcd)")
    args = ap.parse_args(argv)
    runs_a, up_b, up_c, up_d, n_c = (3, 10, 3, 5, 20) if args.quick else (7, 100, 10, 20, 50)
    if args.uploads_50:
        up_c = args.uploads_50
    t0 = time.perf_counter()

    def prog(label):
        def f(i, n, dt):
            print(f"  {label} {i}/{n}: {dt:.2f} s", file=sys.stderr, flush=True)

        return f

    parts: dict = {}
    if "a" in args.parts:
        print("(a) loopback ...", file=sys.stderr, flush=True)
        parts["a"] = bench_loopback(runs_a)
    if "b" in args.parts:
        print("(b) 20% loss ...", file=sys.stderr, flush=True)
        parts["b"] = bench_loss(0.2, up_b, 50, args.seed, progress=prog("20%"))
    if "c" in args.parts:
        print("(c) 50% loss ...", file=sys.stderr, flush=True)
        parts["c"] = bench_loss(0.5, up_c, n_c, args.seed + 1, client_kw=dict(deadline_s=20.0), progress=prog("50%"))
    if "d" in args.parts:
        print("(d) 50% loss, impatient client ...", file=sys.stderr, flush=True)
        parts["d"] = bench_loss(
            0.5,
            up_d,
            n_c,
            args.seed + 2,
            client_kw=dict(timeout_s=0.3, retries=3, min_timeout_s=0.1, deadline_s=15.0),
            progress=prog("50%/d"),
        )
        parts["d"]["note"] = ", client giving up after 1.2 s without progress"
    cmd = (
        "python tools/bench_link.py"
        + (" --quick" if args.quick else "")
        + (f" --parts {args.parts}" if args.parts != "abcd" else "")
    )
    text = table(parts, cmd, time.perf_counter() - t0)
    print(text)
    if args.out:
        write_atomic(args.out, text)
    ok = True
    if "a" in parts:
        ok &= parts["a"]["median_s"] < 1.0
    if "b" in parts:
        ok &= parts["b"]["counts"]["verified"] == parts["b"]["uploads"]
    for k in ("c", "d"):
        if k in parts:
            ok &= parts[k]["counts"]["mix"] == 0 and not parts[k]["counts"]["verified but vehicle differs"]
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
