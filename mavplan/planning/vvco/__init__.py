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

import numba
import numpy as np

from ..options import SEARCHES
from ..survivability import ThreatField, _pair_cost, candidate_pairs



@numba.njit(cache=True)
def _end_terms(ax, ay, wx, wy, tx, ty, kappa, pk, qcut, idx, lo, hi, worst):
    """J of segment a -> w over candidates, with gradient (2) and Hessian (3: xx, xy, yy) in w."""
    ex = wx - ax
    ey = wy - ay
    L2 = ex * ex + ey * ey
    J = 0.0
    gx = 0.0
    gy = 0.0
    hxx = 0.0
    hxy = 0.0
    hyy = 0.0
    for m in range(lo, hi):
        j = idx[m]
        rx = tx[j] - ax
        ry = ty[j] - ay
        t = 0.0
        if L2 > 0.0:
            t = (rx * ex + ry * ey) / L2
        interior = 0.0 < t < 1.0
        if t <= 0.0:
            t = 0.0
        elif t >= 1.0:
            t = 1.0
        vx = rx - t * ex
        vy = ry - t * ey
        d2 = vx * vx + vy * vy
        k = kappa[j]
        q = k * d2
        if q > qcut[j]:
            continue
        if t == 0.0:
            # the closest point is a: J_j does not depend on w
            u = min(pk[j] * np.exp(-q), 1.0 - 1e-12)
            c = -np.log1p(-u)
            if worst:
                if c > J:
                    J, gx, gy, hxx, hxy, hyy = c, 0.0, 0.0, 0.0, 0.0, 0.0
            else:
                J += c
            continue
        u = pk[j] * np.exp(-q)
        if u > 1.0 - 1e-12:
            u = 1.0 - 1e-12
        c = -np.log1p(-u)
        dphi = -k * u / (1.0 - u)
        ddphi = k * k * u / ((1.0 - u) * (1.0 - u))
        # gradient of d2 in w and its Hessian
        g2x = -2.0 * t * vx
        g2y = -2.0 * t * vy
        if interior:
            sx = rx - 2.0 * t * ex
            sy = ry - 2.0 * t * ey
            h2xx = -2.0 * sx * sx / L2 + 2.0 * t * t
            h2xy = -2.0 * sx * sy / L2
            h2yy = -2.0 * sy * sy / L2 + 2.0 * t * t
        else:
            h2xx = 2.0
            h2xy = 0.0
            h2yy = 2.0
        pgx = dphi * g2x
        pgy = dphi * g2y
        pxx = ddphi * g2x * g2x + dphi * h2xx
        pxy = ddphi * g2x * g2y + dphi * h2xy
        pyy = ddphi * g2y * g2y + dphi * h2yy
        if worst:
            if c > J:
                J, gx, gy, hxx, hxy, hyy = c, pgx, pgy, pxx, pxy, pyy
        else:
            J += c
            gx += pgx
            gy += pgy
            hxx += pxx
            hxy += pxy
            hyy += pyy
    return J, gx, gy, hxx, hxy, hyy


@numba.njit(cache=True)
def _local_terms(ax, ay, wx, wy, bx, by, tx, ty, kappa, pk, qcut, idx, lo1, hi1, lo2, hi2, worst, lam):
    """Cost of the two segments a -> w -> b (plus the length term) with its gradient and Hessian
    in w: (f, c1, c2, gx, gy, hxx, hxy, hyy); c1, c2 the segments' own J."""
    # segment b -> w has the same closest approach as w -> b, so both are "ends at w"
    c1, g1x, g1y, h1xx, h1xy, h1yy = _end_terms(ax, ay, wx, wy, tx, ty, kappa, pk, qcut, idx, lo1, hi1, worst)
    c2, g2x, g2y, h2xx, h2xy, h2yy = _end_terms(bx, by, wx, wy, tx, ty, kappa, pk, qcut, idx, lo2, hi2, worst)
    f = c1 + c2
    gx = g1x + g2x
    gy = g1y + g2y
    hxx = h1xx + h2xx
    hxy = h1xy + h2xy
    hyy = h1yy + h2yy
    if lam > 0.0:
        for px, py in ((ax, ay), (bx, by)):
            dx = wx - px
            dy = wy - py
            L = np.hypot(dx, dy)
            f += lam * L
            if L > 1e-12:
                ux = dx / L
                uy = dy / L
                gx += lam * ux
                gy += lam * uy
                hxx += lam * (1.0 - ux * ux) / L
                hxy += lam * (-ux * uy) / L
                hyy += lam * (1.0 - uy * uy) / L
    return f, c1, c2, gx, gy, hxx, hxy, hyy


