"""What the reachability code needs to know about a system: a decomposition into subsystems over a state box.

``reach`` imports nothing from ``barc_bench.models``: a curriculum model *is* a :class:`DecomposedSystem`
(``models.base.CurriculumModel`` extends it with the full dynamics and control box), built from a task spec.

A subsystem is a 1-D or 2-D projection of the system whose dynamics are closed once some other state
components are treated as fictitious controls, bounded by the ranges those components take in their own
subsystems' backward reachable tubes (Chen et al. 2018; Mitchell 2003). The result over-approximates the BRS.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from barc_bench.reach.dynamics import ControlAffine
from barc_bench.reach.grid import Grid

Ranges = Mapping[int, tuple[float, float]]
MODES = ("set", "tube")  # "set": reach the target exactly at T; "tube": at some time within T
SCHEMES = ("weno5", "eno2", "first")  # spatial scheme (+ TVD-RK3, RK2, Euler in time)
DTYPES = ("float32", "float64")
# start-neighbourhood target functions (``reach.targets``): "ellipsoid" (default) ||(x - c) / r|| - 1;
# "squared": r^2 (||(x - c) / r||^2 - 1), the released code's shapeCylinderSquared ||x - c||^2 - r^2 for equal r
TARGETS = ("ellipsoid", "squared")


@dataclass(frozen=True)
class Subsystem:
    """``dims``: state indices of the subsystem's grid axes; ``inputs``: state indices whose ranges (from
    already solved subsystems) bound its fictitious controls; ``build(ranges)`` returns its dynamics."""

    name: str
    dims: tuple[int, ...]
    grid: Grid
    inputs: tuple[int, ...]
    build: Callable[[Ranges], ControlAffine]


@dataclass(frozen=True)
class DecomposedSystem:
    """A system as the BRS code sees it (SI units, angles in rad).

    ``state_lo``/``state_hi``: the state box the grids cover (periodic components: ``[lo, lo + period)``).
    ``radius``: half-widths of the start neighbourhoods (the BRS target), per state component. Solver
    settings: ``horizon`` (T, s), ``mode`` (:data:`MODES`), ``scheme`` (:data:`SCHEMES`) and ``dtype``;
    ``target`` (:data:`TARGETS`): the target function of the start neighbourhoods (the same zero level).
    """

    name: str
    state_names: tuple[str, ...]
    state_lo: np.ndarray
    state_hi: np.ndarray
    periodic: tuple[bool, ...]
    subsystems: tuple[Subsystem, ...]
    radius: np.ndarray
    horizon: float
    mode: str
    scheme: str
    dtype: type
    target: str

    @property
    def state_dim(self) -> int:
        return len(self.state_names)

    def as_states(self, states: np.ndarray) -> np.ndarray:
        """``states`` as a float64 ``(N, n)`` array; ValueError on the wrong number of components."""
        states = np.atleast_2d(np.asarray(states, dtype=np.float64))
        if states.shape[-1] != self.state_dim:
            raise ValueError(f"{self.name}: states need {self.state_dim} components, got shape {states.shape}")
        return states.copy()

    def wrap(self, states: np.ndarray) -> np.ndarray:
        """Periodic components mapped into ``[lo, lo + period)``."""
        out = np.array(states, dtype=np.float64)
        for i, per in enumerate(self.periodic):
            if per:
                period = self.state_hi[i] - self.state_lo[i]
                out[..., i] = self.state_lo[i] + np.mod(out[..., i] - self.state_lo[i], period)
        return out
