"""The figure of ``mavplan score --plot`` and ``mavplan improve --plot``: the kill-probability
field of the threat set, the mission's legs coloured by their survivability, their items'
seqs, and (improve) the route before. Needs matplotlib. Units: km of the threat set's ENU frame."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..plot import field_axes, pyplot, save_map
from .score import Score, area_for, field_of, scenario_for


def plot_score(path, sc: Score, title: str, before: Score | None = None) -> str:
    plt = pyplot()
    from matplotlib import cm, colors

    p = sc.route.points_km
    pts = p if before is None else np.vstack([p, before.route.points_km])
    scenario = replace(scenario_for(sc.threats, p[0], p[-1]), area=area_for(sc.threats, pts))
    field = field_of(sc.threats)
    fig, ax = field_axes(plt, field, scenario)
    if len(field):
        ax.plot(field.xy_km[:, 0], field.xy_km[:, 1], "k+", ms=5)
    if before is not None:
        b = before.route.points_km
        ax.plot(b[:, 0], b[:, 1], "--", color="tab:blue", lw=1.5, label=f"before (S = {before.survivability:.4f})")
    norm = colors.Normalize(vmin=0.0, vmax=1.0)
    cmap = plt.get_cmap("RdYlGn")
    for leg, a, b in zip(sc.legs, p[:-1], p[1:]):
        ax.plot([a[0], b[0]], [a[1], b[1]], "-", color=cmap(norm(leg.survivability)), lw=3)
    ax.plot(p[:, 0], p[:, 1], "o", color="k", ms=3, label=f"legs coloured by S (total S = {sc.survivability:.4f})")
    for seq, q in zip(sc.route.seqs, p):
        ax.annotate(str(int(seq)), q, textcoords="offset points", xytext=(4, 4), fontsize=7)
    fig.colorbar(cm.ScalarMappable(norm=norm, cmap=cmap), ax=ax, shrink=0.8, label="survivability of the leg")
    return save_map(plt, fig, ax, scenario, title, path)
