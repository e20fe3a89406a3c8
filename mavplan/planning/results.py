"""What a plan returns: :class:`RouteEval` (a route with its survivability) and
:class:`PlanResult` (the plan, its initial route, its timing), the objects behind
``mavplan plan --json``. Pure data. Units: km.
"""

from __future__ import annotations

from dataclasses import dataclass
from dataclasses import field as dc_field

import numpy as np

from .polyline import length_km
from .roadmap import Roadmap
from .survivability import ThreatField, path_segment_costs


@dataclass(frozen=True)
class RouteEval:
    """A route (km, start and goal included) with its survivability, total and per segment."""

    waypoints_km: np.ndarray
    survivability: float
    segments: np.ndarray
    cost: float  # J = -ln S (plus the length term when its weight is set)

    @classmethod
    def of(cls, path_km, field: ThreatField, worst: bool, length_weight: float = 0.0) -> RouteEval:
        P = np.asarray(path_km, dtype=float).reshape(-1, 2)
        J = path_segment_costs(P, field, worst)
        S = float(J.sum())  # path_cost's sums, without evaluating the segments again
        cost = S + length_weight * length_km(P) if length_weight else S
        return cls(P, float(np.exp(-S)), np.exp(-J), cost)

    @property
    def length_km(self) -> float:
        return length_km(self.waypoints_km)

    def to_dict(self) -> dict:
        return {
            "waypoints_km": self.waypoints_km.tolist(),
            "survivability": self.survivability,
            "segments": self.segments.tolist(),
            "length_km": self.length_km,
        }


@dataclass(frozen=True)
class PlanResult:
    scenario: str
    method: str
    paper: bool
    initial: RouteEval
    optimized: RouteEval
    sweeps: int
    pruned: int
    timing_s: dict
    roadmap: Roadmap | None = None
    history: tuple = dc_field(default_factory=tuple)
    search: str = "global"  # VVCO's waypoint step (not in the JSON report)
    length_weight: float = 0.0  # the weight (1/km) of the length term the plan was made with
    length_limit_km: float | None = None  # the range limit it was planned within, if any
    starts: int = 1  # how many step 1 routes were tried (screened or planned through)
    refined: int = 1  # how many of them were planned through (step 2 and pruning)
    rescans: int = 0  # drop-and-rescan moves taken on the route kept
    hops: int = 0  # basin hops taken on it (mavplan.planning.basin.basin_hop)

    def to_dict(self) -> dict:
        """The report object of ``mavplan plan --json``."""
        return {
            "length_weight": self.length_weight,
            "length_limit_km": self.length_limit_km,
            "starts": self.starts,
            "refined": self.refined,
            "rescans": self.rescans,
            "hops": self.hops,
            "scenario": self.scenario,
            "method": self.method,
            "paper": self.paper,
            "initial": self.initial.to_dict(),
            "optimized": self.optimized.to_dict(),
            "sweeps": self.sweeps,
            "pruned": self.pruned,
            "timing_s": dict(self.timing_s),
        }
