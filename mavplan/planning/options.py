"""How a plan is made: :class:`PlanOptions` and the names it takes, with no planning imports
(the CLI builds its parsers from these without loading numba and scipy)."""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import PlanningError

#: Step 2's optimisers: VVCO (one waypoint at a time) or SLSQP on all waypoints at once.
METHODS = ("vvco", "simultaneous")
#: VVCO's waypoint step: the local minimum nearest the waypoint (the paper's section 2.4.3), or
#: that and then a scan for a better basin with the neighbours fixed (section 2.4.2).
SEARCHES = ("nearest", "global")
#: Pruning drops a waypoint when that raises J by less than this.
DEFAULT_PRUNE_TOL = 1e-3
#: Step 1 routes planned through by default: Dijkstra's alone (``--starts N`` plans N routes
#: round the threats through, the lowest J kept).
DEFAULT_STARTS = 1
#: Step 1 routes screened by default when there is no segment-graph route (roadmaps of over
#: mavplan.planning.segment_graph.MAX_NODES nodes, or ``segment_graph=False``; issue 12, the
#: basin trap): Dijkstra's and the next ones round the threats, plus the shortest route (the
#: paper's start); each gets a few sweeps of VVCO's first stage, and the best of the others is
#: planned through only when it is then within a margin of the routes planned through
#: (mavplan.planning.pipeline.SCREEN_MARGIN). With the segment-graph route, none are screened.
DEFAULT_SCREEN = 4
#: Basin hops on the default plan's final route (mavplan.planning.basin.basin_hop; issue 12):
#: on 210 paper-like fields 5 took the plan from 197 to 203 within 0.1 of the best of 50
#: restarts, at some 3 ms on paper-400km; 10 gave 203 and 15 gave 204.
DEFAULT_HOPS = 5


@dataclass(frozen=True)
class PlanOptions:
    """How to plan. ``edge_cost``: Dijkstra weights, "exposure" (default) or "length" (paper);
    ``length_weight``: 1/km times path length added to J (the paper's flight-time term, default 0);
    ``rel_tol``: VVCO stops when a sweep lowers J by less than rel_tol * max(1, J);
    ``search``: VVCO's per-waypoint step, "global" (default) or "nearest" (the paper's section
    2.4.3 exactly), see :mod:`mavplan.planning.vvco`; with pruning, the first VVCO runs "nearest" and the
    pruned route is polished with ``search`` (with ``method="simultaneous"``, VVCO polishes the
    pruned route when pruning removed waypoints); ``starts``: how many step 1 routes are planned
    through (:func:`mavplan.planning.roadmap.diverse_routes`; default 1); ``screen``: how many
    routes round the threats are screened (with the shortest route) for one more to plan through
    (default :data:`DEFAULT_SCREEN`, 1 with ``paper``: none); ``rescan``: drop-and-rescan moves on
    the final route (:func:`mavplan.planning.basin.drop_rescan`; default on, off with ``paper``).
    Screening and the moves apply to VVCO with pruning (the default pipeline) only.
    ``max_length_km``: the range limit (km): the most survivable route no longer than it
    (:func:`mavplan.planning.range_limit.plan_within`; None: no limit, or the scenario's).
    ``hops``: basin hops on the final route after the moves
    (:func:`mavplan.planning.basin.basin_hop`; default :data:`DEFAULT_HOPS`; resolved to 0
    where there are no moves: with ``paper``, without pruning, with SLSQP).
    ``segment_graph``: plan through the segment graph's route too
    (:mod:`mavplan.planning.segment_graph`: Dijkstra over straight joins between the roadmap's
    nodes priced by their exact J; default on, off with ``paper`` or the ``length`` edge cost).
    ``paper_start``: make ``--paper``'s plan too (the roadmap's shortest route, optimised by
    VVCO with this ``search`` on all its waypoints) and keep it when it ends lower, in the helper
    process when there is one (:mod:`mavplan.planning.paper_start`,
    :func:`mavplan.planning.beside.start_helper`; default on: the plan is never worse than
    ``--paper``, for some 13 ms more CPU on paper-400km; only where there are moves, as
    ``hops``, and not within a range limit, whose search makes its own plans). ``screen`` left
    None:
    :data:`DEFAULT_SCREEN` when there is no segment-graph route, else 1."""

    method: str = "vvco"
    paper: bool = False
    edge_cost: str | None = None
    prune: bool | None = None
    length_weight: float = 0.0
    rel_tol: float = 1e-5
    prune_tol: float = DEFAULT_PRUNE_TOL
    slsqp_jac: bool | str = True
    search: str = "global"
    starts: int | None = None
    screen: int | None = None
    rescan: bool | None = None
    max_length_km: float | None = None
    segment_graph: bool | None = None
    hops: int | None = None
    paper_start: bool = True

    def resolved(self) -> PlanOptions:
        if self.method not in METHODS:
            raise PlanningError(f"method must be one of {METHODS}, got {self.method!r}")
        if self.search not in SEARCHES:
            raise PlanningError(f"search must be one of {SEARCHES}, got {self.search!r}")
        edge = self.edge_cost or ("length" if self.paper else "exposure")
        pr = (not self.paper) if self.prune is None else self.prune
        starts = DEFAULT_STARTS if self.starts is None else int(self.starts)
        if starts < 1:
            raise PlanningError(f"starts must be at least 1, got {self.starts!r}")
        if self.max_length_km is not None and not float(self.max_length_km) > 0.0:
            raise PlanningError(f"max_length_km must be a number > 0, got {self.max_length_km!r}")
        local = self.method == "vvco" and pr and not self.paper
        screen = (None if local else 1) if self.screen is None else int(self.screen)
        if screen is not None and screen < 1:
            raise PlanningError(f"screen must be at least 1, got {self.screen!r}")
        rescan = local if self.rescan is None else bool(self.rescan)
        hops = (DEFAULT_HOPS if local else 0) if self.hops is None else int(self.hops)
        if hops < 0:
            raise PlanningError(f"hops must be at least 0, got {self.hops!r}")
        paper_start = bool(self.paper_start)
        if not (rescan and self.method == "vvco"):
            hops, paper_start = 0, False  # they come with the moves: none where a plan makes none
        graph = (not self.paper) if self.segment_graph is None else bool(self.segment_graph)
        return PlanOptions(
            self.method,
            self.paper,
            edge,
            pr,
            self.length_weight,
            self.rel_tol,
            self.prune_tol,
            self.slsqp_jac,
            self.search,
            starts,
            screen,
            rescan,
            None if self.max_length_km is None else float(self.max_length_km),
            graph and edge == "exposure",
            hops,
            paper_start and edge == "exposure" and self.max_length_km is None,
        )