@numba.njit(cache=True)
def _solve_waypoint(ax, ay, wx0, wy0, bx, by, tx, ty, kappa, pk, qcut, idx, lo1, hi1, lo2, hi2,
                    worst, lam, xlo, xhi, ylo, yhi, ox0, oy0, trust, xtol, max_iter, ftol):
    """Move w (a and b fixed) towards the nearest local minimum of its two segments' cost,
    inside the box and the disc of radius ``trust`` about (ox0, oy0). Stops when a step is
    shorter than ``xtol`` or the Newton model predicts a decrease below ``ftol`` (converged), or
    after ``max_iter`` Newton steps (not converged: the sweep visits it again). Each trial point
    is evaluated once, with its derivatives, so an accepted step costs one evaluation."""
    wx = wx0
    wy = wy0
    f, c1, c2, rgx, rgy, rhxx, rhxy, rhyy = _local_terms(ax, ay, wx, wy, bx, by, tx, ty, kappa, pk, qcut,
                                                          idx, lo1, hi1, lo2, hi2, worst, lam)
    step_cap = trust
    converged = False
    for _ in range(max_iter):
        gx, gy, hxx, hxy, hyy = rgx, rgy, rhxx, rhxy, rhyy
        # projected Newton: a coordinate at a bound the descent direction pushes against is held
        fix_x = (wx <= xlo and gx > 0.0) or (wx >= xhi and gx < 0.0)
        fix_y = (wy <= ylo and gy > 0.0) or (wy >= yhi and gy < 0.0)
        if fix_x:
            gx = 0.0
            hxy = 0.0
            hxx = 1.0
        if fix_y:
            gy = 0.0
            hxy = 0.0
            hyy = 1.0
        gn = np.hypot(gx, gy)
        if gn < 1e-14:
            converged = True
            break
        # modified Newton: shift the Hessian to be positive definite
        tr = hxx + hyy
        det = hxx * hyy - hxy * hxy
        disc = np.sqrt(max(0.25 * tr * tr - det, 0.0))
        lmin = 0.5 * tr - disc
        lmax = 0.5 * tr + disc
        floor = 1e-6 * max(abs(lmax), gn, 1e-12)
        shift = 0.0
        if lmin < floor:
            shift = floor - lmin
        axx = hxx + shift
        ayy = hyy + shift
        d = axx * ayy - hxy * hxy
        sx = -(ayy * gx - hxy * gy) / d
        sy = -(axx * gy - hxy * gx) / d
        # on the trust circle, drop the outward part of the step
        ox = wx - ox0
        oy = wy - oy0
        on = np.hypot(ox, oy)
        if on >= trust * (1.0 - 1e-9) and on > 0.0:
            radial = (sx * ox + sy * oy) / on
            if radial > 0.0:
                sx -= radial * ox / on
                sy -= radial * oy / on
        sn = np.hypot(sx, sy)
        if sn < 1e-3 * xtol or -0.5 * (gx * sx + gy * sy) < ftol:
            converged = True
            break
        if sn > step_cap:
            sx *= step_cap / sn
            sy *= step_cap / sn
            sn = step_cap
        # backtracking line search on the projected point
        alpha = 1.0
        moved = False
        for _ls in range(10):
            nx = min(max(wx + alpha * sx, xlo), xhi)
            ny = min(max(wy + alpha * sy, ylo), yhi)
            # stay within the trust disc: the candidate threat lists hold there
            ox = nx - ox0
            oy = ny - oy0
            on = np.hypot(ox, oy)
            if on > trust:
                nx = ox0 + ox * trust / on
                ny = oy0 + oy * trust / on
            fn, n1, n2, ngx, ngy, nhxx, nhxy, nhyy = _local_terms(ax, ay, nx, ny, bx, by, tx, ty, kappa, pk,
                                                                  qcut, idx, lo1, hi1, lo2, hi2, worst, lam)
            dec = gx * (nx - wx) + gy * (ny - wy)
            if fn < f and fn <= f + 1e-4 * dec:
                moved = True
                break
            alpha *= 0.5
            if alpha * sn < 1e-3 * xtol or (nx == wx and ny == wy):
                break
        if not moved:
            converged = True
            break
        dxm = np.hypot(nx - wx, ny - wy)
        # the next step starts from about the scale this one succeeded at
        step_cap = min(trust, max(4.0 * alpha * sn, 10.0 * xtol))
        wx = nx
        wy = ny
        f, c1, c2 = fn, n1, n2
        rgx, rgy, rhxx, rhxy, rhyy = ngx, ngy, nhxx, nhxy, nhyy
        if dxm < xtol:
            converged = True
            break
    return wx, wy, f, c1, c2, converged


