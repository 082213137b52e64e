"""Hamilton-Jacobi reachability: ``V_t + H(x, grad V) = 0`` backwards from ``V(0, .) = target``.

Sign conventions (helperOC / hj_reachability): the target set is ``{V(0, .) <= 0}``; for reach dynamics
``H(x, p) = min_u p . f(x, u)``; the backward reachable set at horizon ``T`` is ``{V(-T, .) <= 0}``. With the
time-to-go ``tau = -t`` the solver integrates ``W_tau = H(x, grad W)``, spatially discretized by upwind
``D^-``/``D^+`` derivatives and the local Lax-Friedrichs numerical Hamiltonian

    W_tau = H(x, (D^+W + D^-W) / 2) + sum_i alpha_i(x) (D^+_i W - D^-_i W) / 2,

``alpha_i(x) = max over inputs of |xdot_i|`` per node. Steps are CFL-limited (``dt <= cfl / max_x sum_i
alpha_i / dx_i``) and shortened so that each requested horizon is hit exactly. ``mode="tube"`` clips the
right-hand side to ``min(., 0)`` so that values only decrease: ``{V(-T, .) <= 0}`` is then the backward
reachable *tube* (reach the target at some time within ``T``) instead of the set at exactly ``T``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from barc_bench.reach.derivatives import SCHEMES, Scheme
from barc_bench.reach.dynamics import ControlAffine, Frozen, freeze, hamiltonian, max_speeds
from barc_bench.reach.grid import Grid

Array = np.ndarray
# Scheme name -> (spatial derivative, TVD Runge-Kutta order).
_ORDER = {"first": 1, "eno2": 2, "weno5": 3}


def _rhs(grid: Grid, fz: Frozen, alphas: list[Array], deriv: Scheme, tube: bool) -> Callable[[Array], Array]:
    dx = grid.spacing
    half_alphas = [0.5 * a for a in alphas]

    def rhs(w: Array) -> Array:
        p, dissipation = [], 0.0
        for i in range(grid.ndim):
            left, right = deriv(w, dx[i], i, grid.periodic[i])
            jump = right - left  # (schemes may return overlapping views: no in-place updates here)
            p.append(left + 0.5 * jump)
            dissipation = dissipation + half_alphas[i] * jump
        out = np.asarray(hamiltonian(fz, p) + dissipation)  # already an array (the dissipation is one)
        return np.minimum(out, 0.0) if tube else out

    return rhs


def _step(rhs: Callable[[Array], Array], w: Array, dt: float, order: int) -> Array:
    """One TVD Runge-Kutta step (Shu-Osher) of ``w_tau = rhs(w)``: Euler, RK2 or RK3."""
    w1 = w + dt * rhs(w)
    if order == 1:
        return w1
    if order == 2:
        return 0.5 * (w + w1 + dt * rhs(w1))
    w2 = 0.75 * w + 0.25 * (w1 + dt * rhs(w1))
    return w / 3 + 2 / 3 * (w2 + dt * rhs(w2))


CFL = 0.75  # Courant number of every time step (hj_reachability's default too)


def cfl_step(grid: Grid, alphas: Sequence[Array], cfl: float = CFL) -> float:
    """Largest stable step ``cfl / max_x sum_i alpha_i(x) / dx_i`` (``inf`` for motionless dynamics)."""
    rate = np.max(sum(np.broadcast_to(a, grid.shape) / dx for a, dx in zip(alphas, grid.spacing, strict=True)))
    return math.inf if rate <= 0 else cfl / float(rate)


def solve(
    grid: Grid,
    dynamics: ControlAffine,
    target_values: Array,
    horizons: float | Sequence[float],
    scheme: str = "weno5",
    mode: str = "set",
    dtype: type = np.float64,
    cfl: float = CFL,
) -> Array:
    """Values ``(len(horizons) + 1, *grid.shape)``: ``[0]`` is the target, ``[k]`` is ``V(-horizons[k-1], .)``.

    ``horizons``: increasing positive times in seconds. ``scheme``: ``"weno5"`` (WENO5 + TVD-RK3), ``"eno2"``
    (ENO2 + TVD-RK2) or ``"first"`` (first order + forward Euler). ``mode``: ``"set"`` or ``"tube"``.
    """
    if scheme not in SCHEMES:
        raise ValueError(f"unknown scheme {scheme!r}; known: {sorted(SCHEMES)}")
    if mode not in ("set", "tube"):
        raise ValueError(f"mode must be 'set' or 'tube', got {mode!r}")
    times = np.atleast_1d(np.asarray(horizons, dtype=np.float64))
    if np.any(times <= 0) or np.any(np.diff(times) <= 0):
        raise ValueError(f"horizons must be positive and increasing, got {times}")
    w: Array = np.asarray(target_values, dtype=dtype)
    if w.shape != grid.shape:
        raise ValueError(f"target_values has shape {w.shape}, grid has {grid.shape}")
    fz = freeze(dynamics, grid.axes(dtype), dtype)
    alphas = max_speeds(fz)
    rhs = _rhs(grid, fz, alphas, SCHEMES[scheme], mode == "tube")
    dt_max = cfl_step(grid, alphas, cfl)
    out: Array = np.empty((len(times) + 1, *grid.shape), dtype=dtype)
    out[0] = w
    t = 0.0
    for k, horizon in enumerate(times):
        segment = float(horizon) - t
        steps = 1 if math.isinf(dt_max) else max(1, math.ceil(segment / dt_max - 1e-9))
        for _ in range(steps):
            w = _step(rhs, w, segment / steps, _ORDER[scheme])
        out[k + 1] = w
        t = float(horizon)
    return out
