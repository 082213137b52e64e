"""Upwind one-sided spatial derivatives of a level-set function on a :class:`Grid`.

Each scheme returns ``(left, right)``: the left-biased (``D^-``) and right-biased (``D^+``) approximations of
``dV/dx_axis`` at every node. Ghost cells: periodic axes wrap; non-periodic axes extrapolate linearly with the
edge slope's magnitude and the sign of the edge value, so ghost values move away from the zero level
(helperOC's ``addGhostExtrapolate``): the boundary never creates or destroys set membership by itself.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

Array = np.ndarray
# a scheme: (values, dx, axis, periodic) -> (left, right) derivatives along the axis
Scheme = Callable[[Array, float, int, bool], tuple[Array, Array]]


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
    lo_slope = np.copysign(np.abs(lo - lo_in), lo)
    hi_slope = np.copysign(np.abs(hi - hi_in), hi)
    below = lo + np.flip(k, axis) * lo_slope
    above = hi + k * hi_slope
    return np.concatenate([below, values, above], axis)


def first(values: Array, dx: float, axis: int, periodic: bool) -> tuple[Array, Array]:
    """First-order one-sided differences ``(V_i - V_{i-1}) / dx`` and ``(V_{i+1} - V_i) / dx``."""
    d = np.diff(pad(values, 1, axis, periodic), axis=axis) / dx
    n = values.shape[axis]
    return _take(d, 0, n, axis), _take(d, 1, n + 1, axis)


def eno2(values: Array, dx: float, axis: int, periodic: bool) -> tuple[Array, Array]:
    """Second-order ENO: ``D^-V_i + dx/2 * c_i`` and ``D^+V_i - dx/2 * c_{i+1/2}``.

    ``c`` is the second derivative of smaller magnitude among the two candidate stencils; the right-biased
    choice at node ``i`` is the left-biased choice at ``i + 1``, so it is made once per axis.
    """
    d = np.diff(pad(values, 2, axis, periodic), axis=axis)  # d[i + 2] = V_{i+1} - V_i
    dd = np.diff(d, axis=axis)  # dd[i + 1] = V_{i+1} - 2 V_i + V_{i-1}
    n = values.shape[axis]
    a, b = _take(dd, 0, n + 1, axis), _take(dd, 1, n + 2, axis)
    c = np.where(np.abs(a) <= np.abs(b), a, b)  # c[i]: choice between the stencils centred at i - 1 and i
    c *= 0.5
    left = _take(d, 1, n + 1, axis) + _take(c, 0, n, axis)
    right = _take(d, 2, n + 2, axis) - _take(c, 1, n + 1, axis)
    left /= dx
    right /= dx
    return left, right


def weno5(values: Array, dx: float, axis: int, periodic: bool) -> tuple[Array, Array]:
    """Fifth-order WENO (Jiang & Peng 2000, eqs. 2.10-2.13) in the form "central + correction".

    ``D^-V_i = c_i - Phi(e_{i-2}, e_{i-1}, e_i, e_{i+1})`` and ``D^+V_i = c_i + Phi(e_{i+2}, e_{i+1}, e_i, e_{i-1})``
    with ``c_i`` the 4th-order central difference and ``e_j = V_{j+1} - 2 V_j + V_{j-1}``. The smoothness
    indicators of both sides are shifts of one another, so each is computed once per axis.
    """
    n = values.shape[axis]
    d = np.diff(pad(values, 3, axis, periodic), axis=axis)  # d[i + 3 + k] = V_{i+k+1} - V_{i+k}
    e = np.diff(d, axis=axis)  # e[i + 2 + k] = second difference centred at node i + k

    def s(a: Array, k: int, m: int = n) -> Array:
        return _take(a, k, k + m, axis)

    central = s(d, 2) + s(d, 3)
    central *= 7
    central -= s(d, 1)
    central -= s(d, 4)
    central /= 12
    lo, hi = s(e, 0, n + 3), s(e, 1, n + 3)  # pairs (e_j, e_{j+1})
    # Indicators IS_k / 3 (a common factor leaves the weights unchanged): 13/3 (a - b)^2 + (a - 3b)^2 etc.
    common = lo - hi
    common *= common
    common *= 13 / 3
    floor = 1e-99 if values.dtype == np.float64 else 1e-15  # (eps + IS)^-2 must stay finite in the dtype
    common += 1e-6 / 3 * float(np.max(d * d)) + floor
    u0, u1, u2 = lo - 3 * hi, lo + hi, 3 * lo - hi
    for u in (u0, u1, u2):
        u *= u
        u += common
        u *= u
        np.reciprocal(u, out=u)
    f = np.diff(e, n=2, axis=axis)  # f[j] = e_j - 2 e_{j+1} + e_{j+2}
    # Phi = (w0 / 3) f_outer + ((w2 - 1/2) / 6) f_mid with w_k = alpha_k / sum alpha, alpha = (1, 6, 3) u.

    def phi(a0: Array, a1: Array, a2: Array, f_outer: Array, f_mid: Array) -> Array:
        total = 6 * a1
        total += a0
        a2 = 3 * a2
        total += a2
        out: Array = a0 * f_outer
        out *= 2
        mid = a2 - 0.5 * total
        mid *= f_mid
        out += mid
        out /= total
        return out

    left = phi(s(u0, 0), s(u1, 1), s(u2, 2), s(f, 0), s(f, 1))
    left *= -1 / 6
    left += central
    right = phi(s(u2, 3), s(u1, 2), s(u0, 1), s(f, 2), s(f, 1))
    right *= 1 / 6
    right += central
    left /= dx
    right /= dx
    return left, right


SCHEMES: dict[str, Scheme] = {"first": first, "eno2": eno2, "weno5": weno5}
