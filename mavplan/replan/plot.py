"""The figure of a flight (``mavplan fly --plot``): the final threat field, the threats the
flight started with and those it ended with, every route uploaded (the first and each replan)
and the flown track. Needs matplotlib (``pip install 'mavplan[plot]'``). Units: km (ENU)."""

from __future__ import annotations

import numpy as np

from ..planning.threat_model import exclusion_radius_km
from ..plot import field_axes, pyplot, save_map
from .track import field_of


def plot_flight(path, scenario, result) -> str:
    """Draw ``result`` (a :class:`~.loop.FlightResult`) of ``scenario`` to ``path`` (atomic, in its suffix's format)."""
    plt = pyplot()
    fig, ax = field_axes(plt, field_of(result.threats), scenario, "kill probability (final threats)", n=250)
    initial = {(t.x_km, t.y_km, t.sigma_km) for t in scenario.threats}
    for t in result.threats:
        new = (t.x_km, t.y_km, t.sigma_km) not in initial
        r = float(exclusion_radius_km(t.sigma_km, t.pk_max))
        ax.add_patch(
            plt.Circle((t.x_km, t.y_km), r, fill=False, lw=1.5 if new else 0.5, color="tab:orange" if new else "0.4")
        )
    colours = ("tab:blue", "tab:green", "tab:purple", "tab:cyan", "tab:brown", "tab:olive")
    for i, (label, route) in enumerate(result.routes):
        r = np.asarray(route)
        style = (
            dict(color="magenta", lw=2, ls="--")
            if i == 0
            else dict(color=colours[(i - 1) % len(colours)], lw=1.5, ls=":")
        )
        ax.plot(r[:, 0], r[:, 1], marker="o", ms=3, label=label, zorder=3, **style)
    tr = result.track_km
    if len(tr):
        ax.plot(
            tr[:, 0],
            tr[:, 1],
            "-",
            color="red",
            lw=3.5,
            alpha=0.55,
            zorder=2,
            label=f"flown (S = {result.summary['flown_survivability']:.4g})",
        )
    return save_map(
        plt, fig, ax, scenario, f"{scenario.name}: flown track, routes and threats (new threats in orange)", path
    )
