"""Step 2 of the paper: Voronoi Vertex Circulation Optimisation (VVCO), section 2.4.

Each interior waypoint in turn is moved, with its two neighbours fixed, to the local minimum of
the cost of its two adjacent segments nearest its position (section 2.4.3), inside the area
bounds; a move is taken only when it lowers that cost, so the path's J = -ln S never rises
(eq. 5-6). Sweeps repeat until a sweep lowers J by less than ``rel_tol * max(1, J)`` (the
paper stops on the gain in S, which means nothing when S is 1e-8), or ``max_sweeps``.

The per-waypoint solver is a projected Newton method with the analytic gradient and Hessian of
J and a backtracking (Armijo) line search, compiled with numba. A visit takes at most
``max_newton`` (3) Newton steps; a waypoint that has not converged by then stays marked and is
visited again in the next sweep, so at the end every waypoint is at a local minimum given its
neighbours, as in the paper, while no time is spent polishing a waypoint whose neighbours are
about to move (measured on the Fig. 14 cases: 2-3x faster than solving each visit to
convergence, with the same or lower J).

``search``: "nearest" is the paper's rule above (section 2.4.3). "global" adds what section
2.4.2 assumes, that each waypoint is given *the* optimal position with its neighbours fixed:
once the sweeps have converged, each waypoint scans a grid (``scan_step_km``, at most
``scan_max_n`` points per axis) over the region within ``scan_margin_km`` of the segment joining
its neighbours (clipped to the area) and moves to the best grid point, then to the local minimum
nearest it, whenever that is lower than where it is; odd and even waypoints take turns, so that
no waypoint's neighbours move while it scans. Then local sweeps again, until a scan moves
nothing. It escapes basins the paper's rule is held
in (paper-400km from the length-weighted start: J 2.94 with "nearest", 1.80 with "global",
2.24 for SLSQP from the same start; docs/benchmarks.md). Every move still lowers J. Units: km.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...errors import PlanningError
from ..options import SEARCHES
from ..survivability import ThreatField, candidate_pairs
from ._local import _local_stage, _path_costs, _total
from ._scan import _scan_sweep


@dataclass(frozen=True)
class VVCOResult:
    """Result of :func:`vvco`: the optimised path (km), its cost J (= -ln S + length term), and
    ``history``: J before the first sweep and after each sweep (non-increasing)."""

    path_km: np.ndarray
    cost: float
    sweeps: int
    history: tuple[float, ...]


def default_trust_km(field: ThreatField, lower_km, upper_km) -> float:
    """How far a waypoint may move in one sweep: twice the largest sigma (at most the area size)."""
    return _defaults_km(field, lower_km, upper_km)[0]


def default_scan_km(field: ThreatField, lower_km, upper_km) -> tuple[float, float]:
    """The global scan's reach and grid step (km): five times the largest sigma (at most the
    area size) about the segment joining a waypoint's neighbours, in steps of twice the smallest
    sigma (a basin of the cost is about a sigma across)."""
    return _defaults_km(field, lower_km, upper_km)[1:]


def _defaults_km(field: ThreatField, lower_km, upper_km) -> tuple[float, float, float]:
    """(trust, scan reach, scan step) in km, as :func:`default_trust_km` and
    :func:`default_scan_km` give them."""
    span = _span_km(lower_km, upper_km)
    if len(field) == 0:
        return span, span, span
    smin, smax = field.sigma_range_km
    return min(span, 2.0 * smax), min(span, 5.0 * smax), min(span, 2.0 * smin)


def _span_km(lower_km, upper_km) -> float:
    """The area's larger side (km)."""
    return float(max(float(upper_km[0]) - float(lower_km[0]), float(upper_km[1]) - float(lower_km[1])))


