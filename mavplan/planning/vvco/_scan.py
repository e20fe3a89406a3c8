"""VVCO's global scan kernels (numba): a waypoint's two-segment cost on a grid about the
segment joining its neighbours, with early exit once a partial sum exceeds the best so far,
and one scan sweep over the waypoints (the paper's section 2.4.2: *the* best position with the
neighbours fixed). Positions in km; see :mod:`._newton` for the array arguments.
"""

from __future__ import annotations

import numba
import numpy as np

from ._newton import _solve_waypoint, _waypoint_cost


@numba.njit(cache=True, nogil=True)
def _capped_cost(ax, ay, bx, by, cx, cy, ck, cp, cq, worst, f, cap):
    """``f`` plus the cost of segment a -> b over the candidates gathered in cx .. cq (their
    sites, kappa, pk_max and qcut, contiguous); stops summing as soon as the total exceeds
    ``cap`` (every term is >= 0, so the rest cannot bring it back): (total, the candidate whose
    term took it over, or -1). The arithmetic of
    survivability's ``_pair_cost``, to the bit, with the segment's terms out of the loop (written
    out: on shared compiled helpers the plans took 1.04-1.10x as long, tools/bench_ab.py)."""
    ex = bx - ax
    ey = by - ay
    L2 = ex * ex + ey * ey
    J = 0.0
    for m in range(cx.shape[0]):
        rx = cx[m] - ax
        ry = cy[m] - ay
        t = 0.0
        if L2 > 0.0:
            t = (rx * ex + ry * ey) / L2
            if t < 0.0:
                t = 0.0
            elif t > 1.0:
                t = 1.0
        vx = rx - t * ex
        vy = ry - t * ey
        q = ck[m] * (vx * vx + vy * vy)
        if q > cq[m]:
            continue
        u = cp[m] * np.exp(-q)
        if u > 1.0 - 1e-12:
            u = 1.0 - 1e-12
        c = -np.log1p(-u)
        if worst:
            J = max(J, c)
        else:
            J += c
        if f + J > cap:
            return f + J, m
    return f + J, -1


@numba.njit(cache=True, nogil=True)
def _two_segment_cost(ax, ay, wx, wy, bx, by, cx, cy, ck, cp, cq, worst, lam, cap):
    """Cost of a -> w -> b over the gathered candidates (one list for both segments), with the
    length term; a value above ``cap`` is only known to be above it: (cost, the candidate whose
    term took it over ``cap``, or -1)."""
    f = 0.0
    if lam > 0.0:
        f = lam * (np.hypot(wx - ax, wy - ay) + np.hypot(bx - wx, by - wy))
    if f > cap:
        return f, -1
    f, m = _capped_cost(ax, ay, wx, wy, cx, cy, ck, cp, cq, worst, f, cap)
    if f > cap:
        return f, m
    return _capped_cost(wx, wy, bx, by, cx, cy, ck, cp, cq, worst, f, cap)


@numba.njit(cache=True, nogil=True)
def _point_bound(ax, ay, wx, wy, bx, by, cx, cy, ck, cp, cq, m, lam):
    """A lower bound of the cost of a -> w -> b: the length term and twice candidate m's term at
    w itself (both segments pass w, so their closest approach to it is no farther, and its
    term in each, summed or the worst, is no smaller)."""
    f = 0.0
    if lam > 0.0:
        f = lam * (np.hypot(wx - ax, wy - ay) + np.hypot(bx - wx, by - wy))
    dx = cx[m] - wx
    dy = cy[m] - wy
    q = ck[m] * (dx * dx + dy * dy)
    if q > cq[m]:
        return f
    u = cp[m] * np.exp(-q)
    if u > 1.0 - 1e-12:
        u = 1.0 - 1e-12
    return f + 2.0 * -np.log1p(-u)


@numba.njit(cache=True, nogil=True)
def _gathered(tx, ty, kappa, pk, qcut, idx, lo, order):
    """The candidates idx[lo + order[m]] as contiguous arrays (sites, kappa, pk_max, qcut)."""
    n = order.shape[0]
    cx = np.empty(n)
    cy = np.empty(n)
    ck = np.empty(n)
    cp = np.empty(n)
    cq = np.empty(n)
    for m in range(n):
        j = idx[lo + order[m]]
        cx[m] = tx[j]
        cy[m] = ty[j]
        ck[m] = kappa[j]
        cp[m] = pk[j]
        cq[m] = qcut[j]
    return cx, cy, ck, cp, cq


