"""Implicit target functions on grids (negative inside the target)."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from barc_bench.reach.grid import Grid

TARGET_CAP = 2.0  # l(x) is capped here: far values need no accuracy, and capping keeps the solver's speeds low


def ellipsoid_union(
    grid: Grid, centres: np.ndarray, radii: np.ndarray, cap: float = TARGET_CAP, squared: bool = False
) -> np.ndarray:
    """``l(x) = min(min_k ||(x - c_k) / r|| - 1, cap)``: the union of axis-aligned ellipsoids.

    ``squared``: ``l(x) = min(r_max^2 min_k (||(x - c_k) / r||^2 - 1), cap)`` instead, with ``r_max`` the
    largest half-width: the same set, and for equal half-widths r exactly the released code's
    ``shapeCylinderSquared`` ``||x - c||^2 - r^2`` (its scale matters where values are summed, e.g. the
    contour_edges sampler's weights).

    ``centres``: ``(K, ndim)``; ``radii``: ``(ndim,)`` half-widths; periodic axes use the wrapped distance.
    Capping far values changes no sublevel set below ``cap`` (the reach value of ``min(l, c)`` is
    ``min(V, c)``) and keeps the nearest-centre query local, so hundreds of centres stay cheap.
    """
    centres = np.atleast_2d(np.asarray(centres, dtype=np.float64))
    radii = np.asarray(radii, dtype=np.float64)
    points = centres.copy()
    for i, per in enumerate(grid.periodic):
        if per:  # wrap into [lo, hi), then add copies one period either side
            period = grid.hi[i] - grid.lo[i]
            points[:, i] = grid.lo[i] + np.mod(points[:, i] - grid.lo[i], period)
            points = np.concatenate([points + k * period * np.eye(grid.ndim)[i] for k in (-1.0, 0.0, 1.0)])
    tree = cKDTree(points / radii)
    nodes = grid.states().reshape(-1, grid.ndim) / radii
    if squared:
        r2 = float(np.max(radii)) ** 2
        dist, _ = tree.query(nodes, distance_upper_bound=np.sqrt(cap / r2 + 1.0))
        values: np.ndarray = np.minimum(r2 * (dist * dist - 1.0), cap).reshape(grid.shape)
        return values
    dist, _ = tree.query(nodes, distance_upper_bound=cap + 1.0)
    values = np.minimum(dist - 1.0, cap).reshape(grid.shape)
    return values