@numba.njit(cache=True)
def _waypoint_cost(P, seg_J, k, lam):
    """Cost of waypoint k's two segments as they stand: their J (seg_J) plus the length term."""
    f = seg_J[k - 1] + seg_J[k]
    if lam > 0.0:
        f += lam * (np.hypot(P[k, 0] - P[k - 1, 0], P[k, 1] - P[k - 1, 1])
                    + np.hypot(P[k + 1, 0] - P[k, 0], P[k + 1, 1] - P[k, 1]))
    return f


@numba.njit(cache=True)
def _sweep(P, seg_J, dirty, anchor, tx, ty, kappa, pk, qcut, ptr, idx, worst, lam, xlo, xhi, ylo, yhi,
           trust, xtol, max_iter, order, gain_tol):
    """One VVCO sweep over the interior waypoints in ``order``; P, seg_J and dirty updated in place.

    A waypoint is solved only when it is ``dirty``: a neighbour's move since its last solve
    lowered the cost by more than ``gain_tol`` (a solve from its own optimum with unchanged
    neighbours would return the same point). Each
    waypoint stays within ``trust`` of its ``anchor`` (where the candidate lists were built).
    Returns the number of waypoints moved.
    """
    moved = 0
    for k in order:
        if not dirty[k]:
            continue
        dirty[k] = False
        ax = P[k - 1, 0]
        ay = P[k - 1, 1]
        bx = P[k + 1, 0]
        by = P[k + 1, 1]
        wx0 = P[k, 0]
        wy0 = P[k, 1]
        f_old = _waypoint_cost(P, seg_J, k, lam)
        wx, wy, f, c1, c2, converged = _solve_waypoint(ax, ay, wx0, wy0, bx, by, tx, ty, kappa, pk, qcut, idx,
                                            ptr[k - 1], ptr[k], ptr[k], ptr[k + 1], worst, lam,
                                            xlo, xhi, ylo, yhi, anchor[k, 0], anchor[k, 1], trust,
                                            xtol, max_iter, 0.01 * gain_tol)
        if f < f_old:  # accept only improving moves: S never decreases
            P[k, 0] = wx
            P[k, 1] = wy
            seg_J[k - 1] = c1
            seg_J[k] = c2
            moved += 1
            if f_old - f > gain_tol:
                dirty[k - 1] = True
                dirty[k + 1] = True
                if not converged:
                    dirty[k] = True
    return moved


@numba.njit(cache=True)
def _capped_cost(ax, ay, bx, by, tx, ty, kappa, pk, qcut, idx, lo, hi, worst, f, cap):
    """``f`` plus the cost of segment a -> b over the candidates idx[lo:hi]; stops summing as
    soon as the total exceeds ``cap`` (every term is >= 0, so the rest cannot bring it back)."""
    J = 0.0
    for m in range(lo, hi):
        j = idx[m]
        c = _pair_cost(ax, ay, bx, by, tx[j], ty[j], kappa[j], pk[j], qcut[j])[0]
        if worst:
            J = max(J, c)
        else:
            J += c
        if f + J > cap:
            break
    return f + J


@numba.njit(cache=True)
def _two_segment_cost(ax, ay, wx, wy, bx, by, tx, ty, kappa, pk, qcut, idx, lo, hi, worst, lam, cap):
    """Cost of a -> w -> b over the candidates idx[lo:hi] (one list for both segments), with the
    length term; a value above ``cap`` is only known to be above it."""
    f = 0.0
    if lam > 0.0:
        f = lam * (np.hypot(wx - ax, wy - ay) + np.hypot(bx - wx, by - wy))
    if f > cap:
        return f
    f = _capped_cost(ax, ay, wx, wy, tx, ty, kappa, pk, qcut, idx, lo, hi, worst, f, cap)
    if f > cap:
        return f
    return _capped_cost(wx, wy, bx, by, tx, ty, kappa, pk, qcut, idx, lo, hi, worst, f, cap)


