"""The planar quadrotor kind (``task.kind = "planar_quad"``): the paper's 6-D quad with eight rangefinders,
a plug-in :class:`~barc_bench.kindbase.TaskKind`.

Its spec tables, their checks, and the builders of its parts (imported when first built).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from barc_bench.kindbase import optional_keys
from barc_bench.kinds.planar_quad.layout import STATE, SUBSYSTEMS
from barc_bench.sim.disturbances import ControlNoise, Disturbance
from barc_bench.specbase import _LIST, _NUM, SpecError, _numbers, _positive

if TYPE_CHECKING:
    from barc_bench.kinds.planar_quad.physics import QuadPhysics
    from barc_bench.kinds.planar_quad.task import QuadTask
    from barc_bench.models.base import CurriculumModel
    from barc_bench.spec import TaskSpec

_QUAD_TABLES: dict[str, dict[str, Any]] = {
    "dynamics": {
        "mass": _NUM,
        "inertia": _NUM,
        "arm": _NUM,
        "gravity": _NUM,
        "drag_v": _NUM,
        "drag_phi": _NUM,
        "thrust_to_weight": _NUM,
        "action_limit": _NUM,
    },
    "arena": {"walls": _LIST, "body_radius": _NUM, "obstacles": _LIST},
    "sensors": {"count": int, "max_range": _NUM},
    "goal": {"region": _LIST},
    "start": {"state": _LIST, "speed_bound": _NUM, "omega_bound": _NUM},
    "reward": {"control_cost": _NUM, "goal_bonus": _NUM, "dense_goal_cost": _NUM},
}


def _check_planar_quad(where: str, data: dict[str, Any]) -> None:
    """The planar quadrotor kind's value checks."""
    _positive(
        where,
        data,
        [
            "dynamics.mass",
            "dynamics.inertia",
            "dynamics.arm",
            "dynamics.gravity",
            "dynamics.thrust_to_weight",
            "dynamics.action_limit",
            "arena.body_radius",
            "sensors.count",
            "sensors.max_range",
            "start.speed_bound",
            "start.omega_bound",
        ],
    )
    _positive(where, data, ["dynamics.drag_v", "dynamics.drag_phi"], allow_zero=True)
    x0, x1, y0, y1 = _numbers(where, "arena.walls", data["arena"]["walls"], 4)
    if not (x0 < x1 and y0 < y1):
        raise SpecError(f"{where}: key 'arena.walls' must be [x_min, x_max, y_min, y_max] with min < max")
    for i, row in enumerate(data["arena"]["obstacles"]):
        _, _, r = _numbers(where, f"arena.obstacles[{i}]", row, 3)
        if r <= 0:
            raise SpecError(f"{where}: key 'arena.obstacles[{i}]' needs a positive radius, got {r}")
    g = _numbers(where, "goal.region", data["goal"]["region"], 4)
    if not (x0 <= g[0] < g[1] <= x1 and y0 <= g[2] < g[3] <= y1):
        raise SpecError(f"{where}: key 'goal.region' {g} must be a non-empty box inside the walls {[x0, x1, y0, y1]}")
    _numbers(where, "start.state", data["start"]["state"], 6)


class PlanarQuadKind:
    """The planar quadrotor: state (x, vx, y, vy, phi, omega), BRS subsystems (vx, phi), (vy, phi), x, y, omega."""

    name = "planar_quad"
    state = STATE
    subsystems = SUBSYSTEMS
    models = ("quad6d",)
    default_task = "PlanarQuad"
    tables = _QUAD_TABLES
    optional = optional_keys(state, subsystems, {f"curriculum.range.{n}" for n in ("vx", "vy", "omega")})
    legend = "green: goal box  red: obstacles  yellow: rangefinders  orange dots: path"
    # velocity noise and oversteer are the car's
    disturbances: dict[str, type[Disturbance]] = {"none": Disturbance, "control_noise": ControlNoise}

    def check(self, where: str, data: dict[str, Any]) -> None:
        _check_planar_quad(where, data)

    def physics(self, spec: TaskSpec, num_envs: int, nthread: int | None) -> QuadPhysics:
        from barc_bench.kinds.planar_quad.physics import QuadPhysics

        return QuadPhysics(spec, num_envs, nthread)

    def task_class(self) -> type[QuadTask]:
        from barc_bench.kinds.planar_quad.task import QuadTask

        return QuadTask

    def model(self, name: str, spec: TaskSpec) -> CurriculumModel:
        from barc_bench.kinds.planar_quad.model import build_quad6d

        return build_quad6d(spec)
