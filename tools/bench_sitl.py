#!/usr/bin/env python3
"""Replan latency against the real autopilots: ArduCopter, ArduPlane and PX4 SITL fly
``missions/sitl-2km.toml`` while THREAT messages arrive on the ``--threats`` link, each on the
route still to fly, and mavplan replans around them (``docs/fly.md``).

Per autopilot and run: one flight, ``--threats`` threats sent when 15 %, 35 %, 55 % ... of the
first route is flown, each at 40 % of what is left of the route the vehicle then flies. Reported
per autopilot over all runs: the replanner's latency (the first THREAT's receive time to the
verified write of the new mission) median and p95, the write alone (partial write on
ArduPilot, whole upload on PX4), how long the vehicle's mission was a mix of old and new
(ArduPilot), and whether every flight reached the goal.

The SITLs come from ``$ARDUPILOT_SITL_DIR`` and ``$PX4_SITL_DIR`` (``docs/sitl.md``); each runs
at the speed the tests use (ArduPilot x40/x60, PX4 x10). Times are wall seconds on this machine.

    .venv/bin/python tools/bench_sitl.py [--runs 3] [--threats 3] [--only arducopter,arduplane,px4] [--out FILE.md]
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from mavplan.atomic import write_atomic  # noqa: E402
from mavplan.geo import enu_km_to_geodetic  # noqa: E402
from mavplan.mavlink import dialect  # noqa: E402
from mavplan.planning.polyline import length_km, point_at_fraction  # noqa: E402
from mavplan.planning.scenario import load_scenario  # noqa: E402
from mavplan.replan import EventLog, FlyOptions, FlySession  # noqa: E402
from mavplan.sim.sitl import ARDUPILOT_ENV, PX4_ENV, ArduPilotSitl, Px4Sitl  # noqa: E402

SCENARIO = load_scenario(ROOT / "missions" / "sitl-2km.toml")
SPEED = {"arducopter": 40.0, "arduplane": 60.0, "px4": 10.0}


def make_sitl(which: str):
    lat, lon = enu_km_to_geodetic(*SCENARIO.route.start_km, SCENARIO.origin)
    home = (float(lat), float(lon), float(SCENARIO.origin.alt_m), 0.0)
    if which == "px4":
        return Px4Sitl(os.environ[PX4_ENV], home=home[:3], speed=SPEED[which])
    return ArduPilotSitl(Path(os.environ[ARDUPILOT_ENV]) / which, home=home, speedup=SPEED[which])


def flight(which: str, n_threats: int) -> dict:
    events = EventLog()
    with FlySession(SCENARIO, sitl=make_sitl(which), threats="udpin:127.0.0.1:0", events=events,
                    options=FlyOptions(timeout_s=240.0), connect_timeout_s=30.0) as fs:  # fmt: skip
        rp = fs.replanner
        rp.start()
        route0 = rp.plan.route_km
        length = length_km(route0)
        marks = [0.15 + 0.2 * k for k in range(n_threats)]
        tx = dialect.connect(fs.threat_link.connect_string, source_system=42, source_component=1)
        t_end = time.monotonic() + 240.0
        try:
            while not rp._done() and time.monotonic() < t_end:
                rp.step()
                p = rp._position_km()
                if marks and p is not None and np.hypot(*(p - route0[0])) >= marks[0] * length:
                    marks.pop(0)
                    cur = rp.inbox.current_seq or 0
                    left = rp.plan.remaining_km(p, cur)
                    site = point_at_fraction(left, 0.4)
                    la, lo = enu_km_to_geodetic(float(site[0]), float(site[1]), SCENARIO.origin)
                    tid = 700 + len(events.of("threats_changed")) + len(marks)
                    tx.mav.threat_send(0, 0, 0, tid, dialect.THREAT_ADD, round(float(la) * 1e7), round(float(lo) * 1e7),
                                       180.0, 0.95)  # fmt: skip
            result = rp.finish("goal reached" if rp.goal_reached else "timeout")
        finally:
            tx.close()
    reps = [e for e in events.of("replan") if e["uploaded"]]
    return {"summary": result.summary, "replans": reps}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--threats", type=int, default=3, help="threats sent per flight")
    ap.add_argument("--only", default="arducopter,arduplane,px4")
    ap.add_argument("--out", type=Path, default=None, help="write the table (Markdown) here")
    args = ap.parse_args(argv)
    which_all = [w.strip() for w in args.only.split(",") if w.strip()]
    for w in which_all:
        env = PX4_ENV if w == "px4" else ARDUPILOT_ENV
        if not os.environ.get(env):
            print(f"bench_sitl: set {env} (docs/sitl.md)", file=sys.stderr)
            return 2
    rows = []
    for w in which_all:
        lat, up, mix, goals, failures, n = [], [], [], 0, 0, 0
        for r in range(args.runs):
            out = flight(w, args.threats)
            s = out["summary"]
            goals += bool(s["goal_reached"])
            failures += s["upload_failures"]
            for e in out["replans"]:
                lat.append(e["latency_s"])
                up.append(e["upload_s"])
                mix.append(e["inconsistent_s"])
            n += s["replans"]
            print(f"{w} run {r + 1}: {len(out['replans'])} replans uploaded of {s['replans']}, goal "
                  f"{'reached' if s['goal_reached'] else 'NOT reached'}", flush=True)  # fmt: skip
        q = lambda xs, p: float(np.percentile(xs, p)) * 1e3 if xs else float("nan")
        method = out["replans"][0]["method"] if out["replans"] else "-"
        rows.append(f"| {w} x{SPEED[w]:g} | {len(lat)} of {n} | {q(lat, 50):.0f} | {q(lat, 95):.0f} | {method} "
                    f"{q(up, 50):.0f} | {q(mix, 50):.1f} / {max(mix) * 1e3 if mix else float('nan'):.1f} | "
                    f"{goals} of {args.runs} | {failures} |")  # fmt: skip
    table = "\n".join([
        f"Machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}; "
        f"`python tools/bench_sitl.py --runs {args.runs} --threats {args.threats}` "
        f"({args.runs} flights of missions/sitl-2km.toml each).",
        "",
        "| autopilot (SITL speed) | replans uploaded | latency median ms | latency p95 ms | write: method, median ms "
        "| mission a mix: median / max ms | goal reached | upload failures |",
        "|---|---|---|---|---|---|---|---|",
        *rows,
    ])  # fmt: skip
    print(table)
    if args.out:
        write_atomic(args.out, table + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
