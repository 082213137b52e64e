"""Upwind one-sided spatial derivatives of a level-set function on a :class:`Grid`.

Each scheme returns ``(left, right)``: the left-biased (``D^-``) and right-biased (``D^+``) approximations of
``dV/dx_axis`` at every node. Ghost cells: periodic axes wrap; non-periodic axes extrapolate linearly with the
edge slope's magnitude and the sign of the edge value, so ghost values move away from the zero level
(helperOC's ``addGhostExtrapolate``): the boundary never creates or destroys set membership by itself.
"""

from __future__ import annotations

import numpy as np

Array = np.ndarray


def _take(a: Array, start: int, stop: int | None, axis: int) -> Array:
    index = [slice(None)] * a.ndim
    index[axis] = slice(start, stop)
    return a[tuple(index)]


def pad(values: Array, width: int, axis: int, periodic: bool) -> Array:
    """``values`` with ``width`` ghost nodes on each side of ``axis``."""
    n = values.shape[axis]
    if periodic:
        return np.concatenate([_take(values, n - width, n, axis), values, _take(values, 0, width, axis)], axis)
    k = np.arange(1, width + 1, dtype=values.dtype)
    shape = [1] * values.ndim
    shape[axis] = width
    k = k.reshape(shape)
    lo, lo_in = _take(values, 0, 1, axis), _take(values, 1, 2, axis)
    hi, hi_in = _take(values, n - 1, n, axis), _take(values, n - 2, n - 1, axis)
    lo_slope = np.abs(lo - lo_in) * np.where(lo >= 0, 1, -1)
    hi_slope = np.abs(hi - hi_in) * np.where(hi >= 0, 1, -1)
    below = lo + np.flip(k, axis) * lo_slope
    above = hi + k * hi_slope
    return np.concatenate([below, values, above], axis)


def first(values: Array, dx: float, axis: int, periodic: bool) -> tuple[Array, Array]:
    """First-order one-sided differences ``(V_i - V_{i-1}) / dx`` and ``(V_{i+1} - V_i) / dx``."""
    d = np.diff(pad(values, 1, axis, periodic), axis=axis) / dx
    n = values.shape[axis]
    return _take(d, 0, n, axis), _take(d, 1, n + 1, axis)


def _smaller(a: Array, b: Array) -> Array:
    return np.where(np.abs(a) <= np.abs(b), a, b)


def eno2(values: Array, dx: float, axis: int, periodic: bool) -> tuple[Array, Array]:
    """Second-order ENO: ``D^-V_i + dx/2 * c`` / ``D^+V_i - dx/2 * c``, ``c`` the smaller second difference."""
    d = np.diff(pad(values, 2, axis, periodic), axis=axis) / dx  # d[j] = D^+ V at padded node j
    dd = np.diff(d, axis=axis) / dx  # dd[j] = second difference centred at padded node j + 1
    n = values.shape[axis]
    left = _take(d, 1, n + 1, axis) + 0.5 * dx * _smaller(_take(dd, 0, n, axis), _take(dd, 1, n + 1, axis))
    right = _take(d, 2, n + 2, axis) - 0.5 * dx * _smaller(_take(dd, 1, n + 1, axis), _take(dd, 2, n + 2, axis))
    return left, right


def _weno(v1: Array, v2: Array, v3: Array, v4: Array, v5: Array) -> Array:
    """Jiang-Peng WENO5 combination of the five differences ``v1..v5`` (Osher & Fedkiw eq. 3.28-3.39)."""
    s1 = 13 / 12 * (v1 - 2 * v2 + v3) ** 2 + 0.25 * (v1 - 4 * v2 + 3 * v3) ** 2
    s2 = 13 / 12 * (v2 - 2 * v3 + v4) ** 2 + 0.25 * (v2 - v4) ** 2
    s3 = 13 / 12 * (v3 - 2 * v4 + v5) ** 2 + 0.25 * (3 * v3 - 4 * v4 + v5) ** 2
    floor = 1e-99 if v1.dtype == np.float64 else 1e-15  # (s + eps)^-2 must stay finite in the dtype
    eps = 1e-6 * np.maximum(np.maximum(np.maximum(v1 * v1, v2 * v2), np.maximum(v3 * v3, v4 * v4)), v5 * v5)
    eps = eps + floor
    a1 = 0.1 / (s1 + eps) ** 2
    a2 = 0.6 / (s2 + eps) ** 2
    a3 = 0.3 / (s3 + eps) ** 2
    p1 = v1 / 3 - 7 / 6 * v2 + 11 / 6 * v3
    p2 = -v2 / 6 + 5 / 6 * v3 + v4 / 3
    p3 = v3 / 3 + 5 / 6 * v4 - v5 / 6
    return (a1 * p1 + a2 * p2 + a3 * p3) / (a1 + a2 + a3)


def weno5(values: Array, dx: float, axis: int, periodic: bool) -> tuple[Array, Array]:
    """Fifth-order WENO one-sided derivatives from the differences ``D^+V`` of the 3-ghost padded array."""
    d = np.diff(pad(values, 3, axis, periodic), axis=axis) / dx  # node i's D^-V is d[i + 2], D^+V is d[i + 3]
    n = values.shape[axis]
    v = [_take(d, k, k + n, axis) for k in range(6)]
    return _weno(v[0], v[1], v[2], v[3], v[4]), _weno(v[5], v[4], v[3], v[2], v[1])


SCHEMES = {"first": first, "eno2": eno2, "weno5": weno5}
