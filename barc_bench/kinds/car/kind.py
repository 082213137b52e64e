"""The car kind (``task.kind = "car"``): the paper's 5-D car, a plug-in :class:`~barc_bench.kindbase.TaskKind`:
its spec tables, their checks, and the builders of its parts (imported when first built, so validating a spec
needs no MuJoCo)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from barc_bench.kindbase import optional_keys
from barc_bench.kinds.car.disturbances import Oversteer, VelocityNoise
from barc_bench.kinds.car.layout import STATE, SUBSYSTEMS
from barc_bench.sim.disturbances import ControlNoise, Disturbance
from barc_bench.specbase import _LIST, _NUM, DERIVED, SpecError, _numbers, _positive

if TYPE_CHECKING:
    from barc_bench.kinds.car.physics import CarPhysics
    from barc_bench.kinds.car.task import CarTask
    from barc_bench.models.base import CurriculumModel
    from barc_bench.spec import TaskSpec

# How a car task draws its test starts (``test_starts.sampler``): "oversample" (default) keeps the first
# ``count`` in-box points of oversized batches; "released" is the released code's batch acceptance (batches of
# ``count`` from numpy's legacy RandomState(seed), every in-box point of a batch kept: more than ``count``).
CAR_TEST_START_SAMPLERS = ("oversample", "released")

_CAR_TABLES: dict[str, dict[str, Any]] = {
    "dynamics": {
        "accel_limit": _NUM,
        "kappa_rate_limit": _NUM,
        "v_limit": _NUM,
        "kappa_limit": _NUM,
        "wheelbase": _NUM,
        "chassis_mass": _NUM,
        "chassis_yaw_inertia": _NUM,
        "drive_gain": _NUM,
        "lateral_gain": _NUM,
        "steer_kp": _NUM,
        "steer_kv": _NUM,
        "steer_inertia": _NUM,
    },
    "arena": {"half_width": _NUM},
    "goal": {"pos_tol": _NUM, "v_tol": _NUM, "theta_tol": _NUM, "theta_range": _LIST, "v_range": _LIST},
    "reward": {"success": _NUM},
    "test_starts": {
        "count": int,
        "seed": int,
        "angle_halfwidth": _NUM,
        "radius_max": _NUM,
        "box_half": _NUM,
        "heading_halfwidth": _NUM,
    },
}


def _check_car(where: str, data: dict[str, Any]) -> None:
    """The car kind's value checks."""
    p = data["protocol"]
    if len(p.get("goals", [])) != len(p["seeds"]):
        raise SpecError(f"{where}: key 'protocol.goals' needs one (theta_g, v_g) per seed")
    _positive(where, data, [f"dynamics.{k}" for k in _CAR_TABLES["dynamics"]])
    _positive(
        where,
        data,
        [
            "arena.half_width",
            "goal.pos_tol",
            "goal.v_tol",
            "goal.theta_tol",
            "test_starts.count",
            "test_starts.radius_max",
            "test_starts.box_half",
            "test_starts.angle_halfwidth",
            "test_starts.heading_halfwidth",
        ],
    )
    for key in ("theta_range", "v_range"):
        lo, hi = _numbers(where, f"goal.{key}", data["goal"][key], 2)
        if lo > hi:
            raise SpecError(f"{where}: key 'goal.{key}' must be [lo, hi] with lo <= hi, got {[lo, hi]}")
    for i, g in enumerate(p.get("goals", [])):
        _numbers(where, f"protocol.goals[{i}]", g, 2)
    if not isinstance(data["arena"].get("failure", True), bool):
        raise SpecError(f"{where}: key 'arena.failure' must be true or false")
    if not isinstance(data["goal"].get("conditioned", False), bool):
        raise SpecError(f"{where}: key 'goal.conditioned' must be true or false")
    sampler = data["test_starts"].get("sampler", "oversample")
    if sampler not in CAR_TEST_START_SAMPLERS:
        known = list(CAR_TEST_START_SAMPLERS)
        raise SpecError(f"{where}: key 'test_starts.sampler' is {sampler!r}; known: {known}")
    cur = data.get("curriculum", {})
    # "derived" says Car-v0's choice explicitly (a variant of CarReleased cannot delete an inherited key)
    for key in ("v_limit", "heading_rate_limit"):
        if key == "heading_rate_limit" and cur.get(key) == DERIVED:
            continue
        if key in cur and not (isinstance(cur[key], _NUM) and not isinstance(cur[key], bool) and cur[key] > 0):
            raise SpecError(f"{where}: key 'curriculum.{key}' must be a positive number, got {cur[key]!r}")
    if "speed_range" in cur and cur["speed_range"] != DERIVED:
        lo, hi = _numbers(where, "curriculum.speed_range", cur["speed_range"], 2)
        if lo > hi:
            raise SpecError(f"{where}: key 'curriculum.speed_range' must be [lo, hi] with lo <= hi, got {[lo, hi]}")


class CarKind:
    """The car: state (x, y, theta, v, kappa), BRS subsystems (x, theta), (y, theta), v, kappa."""

    name = "car"
    state = STATE
    subsystems = SUBSYSTEMS
    models = ("car5d",)
    default_task = "Car"
    tables = _CAR_TABLES
    # the curriculum model may keep other control bounds than the env (CarWideControl), and take the released
    # code's BRS choices (CarReleased: fixed speed and heading-rate bounds, a v grid of its own); the env may
    # drop the arena failure and draw its test starts as the released code did (CarReleased)
    optional = optional_keys(
        state,
        subsystems,
        {
            "protocol.goals",
            "curriculum.accel_limit",
            "curriculum.kappa_rate_limit",
            "curriculum.kappa_limit",
            "curriculum.v_limit",
            "curriculum.speed_range",
            "curriculum.heading_rate_limit",
            "arena.failure",
            "goal.conditioned",
            "test_starts.sampler",
        },
    )
    legend = "green: goal (disc: tolerance, arrow: heading)  orange dots: path  red: arena wall"
    # the model mismatches its physics and actions support (velocity noise shifts the drive speed; oversteer
    # scales the curvature-rate command)
    disturbances: dict[str, type[Disturbance]] = {
        "none": Disturbance,
        "velocity_noise": VelocityNoise,
        "control_noise": ControlNoise,
        "oversteer": Oversteer,
    }

    def check(self, where: str, data: dict[str, Any]) -> None:
        _check_car(where, data)

    def physics(self, spec: TaskSpec, num_envs: int, nthread: int | None) -> CarPhysics:
        from barc_bench.kinds.car.physics import CarPhysics

        return CarPhysics(spec, num_envs, nthread)

    def task_class(self) -> type[CarTask]:
        from barc_bench.kinds.car.task import CarTask

        return CarTask

    def model(self, name: str, spec: TaskSpec) -> CurriculumModel:
        from barc_bench.kinds.car.model import build_car5d

        return build_car5d(spec)