@numba.njit(cache=True, nogil=True)
def _scan_waypoint(
    ax, ay, bx, by, tx, ty, kappa, pk, qcut, idx, lo, hi, worst, lam, xlo, xhi, ylo, yhi, margin, step, max_n, cap
):
    """The best point below ``cap`` of a grid (spacing about ``step``, at most ``max_n`` per
    axis) over the points within ``margin`` of the segment a -> b and inside the box:
    (x, y, cost); cost inf when no point is below ``cap``. The candidates idx[lo:hi] are
    gathered once, contiguous, for all the grid's points. A point is costed in index order (the
    sums of the other kernels) only once it is below the best in a costliest-first order: the
    same points and costs (but for ties to the last bit), at half the terms a point. Before
    that, a point is skipped when the threat whose term took the last point over the best
    bounds it over the best too (:func:`_point_bound`): the same points again, and --paper's
    VVCO in 0.84-0.91x the time."""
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
    # the candidates in index order (exact sums), and again likeliest-to-cost-most first (the
    # early exit's sums): by kappa d^2 - ln pk about the segment a -> b, the grid's middle
    n = hi - lo
    key = np.empty(n)
    for m in range(n):
        j = idx[lo + m]
        rx = tx[j] - ax
        ry = ty[j] - ay
        t = 0.0
        if L2 > 0.0:
            t = min(1.0, max(0.0, (rx * ex + ry * ey) / L2))
        vx = rx - t * ex
        vy = ry - t * ey
        key[m] = kappa[j] * (vx * vx + vy * vy) - np.log(max(pk[j], 1e-300))
    cx, cy, ck, cp, cq = _gathered(tx, ty, kappa, pk, qcut, idx, lo, np.arange(n))
    ox, oy, ok, op, oq = _gathered(tx, ty, kappa, pk, qcut, idx, lo, np.argsort(key))
    best_x = ax
    best_y = ay
    best = cap
    found = False
    hint = -1  # the candidate whose term took the last point over the best
    for i in range(nx):
        gx = min(max(x0 + (x1 - x0) * i / max(nx - 1, 1), xlo), xhi)
        for j in range(ny):
            gy = min(max(y0 + (y1 - y0) * j / max(ny - 1, 1), ylo), yhi)
            t = 0.0
            if L2 > 0.0:
                t = min(1.0, max(0.0, ((gx - ax) * ex + (gy - ay) * ey) / L2))
            if np.hypot(gx - ax - t * ex, gy - ay - t * ey) > margin:
                continue
            # most points are above the best: the last point's deciding threat at the point
            # itself (a bound from below, with a margin for rounding), then the big terms first
            # find that after a few
            if hint >= 0 and _point_bound(ax, ay, gx, gy, bx, by, ox, oy, ok, op, oq, hint, lam) > best * (1.0 + 1e-9):
                continue
            f, m = _two_segment_cost(ax, ay, gx, gy, bx, by, ox, oy, ok, op, oq, worst, lam, best)
            if not f < best:
                if m >= 0:
                    hint = m
                continue
            # below it (in that order's rounding): the cost summed in index order, as ever
            f, _ = _two_segment_cost(ax, ay, gx, gy, bx, by, cx, cy, ck, cp, cq, worst, lam, best)
            if f < best:
                best = f
                best_x = gx
                best_y = gy
                found = True
    if not found:
        return best_x, best_y, np.inf
    return best_x, best_y, best


@numba.njit(cache=True, nogil=True)
def _scan_sweep(
    P,
    seg_J,
    todo,
    tx,
    ty,
    kappa,
    pk,
    qcut,
    ptr,
    idx,
    worst,
    lam,
    xlo,
    xhi,
    ylo,
    yhi,
    margin,
    step,
    max_n,
    xtol,
    order,
    gain_tol,
):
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
        gx, gy, f_grid = _scan_waypoint(
            ax,
            ay,
            bx,
            by,
            tx,
            ty,
            kappa,
            pk,
            qcut,
            idx,
            lo,
            hi,
            worst,
            lam,
            xlo,
            xhi,
            ylo,
            yhi,
            margin,
            step,
            max_n,
            f_old - gain_tol,
        )
        if not f_grid < f_old - gain_tol:
            continue
        wx, wy, f, c1, c2, _ = _solve_waypoint(
            ax,
            ay,
            gx,
            gy,
            bx,
            by,
            tx,
            ty,
            kappa,
            pk,
            qcut,
            idx,
            lo,
            hi,
            lo,
            hi,
            worst,
            lam,
            xlo,
            xhi,
            ylo,
            yhi,
            gx,
            gy,
            step,
            xtol,
            50,
            0.0,
        )
        if f < f_old - gain_tol:
            P[k, 0] = wx
            P[k, 1] = wy
            seg_J[k - 1] = c1
            seg_J[k] = c2
            moved += 1
            todo[k - 1] = True
            todo[k + 1] = True
    return moved
