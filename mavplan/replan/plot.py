"""The figure of a flight (``mavplan fly --plot``): the final threat field, the threats the
flight started with and those it ended with, every route uploaded (the first and each replan)
and the flown track. Needs matplotlib (``pip install 'mavplan[plot]'``). Units: km (ENU)."""

from __future__ import annotations

import io

import numpy as np

from ..atomic import write_atomic
from ..plot import _pyplot, kill_probability_grid
from ..survivability import exclusion_radius_km
from .track import field_of


def plot_flight(path, scenario, result) -> str:
    """Draw ``result`` (a :class:`~.loop.FlightResult`) of ``scenario`` to ``path`` (PNG, atomic)."""
    plt = _pyplot()
    lo, hi = scenario.area.lower_km, scenario.area.upper_km
    fld = field_of(result.threats)
    fig, ax = plt.subplots(figsize=(8, 8), dpi=100)
    X, Y, P = kill_probability_grid(fld, lo, hi, n=250, worst=scenario.aggregation == "worst")
    im = ax.pcolormesh(X, Y, P, shading="auto", cmap="Greys", vmin=0, vmax=1)
    fig.colorbar(im, ax=ax, shrink=0.8, label="kill probability (final threats)")
    initial = {(t.x_km, t.y_km, t.sigma_km) for t in scenario.threats}
    for t in result.threats:
        new = (t.x_km, t.y_km, t.sigma_km) not in initial
        r = float(exclusion_radius_km(t.sigma_km, t.pk_max))
        ax.add_patch(plt.Circle((t.x_km, t.y_km), r, fill=False, lw=1.5 if new else 0.5,
                                color="tab:orange" if new else "0.4"))
    colours = ("tab:blue", "tab:green", "tab:purple", "tab:cyan", "tab:brown", "tab:olive")
    for i, (label, route) in enumerate(result.routes):
        r = np.asarray(route)
        style = dict(color="magenta", lw=2, ls="--") if i == 0 else dict(color=colours[(i - 1) % len(colours)], lw=1.5, ls=":")
        ax.plot(r[:, 0], r[:, 1], marker="o", ms=3, label=label, zorder=3, **style)
    tr = result.track_km
    if len(tr):
        ax.plot(tr[:, 0], tr[:, 1], "-", color="red", lw=3.5, alpha=0.55, zorder=2,
                label=f"flown (S = {result.summary['flown_survivability']:.4g})")
    ax.plot(*scenario.route.start_km, "r*", ms=14)
    ax.plot(*scenario.route.goal_km, "r*", ms=14)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("east (km)")
    ax.set_ylabel("north (km)")
    ax.set_title(f"{scenario.name}: flown track, routes and threats (new threats in orange)")
    ax.legend(loc="upper left", fontsize=8)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", bbox_inches="tight")
    plt.close(fig)
    write_atomic(path, buf.getvalue())
    return str(path)
