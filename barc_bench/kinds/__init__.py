"""The built-in task kinds, one folder each in the dm_control way (:class:`~barc_bench.kindbase.TaskKind`):
:mod:`.car` and :mod:`.planar_quad`, each with its layout, kind, physics and MJCF, task logic, curriculum
model and disturbances. Importing this package registers them; ``import barc_bench`` does.

A kind from outside the package is one module (or folder) of the same form: a class with the members of
:class:`~barc_bench.kindbase.TaskKind`, registered with ``barc_bench.spec.register_kind(Kind(), tasks=<folder
of its TOML files>)``. CONTRIBUTING ("Add a task kind") walks through one, and ``tests/test_toy_kind.py``
trains it.
"""

from barc_bench.kinds import car, planar_quad
from barc_bench.kinds.car import CAR_TEST_START_SAMPLERS, CarKind
from barc_bench.kinds.planar_quad import PlanarQuadKind

__all__ = ["CAR_TEST_START_SAMPLERS", "CarKind", "PlanarQuadKind", "car", "planar_quad"]
