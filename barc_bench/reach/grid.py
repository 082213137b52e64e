"""Cartesian grids for level-set functions, and multilinear interpolation on them.

A non-periodic axis has ``n`` nodes on ``[lo, hi]`` (both ends included, spacing ``(hi - lo) / (n - 1)``); a
periodic axis has ``n`` nodes on ``[lo, hi)`` (spacing ``(hi - lo) / n``, node ``n`` would be ``lo + period``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Grid:
    """Regular grid; ``lo``, ``hi`` in the state's units, ``periodic[i]`` marks axes with period ``hi - lo``."""

    lo: tuple[float, ...]
    hi: tuple[float, ...]
    shape: tuple[int, ...]
    periodic: tuple[bool, ...]

    def __init__(
        self,
        lo: Sequence[float] | np.ndarray,
        hi: Sequence[float] | np.ndarray,
        shape: Sequence[int],
        periodic: Sequence[bool] | None = None,
    ) -> None:
        ndim = len(shape)
        periodic = (False,) * ndim if periodic is None else tuple(bool(p) for p in periodic)
        if not (len(lo) == len(hi) == len(periodic) == ndim):
            raise ValueError("lo, hi, shape and periodic need one entry per axis")
        if any(h <= low for low, h in zip(lo, hi, strict=True)) or any(n < 2 for n in shape):
            raise ValueError(f"need lo < hi and >= 2 nodes per axis, got {lo}, {hi}, {shape}")
        object.__setattr__(self, "lo", tuple(float(v) for v in lo))
        object.__setattr__(self, "hi", tuple(float(v) for v in hi))
        object.__setattr__(self, "shape", tuple(int(n) for n in shape))
        object.__setattr__(self, "periodic", periodic)

    @property
    def ndim(self) -> int:
        return len(self.shape)

    @property
    def spacing(self) -> np.ndarray:
        """Node spacing per axis."""
        span = np.subtract(self.hi, self.lo)
        cells = np.array([n if p else n - 1 for n, p in zip(self.shape, self.periodic, strict=True)])
        spacing: np.ndarray = span / cells
        return spacing

    @property
    def coords(self) -> list[np.ndarray]:
        """1-D node coordinates per axis."""
        return [lo + dx * np.arange(n) for lo, dx, n in zip(self.lo, self.spacing, self.shape, strict=True)]

    def axes(self, dtype: type = np.float64) -> list[np.ndarray]:
        """Node coordinates shaped to broadcast against the grid (axis ``i`` along dimension ``i``)."""
        out: list[np.ndarray] = []
        for i, c in enumerate(self.coords):
            shape = [1] * self.ndim
            shape[i] = c.size
            out.append(c.astype(dtype).reshape(shape))
        return out

    def states(self) -> np.ndarray:
        """All nodes as an array of shape ``(*shape, ndim)``."""
        return np.stack(np.meshgrid(*self.coords, indexing="ij"), axis=-1)

    def interpolate(self, values: np.ndarray, points: np.ndarray, outside: float = np.inf) -> np.ndarray:
        """Multilinear interpolation of node ``values`` at ``points`` (shape ``(..., ndim)``).

        Periodic axes wrap. A point beyond a non-periodic axis' ``[lo, hi]`` (up to a 1e-9 relative slack)
        gets ``outside``: the default ``+inf`` reads as "not a member" of any sublevel set.
        """
        points = np.asarray(points, dtype=np.float64)
        if points.shape[-1] != self.ndim:
            raise ValueError(f"points need a last axis of size {self.ndim}, got shape {points.shape}")
        flat = points.reshape(-1, self.ndim)
        lower, frac, valid = [], [], np.ones(len(flat), dtype=bool)
        for i, (lo, dx, n, per) in enumerate(zip(self.lo, self.spacing, self.shape, self.periodic, strict=True)):
            t = (flat[:, i] - lo) / dx
            if per:
                t = np.mod(t, n)
                k = np.minimum(np.floor(t).astype(np.intp), n - 1)
            else:
                valid &= (t >= -1e-9 * n) & (t <= (n - 1) * (1 + 1e-9))
                t = np.clip(t, 0.0, n - 1)
                k = np.minimum(np.floor(t).astype(np.intp), n - 2)
            lower.append(k)
            frac.append(t - k)
        out = np.zeros(len(flat))
        for corner in np.ndindex(*([2] * self.ndim)):
            weight = np.ones(len(flat))
            index = []
            for i, c in enumerate(corner):
                weight = weight * (frac[i] if c else 1.0 - frac[i])
                k = lower[i] + c
                index.append(np.mod(k, self.shape[i]) if self.periodic[i] else k)
            out += weight * values[tuple(index)]
        out[~valid] = outside
        return out.reshape(points.shape[:-1])
