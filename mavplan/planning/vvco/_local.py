"""VVCO's local stage as one compiled loop (numba): sweeps of :func:`._newton._sweep` until a
sweep gains less than the threshold, J summed after each sweep as numpy sums it, so that the
stage makes the same moves and stops at the same sweep as a Python loop over the sweeps (some
60 us a call less: pruning and the basin escapes run VVCO on a window of a few waypoints some
thirty times a plan). Positions in km; see :mod:`._newton` for the array arguments.
"""

from __future__ import annotations

import numba
import numpy as np

from ..survivability import _segment_cost
from ._newton import _sweep

#: numpy's pairwise summation: blocks of at most this many terms are summed by 8 partial sums.
_PW_BLOCK = 128


@numba.njit(cache=True, nogil=True)
def _block_sum(a, lo, n):
    """numpy's sum of a block of at most :data:`_PW_BLOCK` terms a[lo:lo + n]: a plain loop
    below 8 terms, else 8 interleaved partial sums joined pairwise, then the remainder."""
    if n < 8:
        s = 0.0
        for i in range(lo, lo + n):
            s += a[i]
        return s
    r = np.empty(8)
    for j in range(8):
        r[j] = a[lo + j]
    i = 8
    while i < n - (n % 8):
        for j in range(8):
            r[j] += a[lo + i + j]
        i += 8
    s = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
    while i < n:
        s += a[lo + i]
        i += 1
    return s


@numba.njit(cache=True, nogil=True)
def _pairwise_sum(a, lo, n):
    """The sum of a[lo:lo + n] in numpy's order (its pairwise summation of a contiguous float64
    array: blocks of at most 128 terms, halved above that, the halves' sums added), so that a J
    summed here equals ``a.sum()`` to the bit. The halving runs on an explicit stack (numba's
    cached recursive functions crash when called from another compiled function)."""
    if n <= _PW_BLOCK:
        return _block_sum(a, lo, n)
    # tasks: (lo, n) to sum, or n == -1 to add the two sums last pushed (left + right)
    task_lo = np.empty(256, dtype=np.int64)
    task_n = np.empty(256, dtype=np.int64)
    sums = np.empty(128)
    nt = 1
    ns = 0
    task_lo[0] = lo
    task_n[0] = n
    while nt > 0:
        nt -= 1
        tl = task_lo[nt]
        tn = task_n[nt]
        if tn == -1:
            ns -= 1
            sums[ns - 1] = sums[ns - 1] + sums[ns]
        elif tn <= _PW_BLOCK:
            sums[ns] = _block_sum(a, tl, tn)
            ns += 1
        else:
            n2 = tn // 2
            n2 -= n2 % 8
            task_lo[nt] = 0
            task_n[nt] = -1
            task_lo[nt + 1] = tl + n2
            task_n[nt + 1] = tn - n2
            task_lo[nt + 2] = tl
            task_n[nt + 2] = n2
            nt += 3
    return sums[0]


@numba.njit(cache=True, nogil=True)
def _total(P, seg_J, lam):
    """The path's J: its segments' J plus ``lam`` times its length (km), summed as numpy does."""
    J = _pairwise_sum(seg_J, 0, seg_J.shape[0])
    if lam:
        n = P.shape[0] - 1
        L = np.empty(n)
        for k in range(n):
            L[k] = np.hypot(P[k + 1, 0] - P[k, 0], P[k + 1, 1] - P[k, 1])
        J += lam * _pairwise_sum(L, 0, n)
    return J


@numba.njit(cache=True, nogil=True)
def _path_costs(P, tx, ty, kappa, pk, qcut, ptr, idx, worst):
    """J of each segment of the path P over its candidates idx[ptr[k]:ptr[k + 1]]: the
    arithmetic of :func:`mavplan.planning.survivability.segments_cost` with pair lists, in one
    call from the path (a window's VVCO is mostly such set-up)."""
    n = P.shape[0] - 1
    J = np.empty(max(n, 0))
    for k in range(n):
        J[k] = _segment_cost(
            P[k, 0], P[k, 1], P[k + 1, 0], P[k + 1, 1], tx, ty, kappa, pk, qcut, idx, ptr[k], ptr[k + 1], worst
        )[0]
    return J


@numba.njit(cache=True, nogil=True)
def _local_stage(
    P, seg_J, dirty, interior, anchor, tx, ty, kappa, pk, qcut, ptr, idx, worst, lam, xlo, xhi, ylo, yhi, trust,
    xtol, max_iter, order, rel_tol, history, n_hist, max_sweeps,
):  # fmt: skip
    """Local sweeps (the paper's VVCO) from ``history[:n_hist]`` until a sweep moves nothing,
    leaves no waypoint to solve, or gains at most ``rel_tol * max(1, J)``, or the history holds
    ``max_sweeps`` + 1 values; each sweep's J appended to ``history``. Returns (n_hist, rebuild):
    ``rebuild`` when a waypoint has moved over half of ``trust`` from its ``anchor``, where the
    candidate lists were built; the caller then builds them again and calls once more."""
    n_order = order.shape[0]
    while n_hist <= max_sweeps:
        last = history[n_hist - 1]
        gain_tol = 0.1 * rel_tol * max(1.0, last) / n_order
        moved = _sweep(
            P, seg_J, dirty, anchor, tx, ty, kappa, pk, qcut, ptr, idx, worst, lam, xlo, xhi, ylo, yhi, trust,
            xtol, max_iter, order, gain_tol,
        )  # fmt: skip
        left = False
        for k in range(dirty.shape[0]):
            dirty[k] = dirty[k] and interior[k]
            left = left or dirty[k]
        J = _total(P, seg_J, lam)
        history[n_hist] = J
        n_hist += 1
        if moved == 0 or not left or last - J <= rel_tol * max(1.0, last):
            return n_hist, False
        far = 0.0
        for k in range(P.shape[0]):
            far = max(far, np.hypot(P[k, 0] - anchor[k, 0], P[k, 1] - anchor[k, 1]))
        if far > 0.5 * trust:
            return n_hist, True
    return n_hist, False
