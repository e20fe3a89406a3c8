"""Regenerate the example mission files beside every scenario in ``missions/``.

For each ``missions/<name>.toml`` this plans the scenario with the default options (what
``mavplan plan missions/<name>.toml`` does) and writes ``missions/<name>.waypoints``,
``missions/<name>.plan`` and ``missions/<name>.geojson`` through
:func:`mavplan.missionfiles.export_route`, the function behind ``mavplan plan -o``
(ArduPilot flavour). Planning is deterministic, so rerunning it reproduces the files.

Usage (from the repository root)::

    python tools/make_examples.py            # every missions/*.toml
    python tools/make_examples.py missions/paper-30km.toml
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from mavplan.missionfiles import SUFFIXES, export_route  # noqa: E402
from mavplan.planning.pipeline import plan  # noqa: E402
from mavplan.planning.scenario import load_scenario  # noqa: E402


def make(scenario_path: Path, flavour: str = "ardupilot") -> list[Path]:
    """Plan one scenario and write its three mission files beside it; returns their paths."""
    scenario = load_scenario(scenario_path)
    result = plan(scenario)
    route_km = result.optimized.waypoints_km
    return [export_route(scenario_path.with_suffix(suffix), scenario, route_km, flavour=flavour) for suffix in SUFFIXES]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenarios", nargs="*", type=Path, help="scenario files (default: every missions/*.toml)")
    args = ap.parse_args(argv)
    paths = args.scenarios or sorted((ROOT / "missions").glob("*.toml"))
    if not paths:
        print("no scenarios found", file=sys.stderr)
        return 1
    for sp in paths:
        for out in make(sp):
            print(f"wrote {out.relative_to(ROOT) if out.is_relative_to(ROOT) else out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