@numba.njit(cache=True)
def _scan_waypoint(ax, ay, bx, by, tx, ty, kappa, pk, qcut, idx, lo, hi, worst, lam,
                   xlo, xhi, ylo, yhi, margin, step, max_n, cap):
    """The best point below ``cap`` of a grid (spacing about ``step``, at most ``max_n`` per
    axis) over the points within ``margin`` of the segment a -> b and inside the box:
    (x, y, cost); cost inf when no point is below ``cap``."""
    x0 = max(min(ax, bx) - margin, xlo)
    x1 = min(max(ax, bx) + margin, xhi)
    y0 = max(min(ay, by) - margin, ylo)
    y1 = min(max(ay, by) + margin, yhi)
    # (counts in floats first: a tiny step must not overflow the integer)
    nx = int(min(float(max_n), np.ceil(max(x1 - x0, 0.0) / step) + 1.0))
    ny = int(min(float(max_n), np.ceil(max(y1 - y0, 0.0) / step) + 1.0))
    ex = bx - ax
    ey = by - ay
    L2 = ex * ex + ey * ey
    best_x = ax
    best_y = ay
    best = cap
    found = False
    for i in range(nx):
        gx = min(max(x0 + (x1 - x0) * i / max(nx - 1, 1), xlo), xhi)
        for j in range(ny):
            gy = min(max(y0 + (y1 - y0) * j / max(ny - 1, 1), ylo), yhi)
            t = 0.0
            if L2 > 0.0:
                t = min(1.0, max(0.0, ((gx - ax) * ex + (gy - ay) * ey) / L2))
            if np.hypot(gx - ax - t * ex, gy - ay - t * ey) > margin:
                continue
            f = _two_segment_cost(ax, ay, gx, gy, bx, by, tx, ty, kappa, pk, qcut, idx, lo, hi, worst,
                                  lam, best)
            if f < best:
                best = f
                best_x = gx
                best_y = gy
                found = True
    if not found:
        return best_x, best_y, np.inf
    return best_x, best_y, best


@numba.njit(cache=True)
def _scan_sweep(P, seg_J, todo, tx, ty, kappa, pk, qcut, ptr, idx, worst, lam, xlo, xhi, ylo, yhi,
                margin, step, max_n, xtol, order, gain_tol):
    """One global sweep: each waypoint k in ``order`` moves to the best point of its scan grid,
    polished to the local minimum nearest it, when that lowers the cost of its two segments by
    more than ``gain_tol``. Only waypoints marked in ``todo`` are scanned (the scan depends on the
    neighbours only); a move marks its neighbours. The candidates of waypoint k are
    idx[ptr[k-1]:ptr[k]], built for the segment P[k-1] -> P[k+1] widened by margin + step: they
    hold only while the neighbours stay put, so ``order`` must not hold two adjacent waypoints
    (the caller scans odd and even ones in turn, with lists rebuilt between). P, seg_J and todo
    updated in place; returns the number of waypoints moved."""
    moved = 0
    for k in order:
        if not todo[k]:
            continue
        todo[k] = False
        ax = P[k - 1, 0]
        ay = P[k - 1, 1]
        bx = P[k + 1, 0]
        by = P[k + 1, 1]
        lo = ptr[k - 1]
        hi = ptr[k]
        # the current cost from seg_J (exact): the neighbours' list need not cover where w is now
        f_old = _waypoint_cost(P, seg_J, k, lam)
        if f_old - lam * np.hypot(bx - ax, by - ay) <= gain_tol:
            continue  # no position can lower the cost by more than gain_tol
        gx, gy, f_grid = _scan_waypoint(ax, ay, bx, by, tx, ty, kappa, pk, qcut, idx, lo, hi, worst, lam,
                                        xlo, xhi, ylo, yhi, margin, step, max_n, f_old - gain_tol)
        if not f_grid < f_old - gain_tol:
            continue
        wx, wy, f, c1, c2, _ = _solve_waypoint(ax, ay, gx, gy, bx, by, tx, ty, kappa, pk, qcut, idx,
                                               lo, hi, lo, hi, worst, lam, xlo, xhi, ylo, yhi, gx, gy,
                                               step, xtol, 50, 0.0)
        if f < f_old - gain_tol:
            P[k, 0] = wx
            P[k, 1] = wy
            seg_J[k - 1] = c1
            seg_J[k] = c2
            moved += 1
            todo[k - 1] = True
            todo[k + 1] = True
    return moved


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
    span = float(np.max(np.asarray(upper_km) - np.asarray(lower_km)))
    if len(field) == 0:
        return span
    return float(min(span, 2.0 * field.sigma_km.max()))


