"""VVCO's local kernels (numba): the cost of a waypoint's two segments with its analytic
gradient and Hessian, the projected Newton solve of one waypoint with its neighbours fixed
(the nearest local minimum, the paper's section 2.4.3), and one sweep over the waypoints.

Arrays in, arrays out; positions in km of the ENU plane. ``tx, ty, kappa, pk, qcut`` are the
threat field's arrays (:class:`mavplan.planning.survivability.ThreatField`), ``ptr, idx`` a
segment's candidate threats (CSR), ``lam`` the length weight (1/km).
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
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


@numba.njit(cache=True, nogil=True)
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


@numba.njit(cache=True, nogil=True)
def _solve_waypoint(
    ax,
    ay,
    wx0,
    wy0,
    bx,
    by,
    tx,
    ty,
    kappa,
    pk,
    qcut,
    idx,
    lo1,
    hi1,
    lo2,
    hi2,
    worst,
    lam,
    xlo,
    xhi,
    ylo,
    yhi,
    ox0,
    oy0,
    trust,
    xtol,
    max_iter,
    ftol,
):
    """Move w (a and b fixed) towards the nearest local minimum of its two segments' cost,
    inside the box and the disc of radius ``trust`` about (ox0, oy0). Stops when a step is
    shorter than ``xtol`` or the Newton model predicts a decrease below ``ftol`` (converged), or
    after ``max_iter`` Newton steps (not converged: the sweep visits it again). Each trial point
    is evaluated once, with its derivatives, so an accepted step costs one evaluation."""
    wx = wx0
    wy = wy0
    f, c1, c2, rgx, rgy, rhxx, rhxy, rhyy = _local_terms(
        ax, ay, wx, wy, bx, by, tx, ty, kappa, pk, qcut, idx, lo1, hi1, lo2, hi2, worst, lam
    )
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
        if d > 0.0:
            sx = -(ayy * gx - hxy * gy) / d
            sy = -(axx * gy - hxy * gx) / d
        else:
            # the shifted Hessian's determinant cancelled to 0 (or is not finite): a gradient
            # step scaled by the largest curvature (the line search below takes it or halves it)
            c = max(abs(lmax) + shift, floor)
            sx = -gx / c
            sy = -gy / c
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
            fn, n1, n2, ngx, ngy, nhxx, nhxy, nhyy = _local_terms(
                ax, ay, nx, ny, bx, by, tx, ty, kappa, pk, qcut, idx, lo1, hi1, lo2, hi2, worst, lam
            )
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


@numba.njit(cache=True, nogil=True)
def _waypoint_cost(P, seg_J, k, lam):
    """Cost of waypoint k's two segments as they stand: their J (seg_J) plus the length term."""
    f = seg_J[k - 1] + seg_J[k]
    if lam > 0.0:
        f += lam * (
            np.hypot(P[k, 0] - P[k - 1, 0], P[k, 1] - P[k - 1, 1])
            + np.hypot(P[k + 1, 0] - P[k, 0], P[k + 1, 1] - P[k, 1])
        )
    return f


@numba.njit(cache=True, nogil=True)
def _sweep(
    P,
    seg_J,
    dirty,
    anchor,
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
    trust,
    xtol,
    max_iter,
    order,
    gain_tol,
):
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
        wx, wy, f, c1, c2, converged = _solve_waypoint(
            ax,
            ay,
            wx0,
            wy0,
            bx,
            by,
            tx,
            ty,
            kappa,
            pk,
            qcut,
            idx,
            ptr[k - 1],
            ptr[k],
            ptr[k],
            ptr[k + 1],
            worst,
            lam,
            xlo,
            xhi,
            ylo,
            yhi,
            anchor[k, 0],
            anchor[k, 1],
            trust,
            xtol,
            max_iter,
            0.01 * gain_tol,
        )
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
