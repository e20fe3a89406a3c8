"""The planning pipeline: roadmap (step 1) -> optimiser (step 2) -> pruning, timed.

Pure: a :class:`~mavplan.planning.scenario.Scenario` (or arrays) in, a :class:`PlanResult` out; no I/O.
Units: km in the scenario's local ENU frame.

>>> from mavplan.planning.scenario import scenario_from_dict
>>> s = scenario_from_dict({"origin": {"lat_deg": 36.0, "lon_deg": 127.0},
...     "area": {"x_km": [0, 30], "y_km": [0, 30]},
...     "route": {"start_km": [2, 2], "goal_km": [28, 28], "altitude_m": 500},
...     "threats": [{"x_km": 15, "y_km": 15, "sigma_km": 2}, {"x_km": 10, "y_km": 20, "sigma_km": 3}]})
>>> r = plan(s)
>>> r.optimized.survivability >= r.initial.survivability
True
"""

from __future__ import annotations

import time
from dataclasses import replace
from functools import cached_property

import numpy as np

from .basin import escape_hops, escape_rescan
from .beside import start_helper
from .options import DEFAULT_SCREEN, PlanOptions
from .paper_start import begin_paper_plan, pruned_and_polished
from .polyline import distinct, distinct_lowest
from .prune import prune
from .results import PlanResult, RouteEval
from .roadmap import EXPOSURE_LENGTH_WEIGHT, RouteGraph, build_roadmap, edge_costs, shortest_route
from .scenario import Scenario
from .segment_graph import MAX_NODES, SegmentGraph
from .simultaneous import simultaneous
from .survivability import ThreatField, path_cost
from .vvco import default_scan_km, vvco

#: VVCO sweeps a screened start gets (the whole first stage takes some 5-20): on 30 paper-like
#: fields the start chosen after 3 sweeps is the one chosen after the whole stage on 29.
SCREEN_SWEEPS = 3
#: The best screened start is planned through when its J after those sweeps is within this
#: fraction above the first stage of the routes planned through (on 60 paper-like fields, seeds
#: 0-29 and 1000-1029: a third of the fields plan one more start; 0 instead: 51 fields of 60
#: within 0.1 of the best of 50 restarts and one worse than --paper; 0.05: 53 and none).
SCREEN_MARGIN = 0.05
#: The segment graph's routes planned through (beside Dijkstra's), each with joins up to this
#: fraction of the graph's reach. On 150 paper-like fields (seeds 0-29, 1000-1029, 2000-2029,
#: 3000-3059) a second one with joins half as long took the default plan from 142 to 144 within
#: 0.1 of the best of 50 restarts, at 1.3x the time: the default has one.
SEGMENT_STARTS = (1.0,)
#: The segment graph's routes of a ``graph_only`` plan (a range limit's search): there the
#: second route, with shorter joins, took the search from 29 to 30 of 30 fields within 0.1 of
#: the 40-weight sweep (tools/bench_range.py).
GRAPH_ONLY_STARTS = (1.0, 0.5)


def warm_up(helper: bool = False, wait_s: float = 30.0) -> bool:
    """Load the compiled kernels (numba's on-disk cache) so that the first timed plan is not
    charged for it; about 0.2 s once per process. ``helper``: start the helper process too
    (:func:`~mavplan.planning.beside.start_helper`: ``--paper``'s plan on a second core, for a
    caller that plans more than once) and wait up to ``wait_s`` seconds for it (some 1-2 s):
    whether it is ready."""
    if helper:
        start_helper(0.0)  # (it loads its kernels while this process loads its own)
    f = ThreatField.from_arrays([[5.0, 5.0], [3.0, 7.0], [7.0, 2.0]], [1.0, 1.5, 2.0], [0.9, 0.5, 0.7])
    plan_route(f, (0.0, 0.0), (10.0, 10.0), (1.0, 1.0), (9.0, 9.0))
    plan_route(f, (0.0, 0.0), (10.0, 10.0), (1.0, 1.0), (9.0, 9.0), worst=True)
    return start_helper(wait_s) if helper else False


