"""The flown track: the vehicle's reported positions, in order, and its survivability.

Positions come from GLOBAL_POSITION_INT (WGS84 degE7). A waypoint the vehicle reports reached
(MISSION_ITEM_REACHED) is added at its own position, so a track sampled coarsely at high time
acceleration still turns where the vehicle turned. The report may come after a position already
past the corner (the vehicle sends the two independently, and at x1000 one sample is hundreds of
metres), so the corner goes where it adds the least length among the last few samples, not
blindly at the end: appended, it would make the track turn back and count the threats near that
spike again. The goal ends the track the same way (:meth:`Track.end_at`). Memory is bounded: past ``max_points`` the
track keeps every other point of its older half (the survivability of a straight stretch does
not depend on how many points lie on it).
"""

from __future__ import annotations

import numpy as np

from ..geo import enu_km_to_geodetic, geodetic_to_enu_km
from ..planning.survivability import ThreatField, path_survivability


class Track:
    """Positions (lat_deg, lon_deg) in the order flown; ``min_step_deg`` drops repeats."""

    def __init__(self, max_points: int = 200_000, min_step_deg: float = 1e-7):
        self.max_points = int(max_points)
        self.min_step_deg = float(min_step_deg)
        self._pts: list[tuple[float, float]] = []

    def add(self, lat_deg: float, lon_deg: float) -> None:
        if self._pts:
            la, lo = self._pts[-1]
            if abs(la - lat_deg) < self.min_step_deg and abs(lo - lon_deg) < self.min_step_deg:
                return
        self._pts.append((float(lat_deg), float(lon_deg)))
        if len(self._pts) > self.max_points:
            half = len(self._pts) // 2
            self._pts[:half] = self._pts[:half:2]

    def add_corner(self, lat_deg: float, lon_deg: float, lookback: int = 4) -> None:
        """Add a reached waypoint where it adds the least length to the track among the last
        ``lookback`` gaps (the end included)."""
        self._pts.insert(self._corner_at(lat_deg, lon_deg, lookback), (float(lat_deg), float(lon_deg)))

    def end_at(self, lat_deg: float, lon_deg: float, lookback: int = 64) -> None:
        """End the track at the goal: placed as :meth:`add_corner` does, with what comes after it
        (the vehicle flying on towards its final action) dropped."""
        i = self._corner_at(lat_deg, lon_deg, lookback)
        self._pts[i:] = [(float(lat_deg), float(lon_deg))]

    def _corner_at(self, lat_deg: float, lon_deg: float, lookback: int) -> int:
        n = len(self._pts)
        if n < 2:
            return n
        a = np.asarray(self._pts[max(0, n - lookback - 1) :], dtype=float)
        k = np.cos(np.radians(lat_deg))  # local scale of longitude; lengths compared, not measured
        xy = np.column_stack([a[:, 1] * k, a[:, 0]])
        c = np.array([lon_deg * k, lat_deg])
        d = np.hypot(*(xy - c).T)  # corner to each point
        seg = np.hypot(*np.diff(xy, axis=0).T)
        added = np.r_[d[:-1] + d[1:] - seg, d[-1]]  # inserted in each gap, or appended
        return n - len(a) + 1 + int(np.argmin(added))

    def __len__(self) -> int:
        return len(self._pts)

    def km(self, origin) -> np.ndarray:
        """The track as (N, 2) km in the ENU frame of ``origin``."""
        if not self._pts:
            return np.zeros((0, 2))
        a = np.asarray(self._pts, dtype=float)
        e, n = geodetic_to_enu_km(a[:, 0], a[:, 1], origin)
        return np.column_stack([np.atleast_1d(e), np.atleast_1d(n)])


def simplify_km(track_km: np.ndarray, tol_km: float) -> np.ndarray:
    """The track reduced to its straight legs: Douglas-Peucker with tolerance ``tol_km``
    (every dropped point lies within ``tol_km`` of the leg that replaces it)."""
    P = np.asarray(track_km, dtype=float)
    if len(P) < 3:
        return P
    keep = np.zeros(len(P), dtype=bool)
    keep[[0, -1]] = True
    stack = [(0, len(P) - 1)]
    while stack:
        i, j = stack.pop()
        if j <= i + 1:
            continue
        a, b = P[i], P[j]
        ab = b - a
        L2 = float(ab @ ab)
        q = P[i + 1 : j] - a
        if L2 == 0.0:
            d = np.hypot(q[:, 0], q[:, 1])
        else:
            t = np.clip(q @ ab / L2, 0.0, 1.0)
            r = q - t[:, None] * ab
            d = np.hypot(r[:, 0], r[:, 1])
        k = int(np.argmax(d))
        if d[k] > tol_km:
            m = i + 1 + k
            keep[m] = True
            stack += [(i, m), (m, j)]
    return P[keep]


def flown_km(track: Track, origin, goal_km=None) -> np.ndarray:
    """The flown track in ENU km of ``origin``; with ``goal_km`` (the goal was reached) ended at
    the goal (:meth:`Track.end_at`)."""
    if goal_km is not None and len(track):
        lat, lon = enu_km_to_geodetic(float(goal_km[0]), float(goal_km[1]), origin)
        track.end_at(float(lat), float(lon))
    return track.km(origin)


def track_survivability(track_km: np.ndarray, field: ThreatField, worst: bool = False, tol_km: float = 0.1) -> float:
    """S of a flown track (eq. 4) over its straight legs (:func:`simplify_km`): the model's
    survivability is per leg, each threat counted once at its closest approach to the leg, so
    a leg sampled into n pieces would count it n times. 1.0 for fewer than two points."""
    if len(track_km) < 2:
        return 1.0
    return path_survivability(simplify_km(track_km, tol_km), field, worst)[0]


def field_of(threats) -> ThreatField:
    """A ThreatField from a tuple of :class:`mavplan.planning.scenario.Threat` (empty too)."""
    return ThreatField.from_arrays(
        [(t.x_km, t.y_km) for t in threats], [t.sigma_km for t in threats], [t.pk_max for t in threats]
    )
