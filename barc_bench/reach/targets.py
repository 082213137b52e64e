"""Implicit target functions on grids (negative inside the target)."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from barc_bench.reach.grid import Grid

TARGET_CAP = 2.0  # l(x) is capped here: far values need no accuracy, and capping keeps the solver's speeds low


def ellipsoid_union(grid: Grid, centres: np.ndarray, radii: np.ndarray, cap: float = TARGET_CAP) -> np.ndarray:
    """``l(x) = min(min_k ||(x - c_k) / r|| - 1, cap)``: the union of axis-aligned ellipsoids.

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
    dist, _ = tree.query(nodes, distance_upper_bound=cap + 1.0)
    return np.minimum(dist - 1.0, cap).reshape(grid.shape)
