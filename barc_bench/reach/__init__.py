"""Hamilton-Jacobi reachability: grids, control-affine dynamics, level-set solver, decomposed BRSs."""

from barc_bench.reach.brs import ReachableSet, expand_backwards
from barc_bench.reach.dynamics import ControlAffine
from barc_bench.reach.grid import Grid
from barc_bench.reach.solver import solve

__all__ = ["ControlAffine", "Grid", "ReachableSet", "expand_backwards", "solve"]
