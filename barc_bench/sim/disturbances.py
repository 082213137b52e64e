"""Model-mismatch disturbances of the high-fidelity simulators (car variants: velocity noise, control bias,
oversteer).

Each disturbance draws from the per-environment ``numpy.random.Generator`` (seeded by ``reset(seed=...)``),
so N batched environments and N single environments with the same seeds see the same noise.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np


class Disturbance:
    """No disturbance: the nominal system."""

    draws_noise = False
    """Whether the disturbance draws from the per-environment RNGs. Without draws an episode is a function of
    its start alone, so evaluations simulate identical starts once (``barc_bench.rl.rollouts``, which checks it)."""

    def controls(self, actions: np.ndarray, rngs: Sequence[np.random.Generator]) -> np.ndarray:
        """Controls the system receives for commanded (clipped) ``actions`` (k, m)."""
        return actions

    def before_step(self, physics: Any, rows: np.ndarray, rngs: Sequence[np.random.Generator]) -> object:
        return None

    def after_step(self, physics: Any, rows: np.ndarray, token: object) -> None:
        return None


class ControlNoise(Disturbance):
    """``d ~ N(mean, std)`` added to every control component each step (bias when mean != 0)."""

    draws_noise = True

    def __init__(self, mean: float, std: float):
        self.mean, self.std = mean, std

    def controls(self, actions: np.ndarray, rngs: Sequence[np.random.Generator]) -> np.ndarray:
        noise = np.stack([rng.normal(self.mean, self.std, size=actions.shape[1]) for rng in rngs])
        return actions + noise


class Oversteer(Disturbance):
    """The curvature-rate command (control 1) is multiplied by ``kappa_rate_scale``."""

    def __init__(self, kappa_rate_scale: float):
        self.scale = kappa_rate_scale

    def controls(self, actions: np.ndarray, rngs: Sequence[np.random.Generator]) -> np.ndarray:
        out = actions.copy()
        out[:, 1] *= self.scale
        return out


class VelocityNoise(Disturbance):
    """``d_v ~ N(mean, std)`` is added to the speed for one step's propagation and removed after it, so
    it moves the car (x, y, theta) but is never observed in v."""

    draws_noise = True

    def __init__(self, mean: float, std: float):
        self.mean, self.std = mean, std

    def before_step(self, physics: Any, rows: np.ndarray, rngs: Sequence[np.random.Generator]) -> np.ndarray:
        dv = np.array([rng.normal(self.mean, self.std) for rng in rngs])
        physics.shift_speed(rows, dv)
        return dv

    def after_step(self, physics: Any, rows: np.ndarray, token: np.ndarray) -> None:
        physics.shift_speed(rows, -token)


def make_disturbance(table: dict) -> Disturbance:
    """Build the disturbance of a spec's ``[disturbance]`` table (kinds: :data:`barc_bench.spec.DISTURBANCES`)."""
    from barc_bench.spec import DISTURBANCES

    kind = table["kind"]
    if kind not in DISTURBANCES:
        raise ValueError(f"unknown disturbance kind {kind!r}; known: {sorted(DISTURBANCES)}")
    cls_name, keys = DISTURBANCES[kind]
    return globals()[cls_name](**{k: table[k] for k in keys})
