"""Regenerate the shipped scenario files in missions/ from fixed seeds.

    python tools/make_scenarios.py            # writes missions/paper-30km.toml, missions/paper-400km.toml
    python tools/make_scenarios.py --check    # exit 1 if the files differ from what the seeds give

paper-30km: 30 x 30 km, 10 threats of different sizes strung along the start-goal diagonal
(as the paper's Fig. 11). paper-400km: 400 x 400 km, 100 threats, sigma 5-20 km, uniformly
placed (as Fig. 15). The same generator makes the large benchmark fields (tools/bench.py).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
ORIGIN = {"lat_deg": 36.0, "lon_deg": 127.0, "alt_m": 0.0}


def random_field(n_threats: int, size_km: float, seed: int, sigma_km=(5.0, 20.0), pk_max=(0.2, 0.6)):
    """Uniform threat sites in a size x size km square; sigma and pk_max uniform in the ranges."""
    rng = np.random.default_rng(seed)
    xy = rng.uniform(0.0, size_km, (n_threats, 2))
    sigma = rng.uniform(*sigma_km, n_threats)
    pk = rng.uniform(*pk_max, n_threats)
    return xy, sigma, pk


def scenario_dict(name, size_km, start_km, goal_km, xy, sigma, pk, altitude_m, speed_m_s):
    return {
        "name": name,
        "origin": dict(ORIGIN),
        "area": {"x_km": [0.0, size_km], "y_km": [0.0, size_km]},
        "route": {
            "start_km": [float(v) for v in start_km],
            "goal_km": [float(v) for v in goal_km],
            "altitude_m": altitude_m,
            "speed_m_s": speed_m_s,
            "takeoff_alt_m": 100.0,
            "final_action": "RTL",
        },
        "threats": [
            {
                "id": i + 1,
                "x_km": round(float(x), 3),
                "y_km": round(float(y), 3),
                "sigma_km": round(float(s), 3),
                "pk_max": round(float(p), 3),
            }
            for i, ((x, y), s, p) in enumerate(zip(xy, sigma, pk))
        ],
    }


def paper_30km():
    rng = np.random.default_rng(30)
    start, goal = np.array([2.0, 2.0]), np.array([28.0, 28.0])
    t = np.linspace(0.12, 0.88, 10)
    along = start + t[:, None] * (goal - start)
    normal = np.array([-1.0, 1.0]) / np.sqrt(2.0)
    offset = rng.uniform(-2.5, 2.5, 10)
    xy = along + offset[:, None] * normal
    sigma = rng.uniform(1.5, 3.5, 10)
    pk = rng.uniform(0.2, 0.5, 10)
    return scenario_dict("paper-30km", 30.0, start, goal, xy, sigma, pk, altitude_m=500.0, speed_m_s=30.0)


def paper_400km():
    xy, sigma, pk = random_field(100, 400.0, seed=400)
    return scenario_dict(
        "paper-400km", 400.0, (20.0, 20.0), (380.0, 380.0), xy, sigma, pk, altitude_m=1000.0, speed_m_s=100.0
    )


def paper_400km_uncertain():
    """paper-400km with every threat's site known to 8 km and its pk_max to 0.1 (one sigma),
    judged over 200 sampled fields: the example of ``mavplan plan --robust``."""
    d = paper_400km()
    d["name"] = "paper-400km-uncertain"
    for t in d["threats"]:
        t["position_sigma_km"] = 8.0
        t["pk_max_sigma"] = 0.1
    d["uncertainty"] = {"samples": 200, "seed": 1}
    return d


def jobs_400km(n: int = 24) -> str:
    """A table of start/goal pairs in the paper-400km field for ``mavplan batch`` (CSV text):
    bases in the south-west, targets in the north-east, every fourth with a range limit."""
    rng = np.random.default_rng(24)
    lines = ["job,start_x_km,start_y_km,goal_x_km,goal_y_km,max_length_km"]
    for i in range(n):
        a, b = rng.uniform(5, 120, 2).round(3), rng.uniform(280, 395, 2).round(3)
        limit = round(1.15 * float(np.hypot(*(b - a))), 1) if i % 4 == 3 else ""
        lines.append(f"target-{i + 1:02d},{a[0]},{a[1]},{b[0]},{b[1]},{limit}")
    return "\n".join(lines) + "\n"


def to_toml(d) -> str:
    def val(v):
        if isinstance(v, str):
            return f'"{v}"'
        if isinstance(v, list):
            return "[" + ", ".join(val(x) for x in v) + "]"
        return repr(v)

    out = [f'name = "{d["name"]}"', 'aggregation = "independent"', ""]
    for table in ("origin", "area", "route", "uncertainty"):
        if table not in d:
            continue
        out.append(f"[{table}]")
        out += [f"{k} = {val(v)}" for k, v in d[table].items()]
        out.append("")
    for t in d["threats"]:
        out.append("[[threats]]")
        out += [f"{k} = {val(v)}" for k, v in t.items()]
        out.append("")
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="only compare with the files on disk")
    args = ap.parse_args(argv)
    differ = False
    for d in (paper_30km(), paper_400km(), paper_400km_uncertain()):
        path = ROOT / "missions" / f"{d['name']}.toml"
        text = to_toml(d)
        if args.check:
            if not path.exists() or path.read_text() != text:
                print(f"{path} differs from its generator", file=sys.stderr)
                differ = True
        else:
            path.write_text(text)
            print(f"wrote {path.relative_to(ROOT)}")
    jobs = ROOT / "missions" / "jobs-400km.csv"
    if args.check:
        if not jobs.exists() or jobs.read_text() != jobs_400km():
            print(f"{jobs} differs from its generator", file=sys.stderr)
            differ = True
    else:
        jobs.write_text(jobs_400km())
        print(f"wrote {jobs.relative_to(ROOT)}")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
