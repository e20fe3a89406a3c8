"""The threat model (Park et al., eq. 1) in closed form: no numba, no scipy, so that mission
files, fences and the link load it cheaply.

A threat at c with size sigma (km) and peak kill probability pk_max kills a vehicle passing at
distance d (km) with probability ``Pk(d) = pk_max * exp(-d^2 / (2 sigma^2))``.
"""

from __future__ import annotations

import numpy as np

from ..errors import PlanningError

#: Kill probability at the edge of a threat's exclusion circle in exported fences (.plan, FENCE).
DEFAULT_FENCE_PK = 0.05


def exclusion_radius_km(sigma_km, pk_max, level=DEFAULT_FENCE_PK):
    """Radius (km) where ``pk_max * exp(-r^2 / (2 sigma^2))`` falls to ``level``; 0 if it never exceeds it.

    >>> round(float(exclusion_radius_km(10.0, 1.0, 0.05)), 4)
    24.4775
    """
    sigma_km = np.asarray(sigma_km, dtype=float)
    pk_max = np.asarray(pk_max, dtype=float)
    ratio = np.maximum(pk_max / level, 1.0)
    return sigma_km * np.sqrt(2.0 * np.log(ratio))


def sigma_from_exclusion_radius_km(radius_km, pk_max=1.0, level=DEFAULT_FENCE_PK):
    """Inverse of :func:`exclusion_radius_km`: the sigma (km) whose circle at ``level`` has ``radius_km``.

    Needs ``pk_max > level``.

    >>> round(float(sigma_from_exclusion_radius_km(24.4775, 1.0, 0.05)), 3)
    10.0
    """
    radius_km = np.asarray(radius_km, dtype=float)
    pk_max = np.asarray(pk_max, dtype=float)
    if np.any(pk_max <= level):
        raise PlanningError(f"pk_max must exceed the fence level {level}")
    return radius_km / np.sqrt(2.0 * np.log(pk_max / level))


def kill_probability(d_km, sigma_km, pk_max=1.0):
    """Pk(d) = pk_max * exp(-d^2 / (2 sigma^2)) for a distance d (km) from a threat of size sigma (km).

    >>> round(float(kill_probability(10.0, 10.0, 0.9)), 6)
    0.545878
    """
    d_km = np.asarray(d_km, dtype=float)
    return np.asarray(pk_max, dtype=float) * np.exp(-(d_km**2) / (2.0 * np.asarray(sigma_km, dtype=float) ** 2))
