"""Where a planar quadrotor is in its arena: the gap between its body disc and the nearest obstacle, and its
distance to the goal region. The paper's quad claims read how an episode ends through these."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from barc_bench.kinds.planar_quad.layout import X, Y

if TYPE_CHECKING:
    from barc_bench.spec import TaskSpec


def state_xy(state: np.ndarray) -> tuple[float, float]:
    """The (x, y) position (m) of a curriculum state."""
    return float(state[X]), float(state[Y])


def start_xy(spec: TaskSpec) -> tuple[float, float]:
    """The (x, y) of the quad task's start state (m)."""
    state = spec["start"]["state"]
    return float(state[X]), float(state[Y])


def quad_place(spec: TaskSpec, x: float, y: float) -> tuple[float, float]:
    """Where a quad at (x, y) is: the gap between its body disc and the nearest obstacle, and its distance to
    the goal region (m)."""
    arena = spec["arena"]
    gap = min(float(np.hypot(x - ox, y - oy) - r - arena["body_radius"]) for ox, oy, r in arena["obstacles"])
    x_min, x_max, y_min, y_max = spec["goal"]["region"]
    return gap, float(np.hypot(max(x_min - x, 0.0, x - x_max), max(y_min - y, 0.0, y - y_max)))
