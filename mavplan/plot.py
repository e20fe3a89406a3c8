"""Figures in the style of the paper's Fig. 15-16: kill-probability field, Voronoi roadmap,
initial and optimised routes. Needs matplotlib (``pip install mavplan[plot]``). Units: km."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from .atomic import write_atomic
from .errors import InputError
from .planning.survivability import ThreatField


def pyplot():
    """matplotlib's pyplot on the Agg backend; InputError (exit 2) naming ``--plot`` when
    matplotlib is not installed."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise InputError("--plot", None, "needs matplotlib: pip install 'mavplan[plot]'") from None
    return plt


#: Figure formats by suffix: matplotlib writes PNG, PDF and SVG itself; JPEG needs Pillow
#: (which matplotlib itself requires, so it is there unless removed).
FORMATS = {".png": "png", ".pdf": "pdf", ".svg": "svg", ".jpg": "jpeg", ".jpeg": "jpeg"}


def plot_suffixes() -> tuple[str, ...]:
    """The figure suffixes that can be written here: .png, .pdf, .svg, and .jpg/.jpeg with Pillow."""
    try:
        import PIL  # noqa: F401
    except ImportError:
        return (".png", ".pdf", ".svg")
    return tuple(FORMATS)


def figure_format(path) -> str:
    """matplotlib's format name for ``path``'s suffix; InputError naming ``--plot`` for one it cannot write."""
    s = Path(path).suffix.lower()
    if s not in plot_suffixes():
        raise InputError(
            "--plot", str(path), f"unknown figure suffix {s or '(none)'!r}: use {', '.join(plot_suffixes())}"
        )
    return FORMATS[s]


def kill_probability_grid(field: ThreatField, lower_km, upper_km, n: int = 300, worst: bool = False):
    """Combined kill probability on an n x n grid: 1 - prod(1 - Pk_j) (or max_j Pk_j when worst)."""
    xs = np.linspace(lower_km[0], upper_km[0], n)
    ys = np.linspace(lower_km[1], upper_km[1], n)
    X, Y = np.meshgrid(xs, ys)
    logS = np.zeros_like(X)
    worst_pk = np.zeros_like(X)
    for (cx, cy), k, pk in zip(field.xy_km, field.kappa, field.pk_max):
        p = pk * np.exp(-k * ((X - cx) ** 2 + (Y - cy) ** 2))
        logS += np.log1p(-np.minimum(p, 1 - 1e-12))
        worst_pk = np.maximum(worst_pk, p)
    return X, Y, (worst_pk if worst else 1.0 - np.exp(logS))


def field_axes(plt, field: ThreatField, scenario, label: str = "kill probability", n: int = 300, fig_ax=None):
    """A figure and axes (new, or ``fig_ax``) with the kill-probability field of ``field`` over the scenario's area."""
    lo, hi = scenario.area.lower_km, scenario.area.upper_km
    fig, ax = fig_ax or plt.subplots(figsize=(8, 8), dpi=100)
    X, Y, P = kill_probability_grid(field, lo, hi, n=n, worst=scenario.aggregation == "worst")
    im = ax.pcolormesh(X, Y, P, shading="auto", cmap="Greys", vmin=0, vmax=1, rasterized=True)  # PDF, SVG: one image
    fig.colorbar(im, ax=ax, shrink=0.8, label=label)
    return fig, ax


def save_map(plt, fig, ax, scenario, title: str, path, mark_route: bool = True) -> str:
    """Mark start and goal (unless not ``mark_route``), frame the area (km, equal aspect), title
    and legend, and write the figure to ``path`` atomically, in the format its suffix names
    (:data:`FORMATS`)."""
    fmt = figure_format(path)
    lo, hi = scenario.area.lower_km, scenario.area.upper_km
    if mark_route:
        ax.plot(*scenario.route.start_km, "r*", ms=14)
        ax.plot(*scenario.route.goal_km, "r*", ms=14)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("east (km)")
    ax.set_ylabel("north (km)")
    ax.set_title(title)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper left", fontsize=8)
    return save_figure(plt, fig, path, fmt)


