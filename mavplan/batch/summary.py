"""The end of a batch: a summary table (rows by status, S over the jobs, lengths, time, the
machinery's share) and a figure (the distribution of S over the jobs; the jobs' routes on the
base scenario's threat field, or S against length for a folder of scenarios)."""

from __future__ import annotations

import json

import numpy as np

from .cluster import BatchStats


def summary_table(stats: BatchStats, n_jobs: int, skipped: int) -> str:
    """A few lines for the terminal."""
    ran = sum(stats.status.values())
    by = ", ".join(f"{k} {v}" for k, v in sorted(stats.status.items())) or "none"
    lines = [
        f"jobs {n_jobs}: {ran} run ({by}), {skipped} kept from an earlier run",
        f"wall {stats.wall_s:.1f} s on {stats.workers} worker(s), chunks of {stats.chunk_size}; "
        f"{ran / max(stats.wall_s, 1e-9):.1f} jobs/s",
    ]
    if stats.survivability:
        S, L = np.asarray(stats.survivability), np.asarray(stats.length_km)
        p5, p50, p95 = np.percentile(S, [5, 50, 95])
        lines.append(
            f"S over the ok jobs: p5 {p5:.4g}, median {p50:.4g}, p95 {p95:.4g}; length median {np.median(L):.1f} km"
        )
        own = stats.job_s / len(S)
        share = stats.wall_s * stats.workers / max(stats.job_s, 1e-12) - 1.0
        lines.append(
            f"a job's own time {own * 1e3:.1f} ms (plan and judge); machinery and idle {share * 100:+.0f}% of it"
        )
    return "\n".join(lines)


def plot_batch(path, outs, base_scenario=None, max_routes: int = 300) -> str:
    """The figure of a finished batch, read back from its Parquet output ``outs[0]``."""
    import pyarrow.parquet as pq

    from ..planning.survivability import ThreatField
    from ..plot import field_axes, pyplot, save_figure, save_map

    t = pq.read_table(outs[0], columns=["status", "survivability", "length_km", "route_km"])
    ok = [r for r in t.to_pylist() if r["status"] == "ok"]
    plt = pyplot()
    fig, (ax_h, ax) = plt.subplots(1, 2, figsize=(15, 7), dpi=100)
    S = np.array([r["survivability"] for r in ok]) if ok else np.zeros(0)
    ax_h.hist(S, bins=int(np.clip(len(S) // 4, 10, 50)), range=(0.0, 1.0), color="tab:blue", alpha=0.8)
    ax_h.set_xlabel("survivability S of the planned route")
    ax_h.set_ylabel("jobs")
    ax_h.set_title(f"{len(ok)} jobs")
    if base_scenario is not None:
        field_axes(plt, ThreatField.from_scenario(base_scenario), base_scenario, fig_ax=(fig, ax))
        for r in ok[:max_routes]:
            P = np.asarray(json.loads(r["route_km"]))
            ax.plot(P[:, 0], P[:, 1], "-", color=plt.get_cmap("viridis")(r["survivability"]), lw=1, alpha=0.7)
            ax.plot(*P[0], "o", color="tab:green", ms=4)
            ax.plot(*P[-1], "x", color="tab:red", ms=6)
        title = f"{base_scenario.name}: {min(len(ok), max_routes)} routes (colour: S; o start, x goal)"
        return save_map(plt, fig, ax, base_scenario, title, path, mark_route=False)
    ax.plot([r["length_km"] for r in ok], S, "o", ms=4)
    ax.set_xlabel("route length (km)")
    ax.set_ylabel("S")
    ax.grid(alpha=0.3)
    return save_figure(plt, fig, path)
