#!/usr/bin/env python3
"""End-to-end demo and benchmark of live replanning (``docs/fly.md``).

The embedded simulated vehicle flies ``missions/paper-400km.toml`` (100 threats) at high time
acceleration over loopback UDP. In each run, ``--threats-per-run`` new threats are sent as
THREAT messages on the ``--threats`` link, each on the first plan's route some way ahead of where
the vehicle is when it is sent. Each run is flown twice with the same threats at the same
simulated times: with replanning, and without (the threats are taken but the first mission is
flown as it is). Both flown tracks are scored against the same final threat set.

A last flight sends a burst of ``--burst`` THREAT messages at once and reports how many
replans it made and their latency.

Latency is the replanner's: from the receive time of the first THREAT of a batch to the
accepted (verified) upload of the new mission; ``send->replan`` is measured here, from just
before the message is sent to the replan event (after MISSION_SET_CURRENT too).

    .venv/bin/python tools/demo_replan.py [--runs 6] [--speedup 1000] [--out FILE.md]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from mavplan.atomic import write_atomic
from mavplan.geo import enu_km_to_geodetic
from mavplan.mavlink import dialect
from mavplan.planning.pipeline import plan
from mavplan.planning.polyline import length_km, point_at_km
from mavplan.planning.scenario import load_scenario
from mavplan.replan import EventLog, FlyOptions, FlySession

ROOT = Path(__file__).resolve().parent.parent
ADD = dialect.THREAT_ADD


def speed_km_s(scenario) -> float:
    return (scenario.route.speed_m_s or 22.0) / 1000.0


def send_threat(tx, scenario, tid: int, x_km: float, y_km: float, sigma_km: float, pk_max: float) -> None:
    """Send one THREAT (add) at (x_km, y_km) of the scenario's ENU frame on ``tx``."""
    lat, lon = enu_km_to_geodetic(x_km, y_km, scenario.origin)
    tx.mav.threat_send(
        int(time.time() * 1e6),
        0,
        0,
        tid,
        ADD,
        round(float(lat) * 1e7),
        round(float(lon) * 1e7),
        sigma_km * 1000.0,
        pk_max,
    )


def schedule(scenario, route, n: int, rng, ahead_km: float):
    """(sim time to send s, threat id, x_km, y_km, sigma_km, pk_max) for n threats on the first
    plan's ``route``, each ``ahead_km`` ahead of where the vehicle is then."""
    length, speed = length_km(route), speed_km_s(scenario)
    out = []
    for j, f in enumerate(np.sort(rng.uniform(0.12, 0.7, n))):
        d = f * length
        x, y = point_at_km(route, d + ahead_km)
        out.append((d / speed, 5000 + j, float(x), float(y), float(rng.uniform(8.0, 14.0)), 0.9))
    return out


def fly(scenario, events_sched, *, replan: bool, speedup: float, timeout_s: float):
    """One flight; returns (summary, replan events, send->replan latencies s)."""
    events = EventLog()
    opts = FlyOptions(replan=replan, timeout_s=timeout_s)
    with FlySession(scenario, threats="udpin:127.0.0.1:0", speedup=speedup, events=events, options=opts) as fs:
        rp = fs.replanner
        tx = dialect.connect(fs.threat_link.connect_string, source_system=42, source_component=1)
        sent: list[float] = []
        try:
            rp.start()
            todo = list(events_sched)
            t_end = time.monotonic() + timeout_s
            while not rp._done() and time.monotonic() < t_end:
                if todo and fs.sim.state().sim_time_s >= todo[0][0]:
                    _, tid, x, y, sig, pk = todo.pop(0)
                    sent.append(time.monotonic())
                    send_threat(tx, scenario, tid, x, y, sig, pk)
                rp.step()
            result = rp.finish("goal reached" if rp.goal_reached else "timeout")
        finally:
            tx.close()
        reps = [e for e in events.of("replan") if e["uploaded"]]
        e2e = []
        for e in reps:
            t_ev = events.t0 + e["t_s"]
            before = [s for s in sent if s <= t_ev]
            if before:
                e2e.append(t_ev - before[-1])
        return result.summary, reps, e2e