def default_scan_km(field: ThreatField, lower_km, upper_km) -> tuple[float, float]:
    """The global scan's reach and grid step (km): five times the largest sigma (at most the
    area size) about the segment joining a waypoint's neighbours, in steps of twice the smallest
    sigma (a basin of the cost is about a sigma across)."""
    span = float(np.max(np.asarray(upper_km) - np.asarray(lower_km)))
    if len(field) == 0:
        return span, span
    return float(min(span, 5.0 * field.sigma_km.max())), float(min(span, 2.0 * field.sigma_km.min()))


def vvco(path_km, field: ThreatField, lower_km, upper_km, *, worst: bool = False,
         length_weight: float = 0.0, rel_tol: float = 1e-5, max_sweeps: int = 200,
         trust_km: float | None = None, xtol_km: float = 1e-6, max_newton: int = 3,
         waypoints=None, search: str = "nearest", scan_margin_km: float | None = None,
         scan_step_km: float | None = None, scan_max_n: int = 64) -> VVCOResult:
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
        raise ValueError(f"search must be one of {SEARCHES}, got {search!r}")
    P = np.array(path_km, dtype=float).reshape(-1, 2)
    lo = np.asarray(lower_km, dtype=float)
    hi = np.asarray(upper_km, dtype=float)
    trust = default_trust_km(field, lo, hi) if trust_km is None else float(trust_km)
    margin, step = default_scan_km(field, lo, hi)
    margin = margin if scan_margin_km is None else float(scan_margin_km)
    step = step if scan_step_km is None else float(scan_step_km)
    if not (step > 0.0 and 0.0 <= margin < np.inf and scan_max_n >= 2):
        raise ValueError(f"the scan needs scan_step_km > 0, a finite scan_margin_km >= 0 and scan_max_n >= 2, "
                         f"got {step!r}, {margin!r}, {scan_max_n!r}")
    order = (np.arange(1, len(P) - 1, dtype=np.int64) if waypoints is None
             else np.asarray(waypoints, dtype=np.int64).reshape(-1))
    if np.any((order < 1) | (order > len(P) - 2)):
        raise ValueError(f"waypoints must be interior indices 1 .. {len(P) - 2}, got {order.tolist()}")
    lam = float(length_weight)

    def total(seg_J):
        J = float(seg_J.sum())
        if lam:
            J += lam * float(np.hypot(*np.diff(P, axis=0).T).sum())
        return J

    ptr, idx = candidate_pairs(P[:-1], P[1:], field, margin_km=trust)
    seg_J = _seg_J(P, field, ptr, idx, worst)
    history = [total(seg_J)]
    if len(order) == 0 or (len(field) == 0 and lam == 0.0):
        return VVCOResult(P, history[0], 0, tuple(history))
    interior = np.zeros(len(P), dtype=np.bool_)
    interior[order] = True
    tx, ty = field.xy_km[:, 0].copy(), field.xy_km[:, 1].copy()
    args = (tx, ty, field.kappa, field.pk_max, field.qcut)
    to_scan = interior.copy()
    while len(history) <= max_sweeps:
        # local sweeps (the paper's VVCO) until the gain is below the threshold
        before = anchor = P.copy()  # (anchor is replaced, never written, when the lists are rebuilt)
        dirty = interior.copy()
        while len(history) <= max_sweeps:
            moved = _sweep(P, seg_J, dirty, anchor, *args, ptr, idx, bool(worst), lam, lo[0], hi[0], lo[1],
                           hi[1], trust, xtol_km, max_newton, order,
                           0.1 * rel_tol * max(1.0, history[-1]) / len(order))
            dirty &= interior
            J = total(seg_J)
            gain = history[-1] - J
            history.append(J)
            if moved == 0 or not dirty.any() or gain <= rel_tol * max(1.0, history[-2]):
                break
            if np.max(np.hypot(*(P - anchor).T)) > 0.5 * trust:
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
            moved += _scan_sweep(P, seg_J, to_scan, *args, sptr, sidx, bool(worst), lam, lo[0], hi[0], lo[1],
                                 hi[1], margin, step, int(scan_max_n), xtol_km, half,
                                 rel_tol * max(1.0, history[-1]))
        history.append(total(seg_J))
        if moved == 0:
            break
        ptr, idx = candidate_pairs(P[:-1], P[1:], field, margin_km=trust)
    return VVCOResult(P, history[-1], len(history) - 1, tuple(history))


def _seg_J(P, field, ptr, idx, worst):
    from ..survivability import segments_cost

    return segments_cost(P[:-1], P[1:], field, worst, pairs=(ptr, idx))[0].copy()
