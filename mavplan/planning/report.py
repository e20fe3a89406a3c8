"""Text reports of a plan: the paper's Tables 1 and 2 (survivability before and after)."""

from __future__ import annotations

from .pipeline import PlanResult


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
        f"{'Total':10}{r.initial.survivability:>10.4f}{r.optimized.survivability:>10.4f}",
    ]
    before, after = r.initial.segments, r.optimized.segments
    for i in range(max(len(before), len(after))):
        b = f"{before[i]:.4f}" if i < len(before) else "-"
        a = f"{after[i]:.4f}" if i < len(after) else "-"
        lines.append(f"{'Seg. ' + str(i + 1):10}{b:>10}{a:>10}")
    return "\n".join(lines)