def vvco(
    path_km,
    field: ThreatField,
    lower_km,
    upper_km,
    *,
    worst: bool = False,
    length_weight: float = 0.0,
    rel_tol: float = 1e-5,
    max_sweeps: int = 200,
    trust_km: float | None = None,
    xtol_km: float = 1e-6,
    max_newton: int = 3,
    waypoints=None,
    search: str = "nearest",
    scan_margin_km: float | None = None,
    scan_step_km: float | None = None,
    scan_max_n: int = 64,
) -> VVCOResult:
    """Optimise the interior waypoints of ``path_km`` ((n, 2), km; the first and last points,
    start and goal, never move) one at a time inside the box ``lower_km``..``upper_km``.

    ``waypoints``: optional indices of the interior points to optimise (default: all of them),
    visited in that order. ``length_weight`` (1/km) adds that weight times the path length to J.
    ``search``: "nearest" (the paper's section 2.4.3) or "global" (see the module doc; the scan
    reaches ``scan_margin_km`` about the neighbours' segment on a grid of ``scan_step_km``, at
    most ``scan_max_n`` points per axis; defaults from :func:`default_scan_km`).

    A waypoint on a threat's centre, on the line between its neighbours, sits where the gradient
    vanishes (both segments pass the centre: J = 2 ln 10): the nearest-minimum step cannot move
    it, the global scan does.

    >>> f = ThreatField.from_arrays([[50.0, 50.0]], [10.0], [0.9])
    >>> P0 = [[0.0, 50.0], [50.0, 50.0], [100.0, 50.0]]
    >>> round(vvco(P0, f, [0, 0], [100, 100], search="nearest").cost, 3)
    4.605
    >>> r = vvco(P0, f, [0, 0], [100, 100], search="global")
    >>> r.cost < 0.01, bool(np.all(np.diff(r.history) <= 0))
    (True, True)
    """
    if search not in SEARCHES:
        raise PlanningError(f"search must be one of {SEARCHES}, got {search!r}")
    P = np.array(path_km, dtype=float).reshape(-1, 2)
    lo = np.asarray(lower_km, dtype=float)
    hi = np.asarray(upper_km, dtype=float)
    trust, margin, step = _defaults_km(field, lo, hi)
    trust = trust if trust_km is None else float(trust_km)
    margin = margin if scan_margin_km is None else float(scan_margin_km)
    step = step if scan_step_km is None else float(scan_step_km)
    if not (step > 0.0 and 0.0 <= margin < np.inf and scan_max_n >= 2):
        raise PlanningError(
            f"the scan needs scan_step_km > 0, a finite scan_margin_km >= 0 and scan_max_n >= 2, "
            f"got {step!r}, {margin!r}, {scan_max_n!r}"
        )
    order = (
        np.arange(1, len(P) - 1, dtype=np.int64)
        if waypoints is None
        else np.asarray(waypoints, dtype=np.int64).reshape(-1)
    )
    if len(order) and (order.min() < 1 or order.max() > len(P) - 2):
        raise PlanningError(f"waypoints must be interior indices 1 .. {len(P) - 2}, got {order.tolist()}")
    lam = float(length_weight)

    ptr, idx = candidate_pairs(P[:-1], P[1:], field, margin_km=trust)
    tx, ty = field.sites_km
    args = (tx, ty, field.kappa, field.pk_max, field.qcut)
    seg_J = _path_costs(P, *args, ptr, idx, bool(worst))
    history = [_total(P, seg_J, lam)]
    if len(order) == 0 or (len(field) == 0 and lam == 0.0):
        return VVCOResult(P, history[0], 0, tuple(history))
    interior = np.zeros(len(P), dtype=np.bool_)
    interior[order] = True
    to_scan = interior.copy()
    hist = np.empty(max_sweeps + 1)  # the local stage's history, as the compiled loop fills it
    while len(history) <= max_sweeps:
        # local sweeps (the paper's VVCO) until the gain is below the threshold
        before = anchor = P.copy()  # (anchor is replaced, never written, when the lists are rebuilt)
        dirty = interior.copy()
        while True:
            hist[len(history) - 1] = history[-1]  # (the stage starts from the last J)
            n_hist, rebuild = _local_stage(
                P, seg_J, dirty, interior, anchor, *args, ptr, idx, bool(worst), lam, lo[0], hi[0], lo[1], hi[1],
                trust, xtol_km, max_newton, order, rel_tol, hist, len(history), max_sweeps,
            )  # fmt: skip
            history.extend(hist[len(history) : n_hist].tolist())
            if not rebuild:
                break
            # rebuild the candidate lists about where the waypoints are now
            ptr, idx = candidate_pairs(P[:-1], P[1:], field, margin_km=trust)
            anchor = P.copy()
            dirty |= interior
        if search == "nearest" or len(field) == 0 or len(history) > max_sweeps:
            break
        # a waypoint's scan changes only when a neighbour has moved since its last one; moves
        # shorter than a quarter of the grid step (the local sweeps' polishing) are left out
        shifted = np.hypot(*(P - before).T) > 0.25 * step
        to_scan[1:-1] |= shifted[:-2] | shifted[2:]
        to_scan &= interior
        # global scan (section 2.4.2): each waypoint to the best position with its neighbours
        # fixed; odd and even waypoints in turn, so that no neighbour moves while a waypoint's
        # candidate list (built about its neighbours) is in use
        moved = 0
        for half in (order[order % 2 == 1], order[order % 2 == 0]):
            if not to_scan[half].any():
                continue
            sptr, sidx = candidate_pairs(P[:-2], P[2:], field, margin_km=margin + step)
            moved += _scan_sweep(
                P,
                seg_J,
                to_scan,
                *args,
                sptr,
                sidx,
                bool(worst),
                lam,
                lo[0],
                hi[0],
                lo[1],
                hi[1],
                margin,
                step,
                int(scan_max_n),
                xtol_km,
                half,
                rel_tol * max(1.0, history[-1]),
            )
        history.append(_total(P, seg_J, lam))
        if moved == 0:
            break
        ptr, idx = candidate_pairs(P[:-1], P[1:], field, margin_km=trust)
    return VVCOResult(P, history[-1], len(history) - 1, tuple(history))