def plan(scenario: Scenario, options: PlanOptions | None = None, **kw) -> PlanResult:
    """Plan the scenario's route: Voronoi + Dijkstra, then VVCO (or SLSQP), then pruning; within
    the options' ``max_length_km`` if set, else the scenario's range limit
    (:attr:`~mavplan.planning.scenario.Route.length_limit_km`), if any."""
    opts = (options or PlanOptions(**kw)).resolved()
    if opts.max_length_km is None and scenario.route.length_limit_km is not None:
        opts = replace(opts, max_length_km=scenario.route.length_limit_km)
    field = ThreatField.from_scenario(scenario)
    return plan_route(
        field,
        scenario.area.lower_km,
        scenario.area.upper_km,
        scenario.route.start_km,
        scenario.route.goal_km,
        worst=scenario.aggregation == "worst",
        options=opts,
        name=scenario.name,
    )


def plan_route(
    field: ThreatField,
    lower_km,
    upper_km,
    start_km,
    goal_km,
    *,
    worst: bool = False,
    options: PlanOptions | None = None,
    name: str = "route",
) -> PlanResult:
    """The array-level pipeline (used by :func:`plan` and by replanning from a new start). With
    the options' ``max_length_km``, the most survivable route within it
    (:func:`~mavplan.planning.range_limit.plan_within`); its ``timing_s`` then covers the whole
    search."""
    t0 = time.perf_counter()
    planner = RoutePlanner(field, lower_km, upper_km, start_km, goal_km, worst=worst, options=options)
    if planner.opts.max_length_km is None:
        return planner.plan(name=name)
    from .range_limit import plan_within  # it builds on this module

    result, _ = plan_within(planner, planner.opts.max_length_km, name=name)
    total_s = time.perf_counter() - t0
    roadmap_s = planner.roadmap_s
    return replace(result, timing_s={"roadmap": roadmap_s, "optimize": total_s - roadmap_s, "total": total_s})


