"""ExpandBackwards (paper Algorithm 1): decomposed backward reachable sets of a system (a curriculum model).

The target is the union of ellipsoidal neighbourhoods (half-widths ``model.radius``) of the start states;
each subsystem is solved once, in an order where every fictitious control's bound (a state range from an
already solved subsystem) is known. A state is a member when every subsystem value at its projection is
``<= 0``: the intersection of back-projections, an over-approximation of the true BRS.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from barc_bench.reach.grid import Grid
from barc_bench.reach.solver import solve
from barc_bench.reach.system import DecomposedSystem, Subsystem
from barc_bench.reach.targets import ellipsoid_union

Range = tuple[float, float]


def projection_range(grid: Grid, member: np.ndarray, axis: int) -> Range:
    """Range of ``axis`` over the member nodes, widened by one cell (covers the interpolated set).

    Periodic axes give the shortest covering arc ``(lo, hi)`` with ``lo`` in ``[grid.lo, grid.hi)`` and
    ``hi - lo <= period`` (``hi`` may exceed ``grid.hi``: the arc wraps).
    """
    hit = np.any(member, axis=tuple(i for i in range(grid.ndim) if i != axis))
    idx = np.flatnonzero(hit)
    if idx.size == 0:
        raise ValueError("empty reachable set")
    lo, dx, n = grid.lo[axis], grid.spacing[axis], grid.shape[axis]
    if not grid.periodic[axis]:
        return max(lo + (idx[0] - 1) * dx, lo), min(lo + (idx[-1] + 1) * dx, grid.hi[axis])
    gaps = np.diff(np.concatenate([idx, [idx[0] + n]]))  # gap after each member node, cyclically
    k = int(np.argmax(gaps))
    if gaps[k] <= 2:  # no non-member run wider than the widening: the whole circle
        return lo, grid.hi[axis]
    start = idx[(k + 1) % idx.size] - 1
    length = n - gaps[k] + 2
    start_value = lo + np.mod(start, n) * dx
    return float(start_value), float(start_value + length * dx)


def _intersect(a: Range, b: Range, period: float | None) -> Range:
    if period is None:
        return max(a[0], b[0]), min(a[1], b[1])
    return a if a[1] - a[0] <= b[1] - b[0] else b  # shortest covering arc (still covers every member)


@dataclass(frozen=True)
class SubsystemSet:
    """One subsystem's value ``V(-T, .)`` on its grid and the ranges of its member nodes per state dim."""

    subsystem: Subsystem
    values: np.ndarray
    ranges: dict[int, Range]


@dataclass(frozen=True)
class ReachableSet:
    """Decomposed BRS of ``model`` for horizon ``horizon`` (s) from ``starts`` (model coordinates)."""

    model: DecomposedSystem
    starts: np.ndarray
    horizon: float
    parts: tuple[SubsystemSet, ...]

    def value(self, states: np.ndarray) -> np.ndarray:
        """``max`` over subsystems of their values at the projections (``<= 0`` iff member; ``inf`` off-grid)."""
        states = self.model.wrap(np.atleast_2d(states))
        out = np.full(len(states), -np.inf)
        for part in self.parts:
            sub = part.subsystem
            out = np.maximum(out, sub.grid.interpolate(part.values, states[:, list(sub.dims)]))
        return out

    def value_sum(self, states: np.ndarray) -> np.ndarray:
        """Sum over subsystems of their values at the projections (the released code's sampling weight)."""
        states = self.model.wrap(np.atleast_2d(states))
        out = np.zeros(len(states))
        for part in self.parts:
            sub = part.subsystem
            out += sub.grid.interpolate(part.values, states[:, list(sub.dims)])
        return out

    def contains(self, states: np.ndarray) -> np.ndarray:
        """Boolean per state: every subsystem value ``<= 0``."""
        return self.value(states) <= 0

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Per-dimension bounding box ``(lo, hi)``; periodic dims may be an arc with ``hi`` past the period."""
        m = self.model
        lo, hi = np.empty(m.state_dim), np.empty(m.state_dim)
        for d in range(m.state_dim):
            period = m.state_hi[d] - m.state_lo[d] if m.periodic[d] else None
            found = [p.ranges[d] for p in self.parts if d in p.ranges]
            box = found[0]
            for r in found[1:]:
                box = _intersect(box, r, period)
            lo[d], hi[d] = box
        return lo, hi

    def sample(
        self,
        n: int,
        rng: np.random.Generator,
        reject: Callable[[np.ndarray], np.ndarray] | None = None,
        max_draws: int = 2_000_000,
    ) -> np.ndarray:
        """``n`` members, uniform in the set: rejection sampling in :attr:`bounds` (``reject(states)``: mask
        of states to discard too, e.g. collisions). RuntimeError after ``max_draws`` draws if short."""
        lo, hi = self.bounds
        found, drawn, total = [], 0, 0
        batch = max(4 * n, 4096)
        while total < n:
            if drawn >= max_draws:
                raise RuntimeError(
                    f"BRS rejection sampling: {total} of {n} after {drawn} draws (acceptance rate {total / drawn:.2e})"
                )
            cand = self.model.wrap(rng.uniform(lo, hi, size=(min(batch, max_draws - drawn), len(lo))))
            drawn += len(cand)
            keep = self.contains(cand)
            if reject is not None:
                keep &= ~np.asarray(reject(cand), dtype=bool)
            found.append(cand[keep])
            total += int(keep.sum())
        return np.concatenate(found)[:n]


def _order(subsystems: tuple[Subsystem, ...]) -> list[Subsystem]:
    """Subsystems ordered so that each one's fictitious-control dims are solved before it."""
    done: set[int] = set()
    pending, order = list(subsystems), []
    while pending:
        ready = [s for s in pending if set(s.inputs) <= done]
        if not ready:
            raise ValueError(f"circular fictitious controls among {[s.name for s in pending]}")
        for s in ready:
            order.append(s)
            done |= set(s.dims)
            pending.remove(s)
    return order


def expand_backwards(model: DecomposedSystem, starts: np.ndarray, horizon: float | None = None) -> ReachableSet:
    """BRS (``model.mode``: tube or set) of the union of start neighbourhoods, horizon T (default the spec's)."""
    horizon = model.horizon if horizon is None else float(horizon)
    starts = model.wrap(model.as_states(starts))
    outside = np.any((starts < model.state_lo - 1e-9) | (starts > model.state_hi + 1e-9), axis=1)
    if np.any(outside):
        raise ValueError(f"{model.name}: starts outside the curriculum grid: {starts[outside][:3]}")
    ranges: dict[int, Range] = {}
    parts = []
    for sub in _order(model.subsystems):
        dims = list(sub.dims)
        target = ellipsoid_union(sub.grid, starts[:, dims], model.radius[dims], squared=model.target == "squared")
        dynamics = sub.build({d: ranges[d] for d in sub.inputs})
        values = solve(sub.grid, dynamics, target, [horizon], model.scheme, model.mode, model.dtype)[-1]
        try:
            own = {d: projection_range(sub.grid, values <= 0, i) for i, d in enumerate(dims)}
        except ValueError:
            raise ValueError(f"{model.name}: empty BRS in subsystem {sub.name!r}") from None
        for d, r in own.items():
            period = model.state_hi[d] - model.state_lo[d] if model.periodic[d] else None
            ranges[d] = _intersect(ranges[d], r, period) if d in ranges else r
        parts.append(SubsystemSet(sub, values, own))
    return ReachableSet(model, starts, horizon, tuple(parts))
