"""Text reports of a plan: the paper's Tables 1 and 2 (survivability before and after)."""

from __future__ import annotations

from .pipeline import PlanResult


def format_survivability(s: float) -> str:
    """S with 4 decimals from 0.1 up (the paper's tables), else 4 significant digits, so that
    small values stay apart: 0.2110, 0.05000, 9.000e-37, 0.0000 only for 0.

    >>> [format_survivability(v) for v in (1.0, 0.21104, 0.05, 0.0012345, 9e-37, 0.0)]
    ['1.0000', '0.2110', '0.05000', '0.001234', '9.000e-37', '0.0000']
    """
    s = float(s)
    if s >= 0.1 or s == 0.0 or s != s:
        return f"{s:.4f}"
    return f"{s:#.4g}"


def plan_table(r: PlanResult) -> str:
    """Total and per-segment survivability before and after, waypoints, sweeps and times."""
    lines = [
        f"scenario {r.scenario}: method {r.method}"
        f"{f' ({r.search} search)' if r.method == 'vvco' else ''}{', paper procedure' if r.paper else ''}",
        f"waypoints (start and goal included): {len(r.initial.waypoints_km)} initial, "
        f"{len(r.optimized.waypoints_km)} optimised ({r.pruned} pruned); sweeps {r.sweeps}",
        f"time: roadmap {r.timing_s['roadmap'] * 1e3:.1f} ms, optimise {r.timing_s['optimize'] * 1e3:.1f} ms, "
        f"total {r.timing_s['total'] * 1e3:.1f} ms",
        "",
        f"{'':10}{'Before':>10}{'After':>10}",
        f"{'Total':10}{format_survivability(r.initial.survivability):>10}"
        f"{format_survivability(r.optimized.survivability):>10}",
    ]
    before, after = r.initial.segments, r.optimized.segments
    for i in range(max(len(before), len(after))):
        b = format_survivability(before[i]) if i < len(before) else "-"
        a = format_survivability(after[i]) if i < len(after) else "-"
        lines.append(f"{'Seg. ' + str(i + 1):10}{b:>10}{a:>10}")
    return "\n".join(lines)
