"""Curriculum models: analytic dynamics and control box on top of the decomposition the BRS code solves
(:class:`barc_bench.reach.system.DecomposedSystem`), each built from a task spec."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from barc_bench.reach.grid import Grid
from barc_bench.reach.system import DTYPES, MODES, SCHEMES, TARGETS, DecomposedSystem
from barc_bench.spec import TaskSpec
from barc_bench.specbase import SpecError


@dataclass(frozen=True)
class CurriculumModel(DecomposedSystem):
    """Analytic curriculum model ``sdot = f(s, a)`` in model coordinates (SI units, angles in rad), with the
    spec it was built from and its control box; the decomposition fields are those of DecomposedSystem."""

    spec: TaskSpec
    control_names: tuple[str, ...]
    control_lo: np.ndarray
    control_hi: np.ndarray
    f: Callable[[np.ndarray, np.ndarray], np.ndarray]

    def dynamics(self, states: np.ndarray, controls: np.ndarray) -> np.ndarray:
        """``sdot`` for a batch: states ``(N, n)``, controls ``(N, m)`` -> ``(N, n)``."""
        return self.f(np.atleast_2d(states), np.atleast_2d(controls))

    def to_model(self, task_states: np.ndarray) -> np.ndarray:
        """Task ``curriculum_state()`` -> model coordinates (the identity: envs report model coordinates)."""
        return self.as_states(task_states)


def need(spec: TaskSpec, dotted: str) -> Any:
    """``spec`` value at ``"table.sub.key"``; :class:`SpecError` naming the file and key if missing."""
    node: Any = spec.data
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            raise SpecError(f"{spec.path.name}: missing key '{dotted}'")
        node = node[part]
    return node


def curriculum_settings(spec: TaskSpec, names: tuple[str, ...]) -> dict[str, Any]:
    """The ``[curriculum]`` numbers shared by every model: horizon, mode, scheme, dtype, radii per state, and
    the target function (``curriculum.target``, default "ellipsoid")."""
    mode, scheme, dtype = need(spec, "curriculum.mode"), need(spec, "curriculum.scheme"), need(spec, "curriculum.dtype")
    if mode not in MODES or scheme not in SCHEMES or dtype not in DTYPES:
        raise SpecError(f"{spec.path.name}: bad 'curriculum.mode', 'curriculum.scheme' or 'curriculum.dtype'")
    horizon = float(need(spec, "curriculum.horizon"))
    radius = np.array([float(need(spec, f"curriculum.radius.{n}")) for n in names])
    if horizon <= 0 or np.any(radius <= 0):
        raise SpecError(f"{spec.path.name}: 'curriculum.horizon' and 'curriculum.radius.*' must be positive")
    target = spec["curriculum"].get("target", "ellipsoid")
    if target not in TARGETS:
        raise SpecError(f"{spec.path.name}: key 'curriculum.target' is {target!r}; known: {list(TARGETS)}")
    dtype = np.dtype(dtype).type
    return {"horizon": horizon, "mode": mode, "scheme": scheme, "dtype": dtype, "radius": radius, "target": target}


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
