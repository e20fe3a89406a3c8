"""Routes an aircraft can fly: the most survivable route no longer than a range limit, and the
survivability-length front.

Both search the length weight ``w`` (1/km) of the one objective J = -ln S + w * length_km
(:class:`~mavplan.planning.pipeline.RoutePlanner`): a larger ``w`` buys a shorter route with a
lower S. The plan is a Lagrangian relaxation of "maximise S subject to length <= limit":

1. plan with the options' weight (its basin hops left for the end); within the limit, that
   is the plan, after the hops (each route they take within the limit);
2. bracket: full plans at weights growing four-fold from a first guess (``J / length`` of the
   first plan, scaled by how much of its excess length must go) until one is within the limit,
   then bisection in log w (the length jumps where the route changes family: no interpolation);
3. follow the route just over the limit as the weight grows (VVCO warm-started from it): it
   often stays in a better family than Dijkstra's route at that weight;
4. every route over the limit is also drawn in to it (:func:`shrink_to`, same side of every
   threat), so that a detour too long for the range still gives one that goes round;
5. at the weight of the best route within the limit, a full plan from Dijkstra's route (its
   drop-and-rescan moves; the search's plans have the segment graph's routes alone, without
   moves), then the default plan's basin hops (:func:`~mavplan.planning.basin.basin_hop`) on
   the best route within, each route they take within the limit.

Every plan met is kept; the answer is the most survivable one within the limit, never one over
it. The straight line from start to goal is within any limit not below its length, so there is
always an answer; a limit below it is an error naming both numbers. Pure: arrays in, arrays out.
Units: km, 1/km.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..errors import PlanningError
from .pipeline import RoutePlanner
from .results import PlanResult, RouteEval

#: Bracketing stops at this weight (1/km): beyond it every route is the straight line.
MAX_WEIGHT = 1e3
#: The plans of a search (and the front's other weights) start from the segment graph's routes
#: alone (the graph prices length exactly at each weight), without Dijkstra's route and the
#: drop-and-rescan moves: the first plan has them; the search's many plans would cost 2x more
#: (on 30 fields the same: J within 0.1 of the 40-weight sweep on 30; with the graph's first
#: route alone 29).
SEARCH_PLAN = {"screen": 1, "rescan": False, "graph_only": True}


@dataclass(frozen=True)
class Tried:
    """One route of the search: its weight, length (km), S, whether it was a full plan, and
    whether it is another route drawn in to the limit (:func:`shrink_to`)."""

    length_weight: float
    length_km: float
    survivability: float
    full: bool
    shrunk: bool = False


def shrink_to(path_km, limit_km: float) -> np.ndarray:
    """``path_km`` drawn towards the straight line from its first to its last point until it is
    ``limit_km`` long: each waypoint moves to ``line + a * (waypoint - line)`` (its own point on
    the line, at the same fraction of the way), ``a`` in [0, 1] found by bisection (the length
    is convex in ``a``, smallest at the line). The route keeps its side of every threat, so a
    detour over the limit gives one within it that still goes round. A path within the limit is
    returned as it is.

    >>> shrink_to([[0, 0], [5, 5], [10, 0]], 12.0).round(3).tolist()
    [[0.0, 0.0], [5.0, 3.317], [10.0, 0.0]]
    """
    P = np.asarray(path_km, dtype=float)
    d = np.diff(P, axis=0)
    if np.hypot(d[:, 0], d[:, 1]).sum() <= limit_km or len(P) < 3:
        return P
    cum = np.concatenate([[0.0], np.cumsum(np.hypot(d[:, 0], d[:, 1]))])
    line = P[0] + (cum / cum[-1])[:, None] * (P[-1] - P[0])

    def length(a: float) -> float:
        q = np.diff(line + a * (P - line), axis=0)
        return float(np.hypot(q[:, 0], q[:, 1]).sum())

    lo, hi = 0.0, 1.0
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if length(mid) <= limit_km else (lo, mid)
    return line + lo * (P - line)


def _hopped(planner: RoutePlanner, result: PlanResult, w: float, limit: float) -> PlanResult:
    """``result`` (within ``limit``) after the options' basin hops at weight ``w``, every route
    they take within the limit."""
    path, hops = planner.hops_within(result.optimized.waypoints_km, w, limit)
    if not hops:
        return result
    return replace(result, optimized=RouteEval.of(path, planner.field, planner.worst, w), hops=hops)


def _eval(result: PlanResult) -> tuple[float, float]:
    return result.optimized.length_km, result.optimized.survivability


def plan_within(planner: RoutePlanner, max_length_km: float, *, name: str = "route", evaluations: int = 6):
    """The most survivable route of ``planner`` no longer than ``max_length_km`` (module doc).
    Returns ``(PlanResult, tried)``: the plan (its ``length_weight`` the weight that made it,
    ``length_limit_km`` the limit, ``refined`` the plans and refinements made) and every route of
    the search (:class:`Tried`)."""
    rm = planner.roadmap
    start, goal = rm.nodes_km[rm.start], rm.nodes_km[rm.goal]
    direct_km = float(np.hypot(*(goal - start)))
    limit = float(max_length_km)
    if not np.isfinite(limit) or limit < direct_km:
        raise PlanningError(
            f"max_length_km: {limit:g} km is shorter than the straight line from start to goal ({direct_km:.3f} km)"
        )
    tried: list[Tried] = []
    within: list = []  # (S, -order, weight, RouteEval, PlanResult or None) of the routes within the limit

    def note(w: float, path, result=None, full=False) -> float:
        ev = RouteEval.of(path, planner.field, planner.worst, w)
        tried.append(Tried(w, ev.length_km, ev.survivability, full))
        if ev.length_km <= limit:
            within.append((ev.survivability, -len(tried), w, ev, result))
        elif len(ev.waypoints_km) > 2:  # the same detour drawn in to the limit is within it
            sh = RouteEval.of(shrink_to(ev.waypoints_km, limit), planner.field, planner.worst, w)
            tried.append(Tried(w, sh.length_km, sh.survivability, False, True))
            if sh.length_km <= limit:
                within.append((sh.survivability, -len(tried), w, sh, None))
        return ev.length_km

    w0 = float(planner.opts.length_weight)
    # (the hops come last, within the limit; no --paper plan here, as in the options with a limit)
    r0 = planner.plan(w0, name=name, hops=0, paper_start=False)
    if r0.optimized.length_km <= limit:
        r0 = _hopped(planner, r0, w0, limit)
    if note(w0, r0.optimized.waypoints_km, r0, True) > limit:
        # (a) plans afresh (Dijkstra at the weight, VVCO, pruning): the bracket grows four-fold
        # until a route is within the limit, then bisection in log w (the length can jump where
        # the route changes family, so no interpolation)
        over = (w0, r0.optimized.waypoints_km)
        under = None
        # first guess: the weight at which the length term is as large as -ln S, scaled by how
        # much of the first route's excess length over the straight line must go
        L0, J0 = r0.optimized.length_km, -np.log(max(r0.optimized.survivability, 1e-300))
        share = (L0 - direct_km) / max(limit - direct_km, 1e-9 * L0)
        w = max(w0 * 4.0, 1e-6, J0 / max(L0, 1e-9) * min(share, 1e3))
        for _ in range(evaluations):
            r = planner.plan(w, name=name, **SEARCH_PLAN)
            L = note(w, r.optimized.waypoints_km, r)
            if L <= limit:
                under = w
                if L >= 0.99 * limit:
                    break
            else:
                over = (w, r.optimized.waypoints_km)
            if under is None:
                w *= 4.0
                if w > MAX_WEIGHT:
                    break
            else:
                w = float(np.sqrt(over[0] * under)) if over[0] > 0 else under / 4.0
        # (b) follow the route just over the limit as the weight grows (VVCO warm-started): it
        # often stays in a better family than Dijkstra's route at that weight
        if under is not None:
            w_lo, w_hi, path = over[0], under, over[1]
            for _ in range(3):
                w = float(np.sqrt(w_lo * w_hi)) if w_lo > 0 else w_hi / 4.0
                P = planner.refine(path, w)
                if note(w, P) <= limit:
                    w_hi = w
                else:
                    w_lo, path = w, P
        if within:  # (c) at the best route's weight, a full plan from Dijkstra's route with its moves
            # (on 200 random fields, seeds 7000-7199, J within 0.1 of the 40-weight sweep at 1.3x
            # on 200 instead of 199 and at 1.1x on 197 instead of 195, for some 7 ms; the
            # previous step, step 2 warm-started from the best route, finds no route this does not)
            _, _, w, ev, _ = max(within, key=lambda b: b[:2])
            r = planner.plan(w, name=name, hops=0, screen=1, segment_graph=False, paper_start=False)
            note(w, r.optimized.waypoints_km, r, True)
            # (d) the options' basin hops on the best route within, each route taken within
            _, _, w, ev, _ = max(within, key=lambda b: b[:2])
            path, hops = planner.hops_within(ev.waypoints_km, w, limit)
            if hops:
                note(w, path, replace(r, hops=hops))
        else:  # the straight line, within any limit not below it
            note(MAX_WEIGHT, np.vstack([start, goal]))
    _, _, w, ev, result = max(within, key=lambda b: b[:2])
    result = replace(result or r0, initial=r0.initial, optimized=ev)  # initial: step 1 at the options' weight
    made = sum(not t.shrunk for t in tried)
    return replace(result, length_weight=w, length_limit_km=limit, refined=made), tuple(tried)


def pareto_front(planner: RoutePlanner, n: int, *, name: str = "route") -> list[PlanResult]:
    """``n`` (>= 2) routes along the survivability-length front, shortest last: full plans at
    weights from the options' (the most survivable route) up to the first weight whose route is
    within 2 % of the straight line, spaced evenly in log weight; routes another one dominates
    (shorter and at least as survivable) are dropped. Each result carries its ``length_weight``."""
    if int(n) < 2:
        raise PlanningError(f"pareto: need at least 2 routes, got {n}")
    start, goal = planner.roadmap.nodes_km[planner.roadmap.start], planner.roadmap.nodes_km[planner.roadmap.goal]
    direct_km = float(np.hypot(*(goal - start)))
    w0 = float(planner.opts.length_weight)
    r0 = planner.plan(w0, name=name)
    L0, S0 = _eval(r0)
    w_max = max(w0, 1e-6, -np.log(max(S0, 1e-300)) / max(L0, 1e-9))
    while (
        w_max < MAX_WEIGHT
        and _eval(planner.plan(w_max, name=name, search="nearest", **SEARCH_PLAN))[0] > 1.02 * direct_km
    ):
        w_max *= 4.0
    w_min = max(w0, w_max * 1e-3)
    weights = np.geomspace(w_min, w_max, int(n) - 1)
    results = [replace(r0, length_weight=w0)]
    results += [replace(planner.plan(float(w), name=name, **SEARCH_PLAN), length_weight=float(w)) for w in weights]
    evals = [_eval(r) for r in results]
    keep = [
        i
        for i, (L, S) in enumerate(evals)
        if not any((L2 < L - 1e-9 and S2 >= S) or (L2 <= L and S2 > S + 1e-12) for L2, S2 in evals)
    ]
    keep.sort(key=lambda i: -evals[i][0])
    return [results[i] for i in keep]
