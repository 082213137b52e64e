"""Elementwise maths whose bits do not depend on the processor (the protocol's numbers hold on any x86-64 CPU).

NumPy picks SIMD kernels for transcendental ufuncs at import, by CPU: ``np.tanh`` differs between its AVX2 and
baseline kernels, and on AVX-512 machines ``np.sin``, ``np.cos``, ``np.tan``, ``np.arctan``, ``np.exp`` and
others go through SVML kernels that round differently from the C library. Basic IEEE operations (``+ - * /``,
``sqrt``, ``abs``, ``min``/``max``, ``rint``, ``ldexp``, ``%``) are correctly rounded in every kernel. So:

- :func:`sin`, :func:`cos`, :func:`tan` and :func:`arctan` call the C library (``math``) element by element:
  the same bits as NumPy's own non-SIMD path (checked in ``tests/test_numerics.py``), and the functions MuJoCo's
  physics uses too;
- :func:`tanh` is built from basic operations only (no library call at all);
- :func:`linear` is a dense layer summed in a fixed order, one input at a time (no BLAS, no FMA);
- :func:`mean` is an exactly rounded mean (``math.fsum``), whatever the summation order.

The C library still selects its own variants by CPU (glibc uses FMA kernels where the CPU has FMA): the
guarantee covers x86-64 CPUs with AVX2 and FMA (every Intel core since Haswell, every AMD Zen) on the same
glibc; see docs/leaderboard.md, "Same numbers on every machine".
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Wrap angles (rad) to [-pi, pi) (basic operations only: the same bits on every CPU)."""
    out: np.ndarray = (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi
    return out


def _elementwise(fn: Callable[[float], float]) -> Callable[[np.ndarray], np.ndarray]:
    def apply(x: np.ndarray) -> np.ndarray:
        a = np.asarray(x, dtype=np.float64)
        out = np.fromiter(map(fn, a.ravel().tolist()), dtype=np.float64, count=a.size).reshape(a.shape)
        return out if out.ndim else out[()]

    apply.__name__ = fn.__name__
    apply.__doc__ = f"``math.{fn.__name__}`` of every element (float64, the input's shape)."
    return apply


sin = _elementwise(math.sin)
cos = _elementwise(math.cos)
tan = _elementwise(math.tan)
arctan = _elementwise(math.atan)

_LN2_HI = 6.93147180369123816490e-01  # ln 2 split (fdlibm): k * _LN2_HI is exact for |k| < 2**20
_LN2_LO = 1.90821492927058770002e-10
_INV_LN2 = 1.44269504088896338700e00
_EXPM1_TAYLOR = [1.0 / math.factorial(n) for n in range(13, 0, -1)]  # r^13/13! .. r/1! (Horner order)
_TANH_SATURATION = 20.0  # tanh(20) rounds to 1.0 in float64


def expm1_nonpositive(y: np.ndarray) -> np.ndarray:
    """exp(y) - 1 for y in [-2 * 20, 0] from basic operations: y = k ln 2 + r with |r| <= ln2 / 2 (Cody-Waite),
    expm1(r) by its Taylor series to r^13 (truncation below 1e-17 relative), 2^k (1 + p) - 1 rearranged as
    2^k p + (2^k - 1) (both terms exact or singly rounded)."""
    y = np.asarray(y, dtype=np.float64)
    k = np.rint(y * _INV_LN2)
    r = (y - k * _LN2_HI) - k * _LN2_LO
    p = np.zeros_like(r)
    for c in _EXPM1_TAYLOR:
        p = p * r + c
    p = p * r
    scale = np.ldexp(1.0, k.astype(np.int64))
    return scale * p + (scale - 1.0)


def tanh(x: np.ndarray) -> np.ndarray:
    """tanh from basic IEEE operations only: tanh|x| = -e / (2 + e) with e = expm1(-2|x|), sign restored; a few
    ulp from the correctly rounded value, and the same bits on every CPU."""
    x = np.asarray(x, dtype=np.float64)
    e = expm1_nonpositive(-2.0 * np.minimum(np.abs(x), _TANH_SATURATION))
    out: np.ndarray = np.copysign(-e / (2.0 + e), x)
    return out


def linear(x: np.ndarray, weight: np.ndarray, bias: np.ndarray) -> np.ndarray:
    """x (B, in) @ weight (in, out) + bias (out,), float64, accumulated input by input from the bias:
    ((b + x_0 w_0) + x_1 w_1) + ...; every operation elementwise, so no kernel choice can reorder it."""
    acc = np.repeat(np.asarray(bias, dtype=np.float64)[None, :], len(x), axis=0)
    for i in range(weight.shape[0]):
        acc += x[:, i : i + 1] * weight[i]
    return acc


def mean(values: np.ndarray) -> float:
    """Exactly rounded mean of a float array (NaN when empty)."""
    values = np.asarray(values, dtype=np.float64).ravel()
    return math.fsum(values.tolist()) / len(values) if len(values) else float("nan")
