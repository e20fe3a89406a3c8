"""The baseline: every waypoint optimised at once with SLSQP (the paper's SQP, section 2.5).

Same objective as VVCO (J = -ln S plus the optional length term), same box bounds, the
start and goal fixed. ``jac=True`` gives SLSQP the analytic gradient; ``jac="2-point"``
lets it difference the objective numerically (the classic set-up). Units: km.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from .survivability import ThreatField, candidate_pairs, path_cost_grad


@dataclass(frozen=True)
class SimultaneousResult:
    path_km: np.ndarray
    cost: float
    iterations: int
    evaluations: int
    message: str


def simultaneous(
    path_km,
    field: ThreatField,
    lower_km,
    upper_km,
    *,
    worst: bool = False,
    length_weight: float = 0.0,
    jac: bool | str = True,
    ftol: float = 1e-9,
    max_iter: int = 1000,
) -> SimultaneousResult:
    """Optimise all interior waypoints of ``path_km`` ((n, 2) km) at once with SLSQP."""
    P0 = np.array(path_km, dtype=float).reshape(-1, 2)
    n = len(P0) - 2
    if n <= 0:
        J, _ = path_cost_grad(P0, field, worst, length_weight)
        return SimultaneousResult(P0, J, 0, 1, "no interior waypoints")
    lo = np.asarray(lower_km, dtype=float)
    hi = np.asarray(upper_km, dtype=float)
    span = float(np.max(hi - lo))
    state = {"pairs": None, "anchor": None}

    def full(x):
        P = P0.copy()
        P[1:-1] = x.reshape(n, 2)
        # candidate lists, rebuilt when the path has moved more than the margin
        if state["anchor"] is None or np.max(np.abs(P - state["anchor"])) > 0.25 * span:
            state["pairs"] = candidate_pairs(P[:-1], P[1:], field, margin_km=0.5 * span)
            state["anchor"] = P.copy()
        return P

    def fun_grad(x):
        J, G = path_cost_grad(full(x), field, worst, length_weight, pairs=state["pairs"])
        return J, G[1:-1].ravel()

    bounds = [(lo[k % 2], hi[k % 2]) for k in range(2 * n)]
    if jac is True:
        res = minimize(
            fun_grad,
            P0[1:-1].ravel(),
            jac=True,
            method="SLSQP",
            bounds=bounds,
            options={"ftol": ftol, "maxiter": max_iter},
        )
    else:
        res = minimize(
            lambda x: fun_grad(x)[0],
            P0[1:-1].ravel(),
            jac=jac,
            method="SLSQP",
            bounds=bounds,
            options={"ftol": ftol, "maxiter": max_iter},
        )
    P = full(res.x)
    J, _ = path_cost_grad(P, field, worst, length_weight)
    J0, _ = path_cost_grad(P0, field, worst, length_weight)
    if not J <= J0:  # SLSQP may end on a worse point; never report a worse path than the start
        P, J = P0, J0
    return SimultaneousResult(P, float(J), int(res.get("nit", 0)), int(res.get("nfev", 0)), str(res.message))
