"""The car's own model-mismatch disturbances (the paper's Fig. 5): velocity noise, which shifts the drive
speed for one step, and oversteer, which scales the curvature-rate command. Control noise or bias is the
generic :class:`~barc_bench.sim.disturbances.ControlNoise`."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from barc_bench.sim.disturbances import Disturbance
from barc_bench.specbase import _NUM

if TYPE_CHECKING:
    from barc_bench.kinds.car.physics import CarPhysics

KAPPA_RATE = 1  # the action component that commands the curvature rate: actions are (a_v, a_kappa)


class Oversteer(Disturbance):
    """The curvature-rate command (control 1) is multiplied by ``kappa_rate_scale``."""

    keys: ClassVar[Mapping[str, Any]] = {"kappa_rate_scale": _NUM}

    def __init__(self, kappa_rate_scale: float):
        self.scale = kappa_rate_scale

    def controls(self, actions: np.ndarray, rngs: Sequence[np.random.Generator]) -> np.ndarray:
        out = actions.copy()
        out[:, KAPPA_RATE] *= self.scale
        return out


class VelocityNoise(Disturbance):
    """``d_v ~ N(mean, std)`` is added to the speed for one step's propagation and removed after it, so
    it moves the car (x, y, theta) but is never observed in v."""

    keys: ClassVar[Mapping[str, Any]] = {"mean": _NUM, "std": _NUM}
    draws_noise = True

    def __init__(self, mean: float, std: float):
        self.mean, self.std = mean, std

    def before_step(self, physics: CarPhysics, rows: np.ndarray, rngs: Sequence[np.random.Generator]) -> np.ndarray:
        dv = np.array([rng.normal(self.mean, self.std) for rng in rngs])
        physics.shift_speed(rows, dv)
        return dv

    def after_step(self, physics: CarPhysics, rows: np.ndarray, token: np.ndarray) -> None:
        physics.shift_speed(rows, -token)
