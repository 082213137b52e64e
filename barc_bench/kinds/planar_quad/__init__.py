"""The planar quadrotor (``task.kind = "planar_quad"``): the paper's 6-D quad with eight rangefinders, one
folder in the dm_control way.

- :mod:`.layout`: the curriculum state layout (x, vx, y, vy, phi, omega) and the BRS subsystems, defined once;
- :mod:`.kind`: :class:`PlanarQuadKind`, the plug-in :class:`~barc_bench.kindbase.TaskKind`;
- :mod:`.physics`: the MuJoCo simulator :class:`~.physics.QuadPhysics`, built from ``planar_quad.xml`` beside it;
- :mod:`.task`: the task logic :class:`~.task.QuadTask`;
- :mod:`.model`: the analytic curriculum model ``quad6d`` of the BRS;
- :mod:`.geometry`: where an episode ends (the gap to the obstacles, the distance to the goal region).

Importing the package registers the kind (``import barc_bench`` does).
"""

from barc_bench.kinds.planar_quad.kind import PlanarQuadKind
from barc_bench.spec import register_kind

register_kind(PlanarQuadKind())

__all__ = ["PlanarQuadKind"]
