"""Certified BRS samples: a forward check that a state truly reaches the target within the horizon.

The decomposed BRS (an intersection of back-projections) over-approximates the true backward reachable set:
it admits states that no control can bring into the target within T. :func:`reaches_target` checks states
against the full, undecomposed curriculum model: RK4 under every constant control of a small grid over the
control bounds, and a state passes when some trajectory enters the target (the union of the starts'
ellipsoidal neighbourhoods, half-widths ``radius``) at some substep (tube mode: reach within T). Constant
controls under-approximate the controls available, so a passing state is certainly reachable; over
T = 0.1 s they lose little.
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
from scipy.spatial import cKDTree


def _tree(starts: np.ndarray, radius: np.ndarray, periodic: tuple[bool, ...], period: np.ndarray) -> cKDTree:
    """KD-tree of the starts in radius-normalized coordinates, with periodic copies at +-period."""
    pts = [starts]
    for i, per in enumerate(periodic):
        if per:
            pts = [p + s * np.eye(len(radius))[i] * period[i] for p in pts for s in (-1.0, 0.0, 1.0)]
    return cKDTree(np.concatenate(pts) / radius)


def reaches_target(
    model: Any, starts: np.ndarray, states: np.ndarray, horizon: float, controls_per_axis: int = 5, substeps: int = 10
) -> np.ndarray:
    """Mask of ``states`` (model coordinates) from which some constant control of the grid
    (``controls_per_axis`` values per control component, ends included) brings ``model.f`` within one
    neighbourhood radius (the ellipsoid norm) of a start within ``horizon`` s (RK4, ``substeps`` steps)."""
    states = np.atleast_2d(np.asarray(states, dtype=np.float64))
    if len(states) == 0:
        return np.zeros(0, dtype=bool)
    radius = np.asarray(model.radius, dtype=np.float64)
    period = model.state_hi - model.state_lo
    tree = _tree(model.wrap(np.atleast_2d(starts)), radius, model.periodic, period)
    axes = [np.linspace(lo, hi, controls_per_axis) for lo, hi in zip(model.control_lo, model.control_hi, strict=True)]
    grid = np.array(list(itertools.product(*axes)))
    n, m = len(states), len(grid)
    x = np.repeat(states, m, axis=0)
    u = np.tile(grid, (n, 1))
    hit = _inside(tree, model, x, radius)
    h = horizon / substeps
    for _ in range(substeps):
        k1 = model.f(x, u)
        k2 = model.f(x + 0.5 * h * k1, u)
        k3 = model.f(x + 0.5 * h * k2, u)
        k4 = model.f(x + h * k3, u)
        x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        hit |= _inside(tree, model, x, radius)
    reached: np.ndarray = np.any(hit.reshape(n, m), axis=1)
    return reached


def _inside(tree: cKDTree, model: Any, x: np.ndarray, radius: np.ndarray) -> np.ndarray:
    dist, _ = tree.query(model.wrap(x) / radius, k=1, distance_upper_bound=1.0 + 1e-12)
    inside: np.ndarray = np.isfinite(dist)
    return inside
