"""The task kinds (``task.kind`` of a spec), each one :class:`TaskKind`: its parts, state layout, spec tables
and value checks, named in one place (:data:`KINDS`)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from barc_bench.specbase import _LIST, _NUM, SpecError, _numbers, _positive

if TYPE_CHECKING:
    from barc_bench.spec import TaskSpec


@dataclass(frozen=True)
class TaskKind:
    """One kind of task (``task.kind`` of a spec), its parts named in one place: the MuJoCo simulator
    (``barc_bench.sim``), the task logic (``barc_bench.envs``: observation, reward, starts, episode end), the
    curriculum models it offers (``barc_bench.models``), its state layout, and the spec tables it needs.
    The MJCF file is the spec's ``task.asset`` (``assets/``). Parts are ``module:name``, imported on use."""

    name: str
    state: tuple[str, ...]  # curriculum state, in order: sim, task and model all use this layout
    physics: str
    task: str
    models: tuple[str, ...]
    subsystems: tuple[str, ...]  # BRS subsystems of its models: keys of ``[curriculum.grid]``
    tables: dict[str, dict[str, Any]]  # required keys and their types, per table
    optional: frozenset[str]  # keys a spec may add (dotted), beyond the common optional ones
    check: Callable[[str, dict], None]  # the kind's value checks of a spec (where, data); SpecError names the key

    def load(self, part: str) -> Any:
        """The ``physics`` or ``task`` class (imported now)."""
        import importlib

        module, attr = getattr(self, part).split(":")
        return getattr(importlib.import_module(module), attr)


_CURRICULUM_OPTIONAL = frozenset(
    {
        "task.suite_task",
        "ppo.gamma",
        "curriculum.model",
        "curriculum.horizon",
        "curriculum.mode",
        "curriculum.scheme",
        "curriculum.dtype",
        "curriculum.sampler",
        "curriculum.certify",
        "curriculum.target",
    }
)


def _kind(
    name: str,
    state: tuple[str, ...],
    physics: str,
    task: str,
    models: tuple[str, ...],
    subsystems: tuple[str, ...],
    tables: dict,
    extra: set[str],
    check: Callable[[str, dict], None],
) -> TaskKind:
    optional = (
        _CURRICULUM_OPTIONAL
        | {f"curriculum.radius.{n}" for n in state}
        | {f"curriculum.grid.{n}" for n in subsystems}
        | extra
    )
    return TaskKind(name, state, physics, task, models, subsystems, tables, frozenset(optional), check)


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


def _check_car(where: str, data: dict) -> None:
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
    sampler = data["test_starts"].get("sampler", "oversample")
    if sampler not in CAR_TEST_START_SAMPLERS:
        known = list(CAR_TEST_START_SAMPLERS)
        raise SpecError(f"{where}: key 'test_starts.sampler' is {sampler!r}; known: {known}")
    cur = data.get("curriculum", {})
    for key in ("v_limit", "heading_rate_limit"):
        if key in cur and not (isinstance(cur[key], _NUM) and not isinstance(cur[key], bool) and cur[key] > 0):
            raise SpecError(f"{where}: key 'curriculum.{key}' must be a positive number, got {cur[key]!r}")
    if "speed_range" in cur:
        lo, hi = _numbers(where, "curriculum.speed_range", cur["speed_range"], 2)
        if lo > hi:
            raise SpecError(f"{where}: key 'curriculum.speed_range' must be [lo, hi] with lo <= hi, got {[lo, hi]}")


def _check_planar_quad(where: str, data: dict) -> None:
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


KINDS: dict[str, TaskKind] = {
    "car": _kind(
        "car",
        ("x", "y", "theta", "v", "kappa"),
        "barc_bench.sim.car:CarPhysics",
        "barc_bench.envs.car_task:CarTask",
        ("car5d",),
        ("x_theta", "y_theta", "v", "kappa"),
        _CAR_TABLES,
        # the curriculum model may keep other control bounds than the env (CarWideControl), and take the
        # released code's BRS choices (CarReleased: fixed speed and heading-rate bounds, a v grid of its own);
        # the env may drop the arena failure and draw its test starts as the released code did (CarReleased)
        {
            "protocol.goals",
            "curriculum.accel_limit",
            "curriculum.kappa_rate_limit",
            "curriculum.kappa_limit",
            "curriculum.v_limit",
            "curriculum.speed_range",
            "curriculum.heading_rate_limit",
            "arena.failure",
            "test_starts.sampler",
        },
        _check_car,
    ),
    "planar_quad": _kind(
        "planar_quad",
        ("x", "vx", "y", "vy", "phi", "omega"),
        "barc_bench.sim.quad:QuadPhysics",
        "barc_bench.envs.quad_task:QuadTask",
        ("quad6d",),
        ("vx_phi", "vy_phi", "x", "y", "omega"),
        {
            "dynamics": {
                "mass": _NUM,
                "inertia": _NUM,
                "arm": _NUM,
                "gravity": _NUM,
                "drag_v": _NUM,
                "drag_phi": _NUM,
                "thrust_to_weight": _NUM,
            },
            "arena": {"walls": _LIST, "body_radius": _NUM, "obstacles": _LIST},
            "sensors": {"count": int, "max_range": _NUM},
            "goal": {"region": _LIST},
            "start": {"state": _LIST, "speed_bound": _NUM, "omega_bound": _NUM},
            "reward": {"control_cost": _NUM, "goal_bonus": _NUM, "dense_goal_cost": _NUM},
        },
        {f"curriculum.range.{n}" for n in ("vx", "vy", "omega")},  # grid ranges of unbounded states
        _check_planar_quad,
    ),
}


def task_kind(spec_or_kind: TaskSpec | str) -> TaskKind:
    """The :class:`TaskKind` of a spec (or a kind name); ValueError naming the known kinds."""
    name = spec_or_kind if isinstance(spec_or_kind, str) else spec_or_kind.kind
    if name not in KINDS:
        raise ValueError(f"unknown task kind {name!r}; known: {sorted(KINDS)}")
    return KINDS[name]


# How a car task draws its test starts (``test_starts.sampler``): "oversample" (default) keeps the first
# ``count`` in-box points of oversized batches; "released" is the released code's batch acceptance (batches of
# ``count`` from numpy's legacy RandomState(seed), every in-box point of a batch kept: more than ``count``).
CAR_TEST_START_SAMPLERS = ("oversample", "released")
