"""Threat model and path survivability (Park et al., eq. 1, 2, 4), in -ln form.

Pure numpy: arrays in, arrays out. Units: km throughout.

A threat j at c_j with size sigma_j and peak kill probability pk_j kills a vehicle whose
straight segment i passes at closest distance d_ij with probability
``Pk_j(d) = pk_j * exp(-d^2 / (2 sigma_j^2))``; the segment survives it with
``S_ij = 1 - Pk_j(d_ij)``.
"""

from __future__ import annotations

import numpy as np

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
        raise ValueError(f"pk_max must exceed the fence level {level}")
    return radius_km / np.sqrt(2.0 * np.log(pk_max / level))