class RoutePlanner:
    """The pipeline for one threat field, area, start and goal. The roadmap and its edges'
    exposure are built once, so plans with other length weights (a range limit's search, the
    Pareto front) cost Dijkstra and step 2 only.

    The length weight ``w`` (1/km) is one objective from start to end, J = -ln S + w * length_km:
    Dijkstra's exposure edge cost (plus a 1e-5/km tie-breaker), VVCO, pruning and its polish."""

    def __init__(self, field: ThreatField, lower_km, upper_km, start_km, goal_km, *, worst=False, options=None):
        self.field, self.worst = field, bool(worst)
        self.opts = (options or PlanOptions()).resolved()
        self.lo = np.asarray(lower_km, dtype=float)
        self.hi = np.asarray(upper_km, dtype=float)
        t0 = time.perf_counter()
        self.roadmap = build_roadmap(field.xy_km, self.lo, self.hi, start_km, goal_km)
        rm = self.roadmap
        a, b = rm.nodes_km[rm.edges[:, 0]], rm.nodes_km[rm.edges[:, 1]]
        self.edge_length_km = np.hypot(*(b - a).T)
        # --paper's plan, begun at once (it needs the roadmap alone) for the first plan to take
        key = (float(self.opts.length_weight), self.opts.search)
        self._paper = (key, self._paper_start(*key)) if self.opts.paper_start else None
        exposure = self.opts.edge_cost == "exposure"
        self.edge_exposure = edge_costs(rm, field, "exposure", self.worst, length_weight=0.0) if exposure else None
        self.roadmap_s = time.perf_counter() - t0
        self._charged = False  # the roadmap's time is reported with the first plan
        # the segment graph (its route planned through beside Dijkstra's), built when first needed
        self._segments = None
        self.has_segment_graph = bool(self.opts.segment_graph) and len(rm.nodes_km) <= MAX_NODES  # (exposure only)

    def step1(self, length_weight: float) -> np.ndarray:
        """Dijkstra's route for this length weight (the paper's ``length`` cost ignores it)."""
        return shortest_route(self.roadmap, self._step1_weights(length_weight))

    def _step1_weights(self, length_weight: float) -> np.ndarray:
        if self.edge_exposure is None:
            return self.edge_length_km
        return self.edge_exposure + (length_weight + EXPOSURE_LENGTH_WEIGHT) * self.edge_length_km

    def refine(self, path_km, length_weight: float, search: str = "nearest") -> np.ndarray:
        """VVCO alone from ``path_km`` with ``length_weight``: a warm start, for following a
        route as the weight changes (no Dijkstra, no pruning)."""
        return vvco(path_km, self.field, self.lo, self.hi, worst=self.worst, length_weight=float(length_weight),
                    rel_tol=self.opts.rel_tol, search=search).path_km  # fmt: skip

    def _first_stage(self, initial_path, lam: float, max_sweeps: int = 200):
        """VVCO's first stage before pruning ("nearest"), at most ``max_sweeps`` sweeps (the
        screening of starts makes :data:`SCREEN_SWEEPS`)."""
        return vvco(initial_path, self.field, self.lo, self.hi, worst=self.worst, length_weight=lam,
                    rel_tol=self.opts.rel_tol, max_sweeps=max_sweeps)  # fmt: skip

    def _optimise(self, initial_path, lam: float, search: str, first_stage=None):
        """Step 2 and pruning from one step 1 route, before the pruned route's polish
        (:meth:`_polish`): (initial path, path, sweeps, history, pruning result or None).
        ``first_stage``: the result of :meth:`_first_stage` on it, when already made."""
        opts, field, worst, lo, hi = self.opts, self.field, self.worst, self.lo, self.hi
        if opts.method == "vvco":
            # with pruning to follow, the global scan runs on the pruned route only, a few waypoints
            # instead of some twenty (on paper-400km, scanning this first stage too took the plan
            # from 11 to 22 ms for a J lower by 0.004)
            first = "nearest" if opts.prune else search
            if first_stage is not None and first == "nearest":
                res = first_stage
            else:
                res = vvco(
                    initial_path, field, lo, hi, worst=worst, length_weight=lam, rel_tol=opts.rel_tol, search=first
                )
            path, sweeps, history = res.path_km, res.sweeps, res.history
        else:
            res = simultaneous(initial_path, field, lo, hi, worst=worst, length_weight=lam, jac=opts.slsqp_jac)
            path, sweeps, history = res.path_km, res.iterations, ()
        pr = None
        if opts.prune:
            pr = prune(path, field, lo, hi, worst=worst, length_weight=lam, tol=opts.prune_tol, rel_tol=opts.rel_tol)
        return initial_path, path, sweeps, history, pr

    def _polish(self, optimised, lam: float, search: str):
        """The pruned route of :meth:`_optimise` polished by VVCO with ``search`` (when pruning
        removed waypoints or the search is global), never worse than step 1's route: (path,
        sweeps, history, pruned)."""
        initial_path, path, sweeps, history, pr = optimised
        opts, field, worst, lo, hi = self.opts, self.field, self.worst, self.lo, self.hi
        pruned = 0
        if pr is not None and (pr.removed or (opts.method == "vvco" and search == "global")):
            polished = vvco(
                pr.path_km, field, lo, hi, worst=worst, length_weight=lam, rel_tol=opts.rel_tol, search=search
            )
            initial_cost = path_cost(initial_path, field, worst, lam)
            if polished.cost <= initial_cost:  # pruning never makes the plan worse than step 1
                path, pruned = polished.path_km, pr.removed
        return path, sweeps, history, pruned

    def segment_routes(self, length_weight: float, reaches=SEGMENT_STARTS) -> list:
        """The segment graph's routes for this length weight
        (:class:`~mavplan.planning.segment_graph.SegmentGraph`), one per entry of ``reaches``
        (fractions of the graph's join reach), repeats dropped; none when the plan has no graph."""
        if not self.has_segment_graph:
            return []
        if self._segments is None:
            self._segments = SegmentGraph(self.roadmap, self.field, self.lo, self.hi, self.worst)
        return distinct([self._segments.route(length_weight, reach=reach) for reach in reaches])

    def _starts(self, lam: float, screen: int | None, graph_only: bool = False, graph: bool = True) -> tuple[list, int]:
        """The step 1 routes of a plan and how many of them are planned through: the segment
        graph's route (when there is one), the first ``starts`` of Dijkstra's (Dijkstra's
        first), then the screened ones, then the shortest route. ``graph_only``: the segment
        graph's routes alone (Dijkstra's when there are none); ``graph=False``: none of them."""
        o = self.opts
        head = self.segment_routes(lam, GRAPH_ONLY_STARTS if graph_only else SEGMENT_STARTS) if graph else []
        if screen is None:
            screen = 1 if head else DEFAULT_SCREEN
        # (with the paper's length edge costs, Dijkstra's route alone, as before issue 12)
        k = max(o.starts, screen) if self.edge_exposure is not None else 1
        if graph_only and head:
            return head, len(head)  # (distinct already)
        if k == 1 or graph_only:
            routes = [self.step1(lam)]
        else:
            routes = self._route_graph.diverse_routes(self._step1_weights(lam), k)
            if screen > 1:
                routes.append(self.shortest_route())
        routes = distinct(head + routes)
        n_full = min(len(head) + (1 if graph_only else o.starts), len(routes))
        return routes, n_full

    def _paper_start(self, lam: float, search: str):
        """:func:`~mavplan.planning.paper_start.begin_paper_plan` for this plan."""
        kw = dict(worst=self.worst, length_weight=lam, rel_tol=self.opts.rel_tol, search=search)
        return begin_paper_plan(self.roadmap, self.edge_length_km, self.field, self.lo, self.hi, **kw)

    @cached_property
    def _route_graph(self) -> RouteGraph:
        """The roadmap's graph for several step 1 routes, built when first needed."""
        return RouteGraph(self.roadmap)

    def shortest_route(self) -> np.ndarray:
        """The roadmap's shortest route (km): the paper's step 1 (its ``length`` edge cost)."""
        return self.roadmap.nodes_km[self._route_graph.route_nodes(self.edge_length_km)]

    def plan(
        self,
        length_weight: float | None = None,
        name: str = "route",
        start_path_km=None,
        search: str | None = None,
        screen: int | None = None,
        rescan: bool | None = None,
        graph_only: bool = False,
        hops: int | None = None,
        paper_start: bool | None = None,
        segment_graph: bool = True,
    ) -> PlanResult:
        """One plan with ``length_weight`` (default: the options'); ``start_path_km``: step 2
        starts from that route instead of Dijkstra's (a warm start: no screening, no moves);
        ``search``, ``screen``, ``rescan``, ``hops``, ``paper_start``: instead of the options' (a
        range limit's search makes cheaper plans); ``graph_only``: only the segment graph's
        routes (Dijkstra's when there are none); ``segment_graph=False``: none of them.

        Without ``start_path_km``, the segment graph's route
        (:mod:`~mavplan.planning.segment_graph`, when the options have it and the roadmap is
        small enough) and the options' ``starts`` step 1 routes round the threats
        (:func:`~mavplan.planning.roadmap.diverse_routes`; the first is Dijkstra's) are planned
        through, and with ``screen`` > 1 the next ones and the shortest route are screened: each
        gets :data:`SCREEN_SWEEPS` sweeps of VVCO's first stage, and the one ending lowest is
        planned through too when it ends within :data:`SCREEN_MARGIN` of the lowest first stage of
        the others. A route whose pruned form runs within the global scan's grid step of a lower
        one's goes no further (its polish would end in the same basin). With ``rescan``, every
        route planned through then gets drop-and-rescan moves
        (:func:`~mavplan.planning.basin.drop_rescan`) and a polish, taken only when they lower J,
        and the lowest route gets the options' basin hops
        (:func:`~mavplan.planning.basin.basin_hop`) and a polish, taken likewise. With
        ``paper_start`` (and the moves) ``--paper``'s plan is made too (in the helper process
        if one runs, :mod:`~mavplan.planning.paper_start`) and kept, pruned and polished, when
        it ends lowest: never worse than ``--paper``. The lowest J is kept: not worse than
        Dijkstra's route alone but for a route left out beside a lower one (150 paper-like
        fields: worse on 1, by 0.003). In the result ``starts``: the step 1 routes tried;
        ``refined``: those planned through; ``rescans``, ``hops``: the moves and hops taken."""
        opts = self.opts
        search = opts.search if search is None else search
        lam = float(opts.length_weight if length_weight is None else length_weight)
        t0 = time.perf_counter()
        moves = (opts.rescan if rescan is None else rescan) and opts.method == "vvco" and start_path_km is None
        n_hops = opts.hops if hops is None else int(hops)
        paper = None
        if moves and not graph_only and (opts.paper_start if paper_start is None else paper_start):
            # --paper's plan, on a second core while the other routes are planned
            if self._paper is not None and self._paper[0] == (lam, search):
                paper, self._paper = self._paper[1], None
            else:
                paper = self._paper_start(lam, search)
        if start_path_km is not None:
            routes, n_full = [np.asarray(start_path_km, dtype=float)], 1
        else:
            screen = opts.screen if screen is None else int(screen)
            routes, n_full = self._starts(lam, screen, graph_only, segment_graph)
        t1 = time.perf_counter()
        screened = opts.method == "vvco" and opts.prune and len(routes) > n_full
        firsts = [None] * len(routes)
        chosen = list(range(n_full))
        if screened:
            # the routes planned through get the whole first stage, the others SCREEN_SWEEPS
            # sweeps of it; the best of those is planned through (its first stage finished from
            # where the screening left it) when it is already within SCREEN_MARGIN of their J
            firsts = [
                self._first_stage(P, lam, 200 if i < n_full else SCREEN_SWEEPS) for i, P in enumerate(routes)
            ]  # fmt: skip
            alt = min(range(n_full, len(routes)), key=lambda i: (firsts[i].cost, i))
            if firsts[alt].cost <= (1.0 + SCREEN_MARGIN) * min(firsts[i].cost for i in chosen):
                chosen.append(alt)
                firsts[alt] = self._first_stage(firsts[alt].path_km, lam)
        tries = {}
        optimised = {i: self._optimise(routes[i], lam, search, firsts[i]) for i in chosen}
        if len(chosen) > 1 and opts.prune and opts.method == "vvco":
            # a route whose pruned form runs beside a lower one's (within the global scan's grid
            # step) is planned no further: its polish would find the same route
            step = default_scan_km(self.field, self.lo, self.hi)[1]
            prs = {i: optimised[i][4] for i in chosen}
            chosen = distinct_lowest({i: prs[i].path_km for i in chosen}, {i: prs[i].cost for i in chosen}, step)
        for i in chosen:
            path, sweeps, history, pruned = self._polish(optimised[i], lam, search)
            cost = path_cost(path, self.field, self.worst, lam)
            n_moves = 0
            if moves:  # on every route planned through: a route behind before the moves can win
                path, n_moves, cost = escape_rescan(path, cost, **self._escape_args(lam, search))
            tries[i] = (cost, path, sweeps, history, pruned, n_moves)
        best = min(chosen, key=lambda i: (tries[i][0], i))
        cost, path, sweeps, history, pruned, rescans = tries[best]
        hops = 0
        if moves and n_hops:
            path, hops, cost = escape_hops(
                path, cost, hops=n_hops, prune_tol=opts.prune_tol, **self._escape_args(lam, search)
            )
        initial_path = routes[best]
        path0, extra = (None, None) if paper is None else paper.result()
        if extra is not None:  # --paper's plan, kept when lower than the others after their moves and hops
            routes.append(path0)
            chosen.append(len(routes) - 1)
            if extra[0] < cost:  # (then pruned and polished as the others were, when that is lower)
                (cost, path, sweeps, history, _), rescans, hops, initial_path = extra, 0, 0, path0
                cost, path, pruned = pruned_and_polished(
                    path, cost, prune_tol=opts.prune_tol, **self._escape_args(lam, search)
                )
        t2 = time.perf_counter()
        roadmap_s = 0.0 if self._charged else self.roadmap_s
        self._charged = True
        step1_s = roadmap_s + (t1 - t0)
        return PlanResult(
            scenario=name,
            method=opts.method,
            paper=opts.paper,
            initial=RouteEval.of(initial_path, self.field, self.worst, lam),
            optimized=RouteEval.of(path, self.field, self.worst, lam),
            sweeps=int(sweeps),
            pruned=int(pruned),
            timing_s={"roadmap": step1_s, "optimize": t2 - t1, "total": step1_s + (t2 - t1)},
            roadmap=self.roadmap,
            history=tuple(history),
            search=search,
            length_weight=lam,
            starts=len(routes),
            refined=len(chosen),
            rescans=rescans,
            hops=hops,
        )

    def hops_within(self, path_km, length_weight: float, max_length_km: float):
        """The options' basin hops on ``path_km`` at ``length_weight``, every route taken no
        longer than ``max_length_km`` (a range limit's search): (path, hops taken)."""
        o, lam = self.opts, float(length_weight)
        if not o.hops:
            return path_km, 0
        cost = path_cost(path_km, self.field, self.worst, lam)
        path, hops, _ = escape_hops(
            path_km, cost, hops=o.hops, prune_tol=o.prune_tol, max_length_km=max_length_km,
            **self._escape_args(lam, o.search),
        )  # fmt: skip
        return path, hops

    def _escape_args(self, lam: float, search: str) -> dict:
        """The arguments of :mod:`~mavplan.planning.basin`'s escapes for this plan."""
        return dict(
            field=self.field, lower_km=self.lo, upper_km=self.hi, worst=self.worst, length_weight=lam,
            rel_tol=self.opts.rel_tol, search=search,
        )  # fmt: skip
