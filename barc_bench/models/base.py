"""Curriculum models: analytic dynamics, state/control boxes and a decomposition into subsystems.

A subsystem is a 1-D or 2-D projection of the model whose dynamics are closed once some other state
components are treated as fictitious controls, bounded by the ranges those components take in their own
subsystems' backward reachable tubes (Chen et al. 2018; Mitchell 2003). The result over-approximates the BRS.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from barc_bench.reach.dynamics import ControlAffine
from barc_bench.reach.grid import Grid
from barc_bench.spec import SpecError, TaskSpec

Ranges = Mapping[int, tuple[float, float]]


@dataclass(frozen=True)
class Subsystem:
    """``dims``: model-state indices of the subsystem's grid axes; ``inputs``: state indices whose ranges
    (from already solved subsystems) bound its fictitious controls; ``build(ranges)`` returns its dynamics."""

    name: str
    dims: tuple[int, ...]
    grid: Grid
    inputs: tuple[int, ...]
    build: Callable[[Ranges], ControlAffine]


@dataclass(frozen=True)
class CurriculumModel:
    """Analytic curriculum model ``sdot = f(s, a)`` in model coordinates (SI units, angles in rad).

    ``state_lo``/``state_hi``: the state box the grids cover (periodic components: ``[lo, lo + period)``).
    ``radius``: half-widths of the start neighbourhoods, per state component. ``horizon``: BRS horizon T (s).
    """

    name: str
    spec: TaskSpec
    state_names: tuple[str, ...]
    control_names: tuple[str, ...]
    state_lo: np.ndarray
    state_hi: np.ndarray
    periodic: tuple[bool, ...]
    control_lo: np.ndarray
    control_hi: np.ndarray
    f: Callable[[np.ndarray, np.ndarray], np.ndarray]
    subsystems: tuple[Subsystem, ...]
    radius: np.ndarray
    horizon: float
    mode: str
    scheme: str
    dtype: type

    @property
    def state_dim(self) -> int:
        return len(self.state_names)

    def dynamics(self, states: np.ndarray, controls: np.ndarray) -> np.ndarray:
        """``sdot`` for a batch: states ``(N, n)``, controls ``(N, m)`` -> ``(N, n)``."""
        return self.f(np.atleast_2d(states), np.atleast_2d(controls))

    def to_model(self, task_states: np.ndarray) -> np.ndarray:
        """Task ``curriculum_state()`` -> model coordinates (the identity: envs report model coordinates)."""
        states = np.atleast_2d(np.asarray(task_states, dtype=np.float64))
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


def need(spec: TaskSpec, dotted: str) -> Any:
    """``spec`` value at ``"table.sub.key"``; :class:`SpecError` naming the file and key if missing."""
    node: Any = spec.data
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            raise SpecError(f"{spec.path.name}: missing key '{dotted}'")
        node = node[part]
    return node


def curriculum_settings(spec: TaskSpec, names: tuple[str, ...]) -> dict[str, Any]:
    """The ``[curriculum]`` numbers shared by every model: horizon, mode, scheme, dtype, radii per state."""
    mode, scheme, dtype = need(spec, "curriculum.mode"), need(spec, "curriculum.scheme"), need(spec, "curriculum.dtype")
    if mode not in ("set", "tube") or scheme not in ("weno5", "eno2", "first") or dtype not in ("float32", "float64"):
        raise SpecError(f"{spec.path.name}: bad 'curriculum.mode', 'curriculum.scheme' or 'curriculum.dtype'")
    horizon = float(need(spec, "curriculum.horizon"))
    radius = np.array([float(need(spec, f"curriculum.radius.{n}")) for n in names])
    if horizon <= 0 or np.any(radius <= 0):
        raise SpecError(f"{spec.path.name}: 'curriculum.horizon' and 'curriculum.radius.*' must be positive")
    return {"horizon": horizon, "mode": mode, "scheme": scheme, "dtype": np.dtype(dtype).type, "radius": radius}


def subsystem_grid(
    spec: TaskSpec, name: str, dims: tuple[int, ...], lo: np.ndarray, hi: np.ndarray, periodic: tuple[bool, ...]
) -> Grid:
    """Grid of subsystem ``name`` over the model's state box, nodes from ``curriculum.grid.<name>``."""
    shape = need(spec, f"curriculum.grid.{name}")
    if not isinstance(shape, list) or len(shape) != len(dims) or not all(isinstance(n, int) for n in shape):
        raise SpecError(f"{spec.path.name}: key 'curriculum.grid.{name}' needs {len(dims)} integer node counts")
    return Grid(lo[list(dims)], hi[list(dims)], shape, [periodic[d] for d in dims])


def state_range(spec: TaskSpec, name: str) -> tuple[float, float]:
    """``curriculum.range.<name>``: grid range of a model-state component with no physical bound in the spec."""
    value = need(spec, f"curriculum.range.{name}")
    if not (isinstance(value, list) and len(value) == 2 and value[0] < value[1]):
        raise SpecError(f"{spec.path.name}: key 'curriculum.range.{name}' must be [lo, hi] with lo < hi")
    return float(value[0]), float(value[1])
