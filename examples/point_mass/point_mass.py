"""An example task kind from outside the package: a point mass on a rail that must stop at the origin.

One module holds the whole kind (CONTRIBUTING, "A new kind"): the simulator, the task logic, the curriculum
model and the kind that names them; its task file ``point_mass.toml`` and MJCF ``point_mass.xml`` lie beside
it. Importing the module registers the kind and its task: ``barc_bench/PointMass-v0`` then works with
``gymnasium.make``, the dm_control suite (``suite.load("point_mass", "nominal")``), the BRS and ``train``.

State (x, v) in m, m/s; action u, a force in N with |u| <= ``dynamics.force_limit``:
``xdot = v, vdot = u / mass``. Reward ``reward.success`` on reaching |x| <= ``goal.pos_tol``,
|v| <= ``goal.v_tol`` (success, the episode ends); leaving |x| > ``arena.half_width`` is a failure.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from gymnasium import spaces

from barc_bench.kindbase import optional_keys
from barc_bench.models.base import CurriculumModel, curriculum_settings, state_range, subsystem_grid
from barc_bench.reach.dynamics import ControlAffine
from barc_bench.reach.system import Subsystem
from barc_bench.sim.core import BatchedPhysics
from barc_bench.sim.disturbances import Disturbance
from barc_bench.spec import TaskSpec, register_kind
from barc_bench.specbase import _NUM, SpecError, _positive

STATE = ("x", "v")  # the curriculum state layout: physics, task logic and model all use it
X, V = 0, 1


class PointMassPhysics(BatchedPhysics):
    """N point masses: curriculum states are (qpos, qvel) of the slide joint; the action is the motor force."""

    state_names = STATE

    def __init__(self, spec: TaskSpec, num_envs: int, nthread: int | None = None):
        s = mujoco.MjSpec.from_file(str(spec.path.parent / spec["task"]["asset"]))
        s.option.timestep = spec["time"]["physics_dt"]
        s.body("mass").first_geom().mass = spec["dynamics"]["mass"]  # the geom's mass makes the body's
        limit = spec["dynamics"]["force_limit"]
        s.actuator("force").ctrlrange = [-limit, limit]
        super().__init__(s.compile(), num_envs, spec.substeps, nthread)
        self.force_limit = limit

    def curriculum_state(self, state: np.ndarray | None = None) -> np.ndarray:
        s = self.state if state is None else state
        return np.stack([s[..., self.qpos.start], s[..., self.qvel.start]], axis=-1)

    def set_curriculum_state(self, rows: np.ndarray, cs: np.ndarray) -> None:
        cs = np.asarray(cs, dtype=np.float64)
        full = np.tile(self.initial, (len(cs), 1))
        full[:, self.qpos.start], full[:, self.qvel.start] = cs[:, X], cs[:, V]
        self.state[rows] = full

    def controls(self, u: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        return np.clip(np.asarray(u, dtype=np.float64).reshape(-1, 1), -self.force_limit, self.force_limit)


class PointMassTask:
    """Stop at the origin; test starts: at rest at ``test_starts.count`` evenly spaced points of [-x_max, x_max]."""

    state_names = STATE
    outcome_uses_substeps = False  # success and failure are judged at the step's end
    observation_groups = (("position", 1), ("velocity", 1))
    blocked_reason = "nothing blocks a point mass"

    def __init__(self, spec: TaskSpec, goal: Any = None):
        self.spec, self.goal = spec, None  # one goal: the origin at rest
        dyn, g = spec["dynamics"], spec["goal"]
        self.half_width, self.tol = spec["arena"]["half_width"], (g["pos_tol"], g["v_tol"])
        self.success_reward = spec["reward"]["success"]
        v_lo, v_hi = state_range(spec, "v")
        self.state_low, self.state_high = np.array([-self.half_width, v_lo]), np.array([self.half_width, v_hi])
        self.action_space = spaces.Box(-dyn["force_limit"], dyn["force_limit"], (1,), dtype=np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, (2,), dtype=np.float64)

    def observe(self, physics: PointMassPhysics, rows: np.ndarray | None = None) -> np.ndarray:
        return physics.curriculum_state(physics.state if rows is None else physics.state[rows])

    def outcome(self, cs: np.ndarray, substep_cs: np.ndarray | None, controls: np.ndarray):
        failure = np.abs(cs[:, X]) > self.half_width
        success = (np.abs(cs[:, X]) <= self.tol[0]) & (np.abs(cs[:, V]) <= self.tol[1]) & ~failure
        return np.where(success, self.success_reward, 0.0), success, failure

    def start_blocked(self, cs: np.ndarray) -> np.ndarray:
        return np.zeros(len(cs), dtype=bool)

    def test_starts(self) -> np.ndarray:
        t = self.spec["test_starts"]
        x = np.linspace(-t["x_max"], t["x_max"], t["count"])
        return np.stack([x, np.zeros_like(x)], axis=1)

    def default_starts(self) -> np.ndarray:
        return self.test_starts()

    def goal_state(self) -> np.ndarray:
        return np.zeros(2)

    # rendering: the side camera sees the whole rail
    def configure_renderer(self, renderer: Any) -> None:
        pass

    def world_point(self, cs: np.ndarray) -> np.ndarray:
        return np.array([cs[X], 0.0, 0.0])

    def video_decorations(self) -> list[tuple]:
        return []

    def video_framing(self, states: np.ndarray) -> None:
        return None

    def render(self, renderer: Any, state: np.ndarray) -> np.ndarray:
        return renderer.render(state)


def build_point_mass_model(spec: TaskSpec) -> CurriculumModel:
    """The analytic model: one 2-D subsystem (x, v) with xdot = v, vdot = u / mass."""
    mass, limit, half = spec["dynamics"]["mass"], spec["dynamics"]["force_limit"], spec["arena"]["half_width"]
    v_lo, v_hi = state_range(spec, "v")
    lo, hi, periodic = np.array([-half, v_lo]), np.array([half, v_hi]), (False, False)

    def build(ranges: Any) -> ControlAffine:
        return ControlAffine(f=lambda x: [x[1], 0.0], g=lambda x: [[0.0], [1.0 / mass]], u_lo=[-limit], u_hi=[limit])

    grid = subsystem_grid(spec, "x_v", (X, V), lo, hi, periodic)
    return CurriculumModel(
        name="point_mass",
        spec=spec,
        state_names=STATE,
        control_names=("force",),
        state_lo=lo,
        state_hi=hi,
        periodic=periodic,
        control_lo=np.array([-limit]),
        control_hi=np.array([limit]),
        f=lambda s, a: np.stack([s[:, V], a[:, 0] / mass], axis=1),
        subsystems=(Subsystem("x_v", (X, V), grid, (), build),),
        **curriculum_settings(spec, STATE),
    )


def _check(where: str, data: dict) -> None:
    _positive(where, data, ["dynamics.mass", "dynamics.force_limit", "arena.half_width", "goal.pos_tol"])
    _positive(where, data, ["goal.v_tol", "test_starts.count", "test_starts.x_max"])
    if data["test_starts"]["x_max"] > data["arena"]["half_width"]:
        raise SpecError(f"{where}: key 'test_starts.x_max' puts test starts outside the arena")


class PointMassKind:
    """The kind: its data (spec tables, layout) and the builders of its parts."""

    name = "point_mass"
    state = STATE
    subsystems = ("x_v",)
    models = ("point_mass",)
    default_task = "PointMass"
    tables = {
        "dynamics": {"mass": _NUM, "force_limit": _NUM},
        "arena": {"half_width": _NUM},
        "goal": {"pos_tol": _NUM, "v_tol": _NUM},
        "reward": {"success": _NUM},
        "test_starts": {"count": int, "x_max": _NUM},
    }
    optional = optional_keys(state, subsystems, {"curriculum.range.v"})
    legend = "green: goal  blue: the mass"
    disturbances: dict[str, type[Disturbance]] = {"none": Disturbance}  # the nominal system only

    def check(self, where: str, data: dict) -> None:
        _check(where, data)

    def physics(self, spec: TaskSpec, num_envs: int, nthread: int | None) -> PointMassPhysics:
        return PointMassPhysics(spec, num_envs, nthread)

    def task_class(self) -> type[PointMassTask]:
        return PointMassTask

    def model(self, name: str, spec: TaskSpec) -> CurriculumModel:
        return build_point_mass_model(spec)


register_kind(PointMassKind(), tasks=Path(__file__).parent)