def save_figure(plt, fig, path, fmt: str | None = None) -> str:
    """Write ``fig`` to ``path`` atomically in the format its suffix names, and close it."""
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt or figure_format(path), bbox_inches="tight")
    plt.close(fig)
    write_atomic(path, buf.getvalue())
    return str(path)


def plot_plan(path, scenario, result, extra_routes=(), title: str | None = None) -> str:
    """Draw the scenario's threat field, the roadmap, and the initial and optimised routes to ``path``."""
    plt = pyplot()
    field = ThreatField.from_scenario(scenario)
    fig, ax = field_axes(plt, field, scenario)
    rm = result.roadmap
    if rm is not None and len(rm.edges):
        segs = rm.nodes_km[rm.edges[rm.ridge_mask]]
        for s in segs:
            ax.plot(s[:, 0], s[:, 1], color="tab:blue", lw=0.5, alpha=0.6)
    if len(field):
        ax.plot(field.xy_km[:, 0], field.xy_km[:, 1], "k+", ms=5)
    a = result.initial.waypoints_km
    b = result.optimized.waypoints_km
    ax.plot(
        a[:, 0], a[:, 1], "-o", color="magenta", lw=2.5, ms=3, label=f"initial (S = {result.initial.survivability:.4f})"
    )
    ax.plot(
        b[:, 0], b[:, 1], "-o", color="red", lw=2, ms=4, label=f"optimised (S = {result.optimized.survivability:.4f})"
    )
    for label, r, style in extra_routes:
        r = np.asarray(r)
        ax.plot(r[:, 0], r[:, 1], style, lw=1.5, label=label)
    return save_map(
        plt, fig, ax, scenario, title or f"{scenario.name}: {result.method}{' (paper)' if result.paper else ''}", path
    )


def plot_pareto(path, scenario, front, length_limit_km=None) -> str:
    """The survivability-length front (:func:`mavplan.planning.range_limit.pareto_front`): S
    against length (km) on the left, each route on the threat field on the right, numbered as
    in the table of ``mavplan plan --pareto``; the range limit as a dashed line when set."""
    plt = pyplot()
    field = ThreatField.from_scenario(scenario)
    fig, (ax_s, ax) = plt.subplots(1, 2, figsize=(15, 7), dpi=100, gridspec_kw={"width_ratios": [1, 1.15]})
    field_axes(plt, field, scenario, fig_ax=(fig, ax))
    colours = plt.get_cmap("viridis")(np.linspace(0.0, 0.9, len(front)))
    L = [r.optimized.length_km for r in front]
    S = [r.optimized.survivability for r in front]
    ax_s.plot(L, S, "-", color="0.6", lw=1)
    for i, (r, c) in enumerate(zip(front, colours), 1):
        P = r.optimized.waypoints_km
        lab = f"{i}: {L[i - 1]:.1f} km, S = {S[i - 1]:.4f}"
        ax.plot(P[:, 0], P[:, 1], "-o", color=c, lw=2, ms=3, label=lab)
        ax_s.plot(L[i - 1], S[i - 1], "o", color=c, ms=8)
        ax_s.annotate(str(i), (L[i - 1], S[i - 1]), textcoords="offset points", xytext=(6, 4))
    if length_limit_km is not None:
        ax_s.axvline(length_limit_km, color="tab:red", ls="--", lw=1, label=f"range limit {length_limit_km:.1f} km")
        ax_s.legend(loc="lower right", fontsize=8)
    ax_s.set_xlabel("route length (km)")
    ax_s.set_ylabel("survivability S")
    ax_s.grid(alpha=0.3)
    ax_s.set_title("what each km buys")
    return save_map(plt, fig, ax, scenario, f"{scenario.name}: {len(front)} routes along the front", path)
