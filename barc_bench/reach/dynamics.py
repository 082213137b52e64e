"""Control-affine dynamics with box inputs, and their Hamiltonians.

``xdot = f(x) + g(x) u + g_d(x) d`` with ``u`` in the box ``[u_lo, u_hi]`` and ``d`` in ``[d_lo, d_hi]``.
``mode="reach"``: the control minimizes ``p . xdot`` (it helps reach the target) and the disturbance maximizes;
``mode="avoid"`` swaps the two.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

Array = np.ndarray
Coords = list[Array]
Entry = Array | float  # a component of f or g on the coordinates: an array, or a constant
InputMatrix = Callable[[Coords], Sequence[Sequence[Entry]]]


@dataclass(frozen=True)
class ControlAffine:
    """``f(x)``: list of ``n`` arrays; ``g(x)``, ``g_d(x)``: ``n`` lists of ``m`` arrays or scalars.

    ``x`` is a list of ``n`` coordinate arrays that broadcast against each other (e.g. :meth:`Grid.axes`).
    """

    f: Callable[[Coords], Sequence[Entry]]
    g: InputMatrix
    u_lo: Sequence[float]
    u_hi: Sequence[float]
    mode: str = "reach"
    d_lo: Sequence[float] = ()
    d_hi: Sequence[float] = ()
    g_d: InputMatrix | None = None

    def __post_init__(self) -> None:
        if self.mode not in ("reach", "avoid"):
            raise ValueError(f"mode must be 'reach' or 'avoid', got {self.mode!r}")
        if len(self.u_lo) != len(self.u_hi) or np.any(np.greater(self.u_lo, self.u_hi)):
            raise ValueError("need u_lo <= u_hi, one entry per control")
        if len(self.d_lo) != len(self.d_hi) or np.any(np.greater(self.d_lo, self.d_hi)):
            raise ValueError("need d_lo <= d_hi, one entry per disturbance")
        if len(self.d_lo) and self.g_d is None:
            raise ValueError("a disturbance box needs g_d")


@dataclass(frozen=True)
class Frozen:
    """Dynamics evaluated on fixed coordinates: drift ``f`` and input blocks ``(g, mid, half, sign)``.

    ``sign = -1`` for the player that minimizes ``p . xdot``, ``+1`` for the one that maximizes.
    """

    f: list[Entry]
    blocks: list[tuple[list[list[Entry]], list[float], list[float], float]]


def _cast(a: Entry, dtype: type) -> Entry:
    return a.astype(dtype, copy=False) if isinstance(a, np.ndarray) else float(a)


def freeze(dyn: ControlAffine, x: Coords, dtype: type = np.float64) -> Frozen:
    """Evaluate ``f`` and ``g`` once on ``x`` (the solver's grid never moves), cast to ``dtype``."""
    ctrl_sign = -1.0 if dyn.mode == "reach" else 1.0
    boxes = [(dyn.g, dyn.u_lo, dyn.u_hi, ctrl_sign)]
    if len(dyn.d_lo):
        assert dyn.g_d is not None  # __post_init__ refuses a disturbance box without g_d
        boxes.append((dyn.g_d, dyn.d_lo, dyn.d_hi, -ctrl_sign))
    blocks = []
    for g, lo, hi, sign in boxes:
        mat = [[_cast(gij, dtype) for gij in row] for row in g(x)]
        mid = [float(a + b) / 2 for a, b in zip(lo, hi, strict=True)]
        half = [float(b - a) / 2 for a, b in zip(lo, hi, strict=True)]
        blocks.append((mat, mid, half, sign))
    return Frozen([_cast(fi, dtype) for fi in dyn.f(x)], blocks)


def _is_zero(a: object) -> bool:
    return np.isscalar(a) and a == 0


def hamiltonian(fz: Frozen, p: Sequence[Array]) -> Array | float:
    """``H(x, p) = p . f + opt_u p . g u + opt_d p . g_d d`` on the frozen coordinates (the constant 0.0 when
    no term depends on ``p``).

    Over a box, ``min_u c u = c mid - |c| half`` and ``max_u c u = c mid + |c| half``.
    """
    ham: Array | float = 0.0
    for pi, fi in zip(p, fz.f, strict=True):
        if not _is_zero(fi):
            ham = ham + pi * fi
    for mat, mid, half, sign in fz.blocks:
        for j in range(len(mid)):
            terms = [p[i] * mat[i][j] for i in range(len(p)) if not _is_zero(mat[i][j])]
            if not terms:
                continue
            c = sum(terms[1:], terms[0])
            if mid[j] != 0:
                ham = ham + c * mid[j]
            if half[j] != 0:
                ham = ham + sign * half[j] * np.abs(c)
    return ham


def max_speeds(fz: Frozen) -> list[Array]:
    """Per axis and node ``alpha_i = max over inputs of |xdot_i|`` (the Lax-Friedrichs coefficients)."""
    out = []
    for i, fi in enumerate(fz.f):
        centre = fi + sum(mat[i][j] * mid[j] for mat, mid, _, _ in fz.blocks for j in range(len(mid)))
        spread = sum(np.abs(mat[i][j]) * half[j] for mat, _, half, _ in fz.blocks for j in range(len(half)))
        out.append(np.abs(centre) + spread)
    return out
