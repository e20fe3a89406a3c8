"""The kernel of a drop-and-rescan move (numba): for each of a batch of moves, the best
position of one waypoint between two fixed neighbours a and b, scanned on VVCO's global grid
and polished to the local minimum nearest the best grid point (see
:func:`mavplan.planning.basin.drop_rescan`). Positions in km; the arrays are those of
:mod:`._newton` and :mod:`._scan`.
"""

from __future__ import annotations

import numba
import numpy as np

from ._newton import _solve_waypoint
from ._scan import _scan_waypoint


@numba.njit(cache=True, nogil=True)
def _rescan_batch(
    A, B, ptr, idx, caps, tx, ty, kappa, pk, qcut, worst, lam, xlo, xhi, ylo, yhi, margin, step, max_n, xtol
):
    """For move m: the best point w of the grid about the segment A[m] -> B[m] whose cost
    a -> w -> b (over the candidates idx[ptr[m]:ptr[m + 1]], built for that segment widened by
    margin + step) is below caps[m], polished; returns (W (M, 2), F (M,)), F[m] = inf when no
    point is below the cap."""
    M = A.shape[0]
    W = np.zeros((M, 2))
    F = np.full(M, np.inf)
    for m in range(M):
        ax = A[m, 0]
        ay = A[m, 1]
        bx = B[m, 0]
        by = B[m, 1]
        lo = ptr[m]
        hi = ptr[m + 1]
        gx, gy, fg = _scan_waypoint(
            ax, ay, bx, by, tx, ty, kappa, pk, qcut, idx, lo, hi, worst, lam, xlo, xhi, ylo, yhi, margin, step,
            max_n, caps[m],
        )  # fmt: skip
        if not fg < caps[m]:
            continue
        wx, wy, f, _, _, _ = _solve_waypoint(
            ax, ay, gx, gy, bx, by, tx, ty, kappa, pk, qcut, idx, lo, hi, lo, hi, worst, lam, xlo, xhi, ylo, yhi,
            gx, gy, step, xtol, 50, 0.0,
        )  # fmt: skip
        if f < fg:
            W[m, 0] = wx
            W[m, 1] = wy
            F[m] = f
        else:
            W[m, 0] = gx
            W[m, 1] = gy
            F[m] = fg
    return W, F
