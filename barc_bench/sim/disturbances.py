"""Model-mismatch disturbances of the high-fidelity simulators: the base class and the one every kind can
offer (control noise or bias on the commanded action). A kind's own disturbances live in its folder (the
car's velocity noise and oversteer: :mod:`barc_bench.kinds.car.disturbances`), and the kind lists the ones it
supports (``TaskKind.disturbances``: spec ``[disturbance] kind`` -> class).

Each disturbance draws from the per-environment ``numpy.random.Generator`` (seeded by ``reset(seed=...)``),
so N batched environments and N single environments with the same seeds see the same noise.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import numpy as np

from barc_bench.specbase import _NUM


class Disturbance:
    """No disturbance: the nominal system.

    A subclass names its spec keys in :attr:`keys` (``[disturbance]`` keys besides ``kind``, and their
    types); they are its constructor's arguments."""

    keys: ClassVar[Mapping[str, Any]] = {}

    draws_noise = False
    """Whether the disturbance draws from the per-environment RNGs. Without draws an episode is a function of
    its start alone, so evaluations simulate identical starts once (``barc_bench.rl.rollouts``, which checks it)."""

    def controls(self, actions: np.ndarray, rngs: Sequence[np.random.Generator]) -> np.ndarray:
        """Controls the system receives for commanded (clipped) ``actions`` (k, m)."""
        return actions

    def before_step(self, physics: Any, rows: np.ndarray, rngs: Sequence[np.random.Generator]) -> object:
        return None

    def after_step(self, physics: Any, rows: np.ndarray, token: Any) -> None:
        return None


class ControlNoise(Disturbance):
    """``d ~ N(mean, std)`` added to every control component each step (bias when mean != 0)."""

    keys: ClassVar[Mapping[str, Any]] = {"mean": _NUM, "std": _NUM}
    draws_noise = True

    def __init__(self, mean: float, std: float):
        self.mean, self.std = mean, std

    def controls(self, actions: np.ndarray, rngs: Sequence[np.random.Generator]) -> np.ndarray:
        noise = np.stack([rng.normal(self.mean, self.std, size=actions.shape[1]) for rng in rngs])
        out: np.ndarray = actions + noise
        return out
