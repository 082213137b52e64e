"""5-D car curriculum model (paper appendix eq. 5D_cdyn, with heading rate ``v * kappa`` as in the env).

State ``(x, y, theta, v, kappa)`` in m, m, rad, m/s, 1/m; controls ``(a_v, a_kappa)`` in m/s^2, 1/(m s):

    xdot = v cos theta,  ydot = v sin theta,  thetadot = v kappa,  vdot = a_v,  kappadot = a_kappa.

Decomposition (x, theta), (y, theta), v, kappa: v and kappa are solved first; in the 2-D subsystems the speed
``v`` and the heading rate ``w = v kappa`` are fictitious controls, bounded by the v-tube's range and by the
interval product of the v and kappa ranges (within ``+-max|v| max|kappa|``). A spec may replace both bounds by
the released code's fixed ones (``curriculum.speed_range``, ``curriculum.heading_rate_limit``: CarReleased) and
give the model its own v range (``curriculum.v_limit``); the value ``"derived"`` names the default bounds.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from barc_bench.kinds.car.layout import STATE
from barc_bench.models.base import CurriculumModel, curriculum_settings, need, subsystem_grid
from barc_bench.reach.dynamics import ControlAffine
from barc_bench.reach.grid import Grid
from barc_bench.reach.system import Ranges, Subsystem
from barc_bench.spec import TaskSpec
from barc_bench.specbase import DERIVED

X, Y, THETA, V, KAPPA = (STATE.index(n) for n in ("x", "y", "theta", "v", "kappa"))


def car_f(s: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Batch dynamics ``(N, 5), (N, 2) -> (N, 5)``."""
    x_dot = s[:, V] * np.cos(s[:, THETA])
    y_dot = s[:, V] * np.sin(s[:, THETA])
    return np.stack([x_dot, y_dot, s[:, V] * s[:, KAPPA], a[:, 0], a[:, 1]], axis=1)


def heading_rate_range(v: tuple[float, float], kappa: tuple[float, float]) -> tuple[float, float]:
    """Range of ``v * kappa`` for ``v`` and ``kappa`` in independent intervals (interval product)."""
    products = [a * b for a in v for b in kappa]
    return min(products), max(products)


def _planar(
    axis_fn: Callable[[np.ndarray], np.ndarray],
    speed: tuple[float, float] | None = None,
    heading_rate: float | None = None,
) -> Callable[[Ranges], ControlAffine]:
    """A 2-D (position, theta) subsystem. Its speed bound is ``speed`` if given (the released code's fixed
    "disturbance" range [0, v_max]), else the v set's range; its heading-rate bound is ``+-heading_rate`` if
    given (the released ``wMax``), else the interval product of the v and kappa sets' ranges."""

    def build(ranges: Ranges) -> ControlAffine:
        v = ranges[V] if speed is None else speed
        w = heading_rate_range(ranges[V], ranges[KAPPA]) if heading_rate is None else (-heading_rate, heading_rate)
        return ControlAffine(
            f=lambda x: [0.0, 0.0],
            g=lambda x: [[axis_fn(x[1]), 0.0], [0.0, 1.0]],
            u_lo=[v[0], w[0]],
            u_hi=[v[1], w[1]],
        )

    return build


def _integrator(limit: float) -> Callable[[Ranges], ControlAffine]:
    def build(ranges: Ranges) -> ControlAffine:
        return ControlAffine(f=lambda x: [0.0], g=lambda x: [[1.0]], u_lo=[-limit], u_hi=[limit])

    return build


def build_car5d(spec: TaskSpec) -> CurriculumModel:
    """The car model from ``spec``: ``[dynamics]`` limits, ``[arena]`` size and ``[curriculum]`` numbers."""
    # a task may give its curriculum model other bounds than its env (``[curriculum]`` keys of the same name:
    # CarWideControl keeps the paper's bounds in the BRS while its env allows far more, as the released code)
    cur = spec["curriculum"]
    accel = float(cur.get("accel_limit", need(spec, "dynamics.accel_limit")))
    kappa_rate = float(cur.get("kappa_rate_limit", need(spec, "dynamics.kappa_rate_limit")))
    v_lim = float(cur.get("v_limit", need(spec, "dynamics.v_limit")))
    k_lim = float(cur.get("kappa_limit", need(spec, "dynamics.kappa_limit")))
    # the released code's BRS model (CarReleased): a fixed speed range and heading-rate bound in the 2-D
    # subsystems instead of bounds derived from the v and kappa sets ("derived" or no key: the default)
    speed_range, rate = cur.get("speed_range", DERIVED), cur.get("heading_rate_limit", DERIVED)
    speed = None if speed_range == DERIVED else (float(speed_range[0]), float(speed_range[1]))  # checked: 2 numbers
    heading_rate = None if rate == DERIVED else float(rate)
    half = float(need(spec, "arena.half_width"))
    names = STATE
    settings = curriculum_settings(spec, names)
    lo = np.array([-half, -half, -np.pi, -v_lim, -k_lim])
    hi = np.array([half, half, np.pi, v_lim, k_lim])
    periodic = (False, False, True, False, False)

    def grid(name: str, dims: tuple[int, ...]) -> Grid:
        return subsystem_grid(spec, name, dims, lo, hi, periodic)

    subsystems = (
        Subsystem("v", (V,), grid("v", (V,)), (), _integrator(accel)),
        Subsystem("kappa", (KAPPA,), grid("kappa", (KAPPA,)), (), _integrator(kappa_rate)),
        Subsystem("x_theta", (X, THETA), grid("x_theta", (X, THETA)), (V, KAPPA), _planar(np.cos, speed, heading_rate)),
        Subsystem("y_theta", (Y, THETA), grid("y_theta", (Y, THETA)), (V, KAPPA), _planar(np.sin, speed, heading_rate)),
    )
    return CurriculumModel(
        name="car5d",
        spec=spec,
        state_names=names,
        control_names=("a_v", "a_kappa"),
        state_lo=lo,
        state_hi=hi,
        periodic=periodic,
        control_lo=np.array([-accel, -kappa_rate]),
        control_hi=np.array([accel, kappa_rate]),
        f=car_f,
        subsystems=subsystems,
        **settings,
    )
