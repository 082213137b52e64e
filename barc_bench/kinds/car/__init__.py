"""The car (``task.kind = "car"``): the paper's 5-D car, one folder in the dm_control way.

- :mod:`.layout`: the curriculum state layout (x, y, theta, v, kappa) and the BRS subsystems, defined once;
- :mod:`.kind`: :class:`CarKind`, the plug-in :class:`~barc_bench.kindbase.TaskKind` (spec tables and checks);
- :mod:`.physics`: the MuJoCo simulator :class:`~.physics.CarPhysics`, built from ``car.xml`` beside it;
- :mod:`.task`: the task logic :class:`~.task.CarTask` (observation, reward, goal, starts, video framing);
- :mod:`.model`: the analytic curriculum model ``car5d`` of the BRS;
- :mod:`.disturbances`: the car's model mismatches (velocity noise, oversteer).

Importing the package registers the kind (``import barc_bench`` does).
"""

from barc_bench.kinds.car.kind import CAR_TEST_START_SAMPLERS, CarKind
from barc_bench.spec import register_kind

register_kind(CarKind())

__all__ = ["CAR_TEST_START_SAMPLERS", "CarKind"]