def burst(scenario, route, rng, *, n: int, speedup: float, timeout_s: float):
    """One flight; at 20 % of the first plan's ``route`` ``n`` THREATs are sent at once (a tenth
    of them on the route ahead, the rest anywhere in the area). Returns (replan events,
    threats_changed events, send time of the first message relative to the events' clock)."""
    length = length_km(route)
    t_send = 0.2 * length / speed_km_s(scenario)
    lo, hi = scenario.area.lower_km, scenario.area.upper_km
    pts = [point_at_km(route, (0.25 + 0.03 * k) * length) for k in range(n // 10)]
    pts += [rng.uniform(lo, hi) for _ in range(n - len(pts))]
    events = EventLog()
    with FlySession(
        scenario, threats="udpin:127.0.0.1:0", speedup=speedup, events=events, options=FlyOptions(timeout_s=timeout_s)
    ) as fs:
        rp = fs.replanner
        tx = dialect.connect(fs.threat_link.connect_string, source_system=42, source_component=1)
        try:
            rp.start()
            t_end = time.monotonic() + timeout_s
            sent_at = None
            while not rp._done() and time.monotonic() < t_end:
                if sent_at is None and fs.sim.state().sim_time_s >= t_send:
                    sent_at = time.monotonic() - events.t0
                    for k, (x, y) in enumerate(pts):
                        send_threat(tx, scenario, 6000 + k, x, y, float(rng.uniform(3.0, 10.0)), 0.8)
                rp.step()
                if sent_at is not None and events.t_s() > sent_at + 1.0:
                    break  # the burst has been dealt with
            rp.finish("benchmark")
        finally:
            tx.close()
    return events.of("replan"), events.of("threats_changed"), sent_at


def pct(xs, q):
    return float(np.percentile(xs, q)) if len(xs) else float("nan")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default=str(ROOT / "missions" / "paper-400km.toml"))
    ap.add_argument("--runs", type=int, default=6)
    ap.add_argument("--threats-per-run", type=int, default=3)
    ap.add_argument("--ahead-km", type=float, default=60.0, help="how far ahead of the vehicle a threat appears")
    ap.add_argument("--speedup", type=float, default=1000.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--burst", type=int, default=100, help="THREAT messages of the burst flight")
    ap.add_argument("--timeout", type=float, default=120.0, help="per flight, s")
    ap.add_argument("--out", help="also write the markdown to this file")
    args = ap.parse_args(argv)
    scenario = load_scenario(args.scenario)
    rng = np.random.default_rng(args.seed)
    route = plan(scenario).optimized.waypoints_km  # the first plan of every flight (deterministic)
    rows, lat, e2e_all, plan_s, up_s = [], [], [], [], []
    for run in range(args.runs):
        sched = schedule(scenario, route, args.threats_per_run, rng, args.ahead_km)
        with_r, reps, e2e = fly(scenario, sched, replan=True, speedup=args.speedup, timeout_s=args.timeout)
        without, _, _ = fly(scenario, sched, replan=False, speedup=args.speedup, timeout_s=args.timeout)
        lat += [e["latency_s"] for e in reps]
        e2e_all += e2e
        plan_s += [e["plan_s"] for e in reps]
        up_s += [e["upload_s"] for e in reps]
        rows.append(
            (
                run + 1,
                len(sched),
                with_r["replans_uploaded"],
                with_r["replans"],
                with_r["flown_survivability"],
                without["flown_survivability"],
                with_r["goal_reached"] and without["goal_reached"],
            )
        )
        print(
            f"run {run + 1}: S {with_r['flown_survivability']:.4g} with replanning, "
            f"{without['flown_survivability']:.4g} without; {with_r['replans_uploaded']} replans",
            file=sys.stderr,
        )
    b_reps, b_batches, b_sent = burst(scenario, route, rng, n=args.burst, speedup=args.speedup, timeout_s=args.timeout)
    b_up = [e for e in b_reps if e["uploaded"]]
    lines = [
        f"Scenario `{scenario.name}` ({len(scenario.threats)} threats), embedded vehicle at x{args.speedup:g}, "
        f"{args.threats_per_run} threats sent per run on the route {args.ahead_km:g} km ahead (seed {args.seed}).",
        "",
        "| run | threats sent | replans uploaded / made | S flown, replanning | S flown, no replanning "
        "| ratio | goal reached |",
        "|---:|---:|---:|---:|---:|---:|:---:|",
    ]
    for r in rows:
        lines.append(
            f"| {r[0]} | {r[1]} | {r[2]} / {r[3]} | {r[4]:.4g} | {r[5]:.4g} | {r[4] / max(r[5], 1e-300):.3g}x "
            f"| {'yes' if r[6] else 'NO'} |"
        )
    better = sum(r[4] > r[5] for r in rows)
    lines += [
        "",
        f"With replanning the flown track is more survivable in {better} of {len(rows)} runs "
        f"(geometric mean ratio {np.exp(np.mean([np.log(r[4] / max(r[5], 1e-300)) for r in rows])):.3g}x).",
        "",
        f"| latency over {len(lat)} replans | median | p95 | max |",
        "|---|---:|---:|---:|",
        f"| first THREAT received -> new mission accepted (verified) | {pct(lat, 50) * 1e3:.1f} ms "
        f"| {pct(lat, 95) * 1e3:.1f} ms | {max(lat, default=float('nan')) * 1e3:.1f} ms |",
        f"| THREAT sent -> replan logged (after MISSION_SET_CURRENT) | {pct(e2e_all, 50) * 1e3:.1f} ms "
        f"| {pct(e2e_all, 95) * 1e3:.1f} ms | {max(e2e_all, default=float('nan')) * 1e3:.1f} ms |",
        f"| of which planning (plan_route, {len(scenario.threats) + 1}+ threats) | {pct(plan_s, 50) * 1e3:.1f} ms "
        f"| {pct(plan_s, 95) * 1e3:.1f} ms | {max(plan_s, default=float('nan')) * 1e3:.1f} ms |",
        f"| of which upload with read-back | {pct(up_s, 50) * 1e3:.1f} ms | {pct(up_s, 95) * 1e3:.1f} ms "
        f"| {max(up_s, default=float('nan')) * 1e3:.1f} ms |",
        "",
        "The latency includes the feed's settle time (settle_s = 5 ms after the last message of the first "
        "change of a quiet period, which keeps a burst one batch); changes that come while a replan runs wait "
        "for the next batch (quiet_s 50 ms, min_interval_s 0.25 s).",
        "",
        f"Burst: {args.burst} THREAT messages sent at once (a tenth on the route ahead) made "
        f"{len(b_batches)} batch(es) and {len(b_reps)} replan(s), {len(b_up)} uploaded"
        + (
            f"; first message received -> new mission accepted {b_up[0]['latency_s'] * 1e3:.1f} ms, "
            f"planning {b_up[0]['plan_s'] * 1e3:.1f} ms with {b_up[0]['threats']} threats"
            if b_up
            else ""
        )
        + ".",
    ]
    text = "\n".join(lines) + "\n"
    print(text)
    if args.out:
        write_atomic(args.out, text)
    return 0 if all(r[6] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
