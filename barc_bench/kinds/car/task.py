"""The car task: goal, observation, reward and termination, test starts (:class:`CarTask` is its spec).

All functions are vectorized over a batch of curriculum states ``(k, 5)`` in the layout
``barc_bench.kinds.car.layout.STATE`` = (x, y, theta, v, kappa).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from gymnasium import spaces

from barc_bench import numerics
from barc_bench.kinds.car.layout import KAPPA as _KAPPA
from barc_bench.kinds.car.layout import STATE
from barc_bench.kinds.car.layout import THETA as _THETA
from barc_bench.kinds.car.layout import V as _V
from barc_bench.kinds.car.layout import X as _X
from barc_bench.kinds.car.layout import Y as _Y
from barc_bench.kinds.car.physics import CarPhysics
from barc_bench.numerics import wrap_angle
from barc_bench.spec import TaskSpec

if TYPE_CHECKING:
    from barc_bench.envs.render import StateRenderer


# Observation-space headroom over the set-point limits of v and kappa: the observed v and kappa are the
# physical (servo-tracked) ones, which overshoot the set-points (held within +-v_limit, +-kappa_limit)
# slightly in transients; 5 % covers that. The bound is declared only, never clipped.
OBS_HEADROOM = 1.05
# Test starts are drawn in batches of this many times test_starts.count candidates, of which those inside
# the box [-box_half, box_half]^2 are kept in draw order until there are count. The starts depend on it
# (it fixes the RNG draw sequence): changing it changes the test starts, a new task version.
START_OVERSAMPLE = 4
# Video drawing only (m): the goal arrow's length, width and height above the floor; the height of the
# drawn trajectory point; the framing margin around rollout and goal, and the smallest half extent framed.
GOAL_ARROW_LENGTH, GOAL_ARROW_WIDTH, GOAL_ARROW_Z = 0.6, 0.08, 0.05
GOAL_ARROW_RGBA = (0.05, 0.6, 0.15, 1.0)
TRACE_Z = 0.03
FRAME_MARGIN, FRAME_MIN_HALF = 0.6, 1.0


class CarTask:
    """The 5D car: reach the origin with a goal heading and speed, from "behind the goal".

    Ids: ``barc_bench/Car-v0`` and its model-mismatch variants (table below). Task numbers are cited by their
    key in ``tasks/car.toml`` (the variants' files override a few), with car.toml's value in parentheses.

    **Dynamics.** A MuJoCo car (``car.xml``, compiled by :func:`barc_bench.kinds.car.physics.build_car_model`)
    with its origin at the rear axle and a steered front axle ``dynamics.wheelbase`` (0.25 m) ahead. Planar
    joints move the chassis; a velocity servo holds the rear axle's forward speed at a speed set-point, a
    position servo holds the steering angle delta at a set-point, and lateral no-slip servos at both axles
    keep the wheels rolling (finite gains: some slip and lag). The curvature is kappa = tan(delta) / wheelbase.
    Each env step holds the controls for ``time.control_dt / time.physics_dt`` physics steps (0.1 s / 0.005 s
    = 20, implicitfast integrator).

    **Action space.** ``Box(-high, high, (2,), float32)``; actions outside it are clipped (a wrong shape, NaN
    or inf raises ``ValueError``).

    | Index | Action | Range | Unit |
    |-------|--------|-------|------|
    | 0 | a_v: rate of the speed set-point | +-``dynamics.accel_limit`` (2) | m/s^2 |
    | 1 | a_kappa: rate of the curvature set-point | +-``dynamics.kappa_rate_limit`` (0.5) | 1/(m s) |

    The set-points themselves stay within ``dynamics.v_limit`` (+-2 m/s) and ``dynamics.kappa_limit``
    (+-1 1/m): a rate that would cross a limit within the step is cut so the set-point lands on it.

    **Observation.** ``Box((6,), float64)``, of the physical (servo-tracked) state at the step end; the goal
    is not observed (it is fixed per environment, see ``goal`` below).

    | Index | Observation | Declared bounds | Unit |
    |-------|-------------|-----------------|------|
    | 0 | x, rear-axle position | unbounded | m |
    | 1 | y, rear-axle position | unbounded | m |
    | 2 | cos theta (heading) | [-1, 1] | - |
    | 3 | sin theta | [-1, 1] | - |
    | 4 | v, rear-axle forward speed | +-``OBS_HEADROOM`` (1.05) x ``dynamics.v_limit`` | m/s |
    | 5 | kappa, curvature tan(delta) / wheelbase | +-``OBS_HEADROOM`` x ``dynamics.kappa_limit`` | 1/m |

    The bounds are declared, never clipped. Curriculum states (``curriculum_state()``, ``options["state"]``)
    are (x, y, theta, v, kappa) in m, m, rad (wrapped to [-pi, pi)), m/s, 1/m: ``barc_bench.kinds.car.layout.STATE``.

    **Reward.** ``reward.success`` (1.0) on the step that reaches the goal, 0 on every other step (a
    failure costs nothing). The goal is reached when, at the step's end state, ``||(x, y)|| <= goal.pos_tol``
    (0.1 m), ``|wrap(theta - theta_g)| <= goal.theta_tol`` (0.1 rad) and ``|v - v_g| <= goal.v_tol``
    (0.1 m/s), kappa free, and the step is not a failure.

    **Starting state.** ``reset()`` draws one of the ``test_starts.count`` (100) fixed starts uniformly with
    the env's RNG (:meth:`test_starts`; they depend on the goal): from RNG seed ``test_starts.seed`` (2018),
    positions at polar angle within ``test_starts.angle_halfwidth`` (pi/4) of theta_g + pi and radius in
    (0, ``test_starts.radius_max``] (4.243 m), kept if inside [-``test_starts.box_half``, ``box_half``]^2
    (3 m); heading within ``test_starts.heading_halfwidth`` (pi/4) of theta_g; v = kappa = 0.
    ``reset(options={"state": s})`` starts exactly at curriculum state ``s``, which must satisfy
    ``|x|, |y| <= arena.half_width`` (5 m), theta in [-pi, pi], ``|v| <= dynamics.v_limit``,
    ``|kappa| <= dynamics.kappa_limit``; the car is placed rolling without slip, servos at their set-points.

    **Episode end.**

    | Kind | Condition | ``info`` |
    |------|-----------|----------|
    | terminated | the goal is reached (above) | ``is_success`` |
    | terminated | failure: ``max(|x|, |y|) > arena.half_width`` (5 m) at the step end | ``is_failure`` |
    | truncated | ``time.horizon`` (200) steps, = 20 s (``max_episode_steps``) | - |

    A failing step is never a success. Stepping a terminated episode raises ``RuntimeError``.

    **Variants** (all ``-v0``; the curriculum model stays nominal). Control disturbances act on the clipped
    action; the set-point limits still hold.

    | Id | Change from Car-v0 (numbers from its ``tasks/`` file) |
    |----|--------------------|
    | CarVelocityNoise-v0 | speed noise d_v ~ N(``disturbance.mean``, ``disturbance.std``) = N(0, 1) m/s (1) |
    | CarControlBias-v0 | d ~ N(``disturbance.mean``, ``disturbance.std``) = N(0.3, 0.2) added to both actions (2) |
    | CarControlNoise-v0 | d ~ N(0, 0.05) added to both actions (2) |
    | CarOversteer-v0 | a_kappa is multiplied by ``disturbance.kappa_rate_scale`` (1.5) |
    | CarWideControl-v0 | ``dynamics``: ``accel_limit`` 10, ``kappa_rate_limit`` 10, ``kappa_limit`` 4 (3) |
    | CarReleased-v1 | the released code's car (5): wide bounds, 0.099 s step, no arena failure, its goal |
    | CarReleasedGoals-v0 | CarReleased with car.toml's five protocol goals |
    | CarGoal-v0 | Car-v0, goal-conditioned (6): the goal observed, a new one drawn per episode |
    | CarReleasedPaperEnv-v0 | CarReleased with car.toml's bounds, step and arena failure (an ablation) |
    | CarReleasedPaperBRS-v0 | CarReleased with Car-v0's BRS model (an ablation) |

    (1) added to the speed for each step's propagation and removed after it: it moves x, y, theta but is
    never seen in v. (2) one draw per action component and step, in that component's unit. (3) the
    curriculum model keeps car.toml's bounds (2, 0.5, 1; ``[curriculum]`` of car_wide_control.toml).
    (5) CarWideControl's bounds and ``v_limit`` 10; ``arena.failure`` false; the released goal (-0.3691,
    0.4524) and its 153 test starts (``test_starts.sampler``); the released BRS model. Each switch is listed in
    ``tasks/car_released.toml`` and ``studies/released/README.md``. (6) ``goal.conditioned``: the observation
    gains [cos theta_g, sin theta_g, v_g]; ``reset`` draws (theta_g, v_g) uniformly from ``goal.theta_range``
    x ``goal.v_range`` with the env's RNG before the start (or takes ``options={"goal": g}``) and returns it in
    ``info["goal"]``; the protocol scores one agent on seed k's goal ``protocol.goals[k]`` as Car-v0's.
    ``gymnasium.make_vec`` vectorizes it with gymnasium's ``SyncVectorEnv``.

    **Arguments** of ``gymnasium.make(id, ...)``:

    | Argument | Default | Meaning |
    |----------|---------|---------|
    | ``goal`` | ``protocol.goals[0]`` = (-2.1663, 0.5729) | the goal (theta_g, v_g) in (rad, m/s) (4) |
    | ``render_mode`` | None | None or ``"rgb_array"`` (offscreen) |
    | ``width``, ``height`` | 480, 480 | frame size in pixels |
    | ``camera`` | None: ``"top"`` | a camera of the model: ``"top"`` or ``"goal_close"`` |
    | ``max_episode_steps`` | ``time.horizon`` | gymnasium's step limit (truncation) |

    (4) within ``goal.theta_range`` x ``goal.v_range`` ([-pi, pi] x [0.1, 1.0]), else ``ValueError``.
    ``gymnasium.make_vec(id, num_envs=N)`` (the native :class:`~barc_bench.envs.vector.BarcVectorEnv`) takes
    ``goal``, ``max_episode_steps``, ``render_mode``, ``autoreset_mode`` (``SAME_STEP`` or ``DISABLED``)
    and ``nthread`` (stepping threads; default one per core, at most N). Other keywords (beyond gymnasium's
    own) raise ``TypeError``.

    **Version history.**

    - v0: initial release. Car-v0 is the paper's car (section V-A and appendix); CarVelocityNoise,
      CarControlBias and CarOversteer are the appendix's model-mismatch variants; CarControlNoise is a variant
      of the paper authors' released code, not in the paper; CarWideControl has the released code's control
      authority (its actions were unclipped), not in the paper.
    """

    state_names = STATE
    outcome_uses_substeps = False  # outcome() judges the step's end state only
    blocked_reason = "no car start is blocked (start_blocked is all False)"
    # the observation's named parts, in order (dm_control suite observations: ``barc_bench.envs.suite``)
    observation_groups: tuple[tuple[str, int | None], ...] = (
        ("position", 2),
        ("heading", 2),
        ("speed", 1),
        ("curvature", 1),
    )

    def __init__(self, spec: TaskSpec, goal: tuple[float, float] | None = None):
        self.spec = spec
        g, dyn, arena = spec["goal"], spec["dynamics"], spec["arena"]
        self.goal = self.checked_goal(spec["protocol"]["goals"][0] if goal is None else goal)
        # a goal-conditioned task (``goal.conditioned``, CarGoal): the goal is observed, and the gymnasium env
        # draws a new one for every episode (:meth:`sample_goal`, :meth:`set_goal`)
        self.conditioned = bool(g.get("conditioned", False))
        if self.conditioned:
            self.observation_groups = (*self.observation_groups, ("goal", 3))
        self.half_width = arena["half_width"]
        # ``arena.failure`` = false (CarReleased): leaving the arena ends nothing, as in the released code
        self.arena_failure = bool(arena.get("failure", True))
        self.success_reward = spec["reward"]["success"]
        self.tol = (g["pos_tol"], g["theta_tol"], g["v_tol"])
        # Curriculum-state bounds accepted by reset (theta is periodic: [-pi, pi]).
        bound = {
            "x": self.half_width,
            "y": self.half_width,
            "theta": np.pi,
            "v": dyn["v_limit"],
            "kappa": dyn["kappa_limit"],
        }
        self.state_high = np.array([bound[n] for n in self.state_names])
        self.state_low = -self.state_high
        a_hi = np.array([dyn["accel_limit"], dyn["kappa_rate_limit"]], dtype=np.float32)
        self.action_space = spaces.Box(-a_hi, a_hi, dtype=np.float32)
        # x, y are unbounded (a terminal step may leave the arena, velocity noise is unbounded);
        # v, kappa get OBS_HEADROOM over the set-point limits for servo transients.
        o_hi = np.array([np.inf, np.inf, 1.0, 1.0, OBS_HEADROOM * dyn["v_limit"], OBS_HEADROOM * dyn["kappa_limit"]])
        o_lo = -o_hi
        if self.conditioned:  # the goal's cos theta_g, sin theta_g and v_g
            v_lo, v_hi = g["v_range"]
            o_lo, o_hi = np.concatenate([o_lo, [-1.0, -1.0, v_lo]]), np.concatenate([o_hi, [1.0, 1.0, v_hi]])
        self.observation_space = spaces.Box(o_lo, o_hi, dtype=np.float64)

    def checked_goal(self, goal: Any) -> tuple[float, float]:
        """``goal`` as (theta_g, v_g) floats; ValueError unless two finite numbers within ``goal.theta_range`` x
        ``goal.v_range``."""
        values = tuple(float(v) for v in np.asarray(goal, np.float64).reshape(-1))
        if len(values) != 2 or not all(np.isfinite(values)):
            raise ValueError(f"goal must be (theta_g, v_g), got {values}")
        g = self.spec["goal"]
        (th_lo, th_hi), (v_lo, v_hi) = g["theta_range"], g["v_range"]
        if not (th_lo <= values[0] <= th_hi):
            raise ValueError(f"goal theta_g={values[0]} outside [{th_lo}, {th_hi}]")
        if not (v_lo <= values[1] <= v_hi):
            raise ValueError(f"goal v_g={values[1]} outside [{v_lo}, {v_hi}]")
        return values[0], values[1]

    def sample_goal(self, rng: np.random.Generator) -> tuple[float, float]:
        """A goal drawn uniformly from ``goal.theta_range`` x ``goal.v_range`` (a goal-conditioned task's
        episode goal)."""
        g = self.spec["goal"]
        return float(rng.uniform(*g["theta_range"])), float(rng.uniform(*g["v_range"]))

    def set_goal(self, goal: Any) -> None:
        """Judge, observe and draw starts for ``goal`` from now on (validated as :meth:`checked_goal`)."""
        self.goal = self.checked_goal(goal)

    def observe(self, physics: CarPhysics, rows: np.ndarray | None = None) -> np.ndarray:
        """Observations of env ``rows`` (default all) at the current state."""
        return self.observation(physics.curriculum_state(physics.state if rows is None else physics.state[rows]))

    def observation(self, cs: np.ndarray) -> np.ndarray:
        """[x, y, cos theta, sin theta, v, kappa], and [cos theta_g, sin theta_g, v_g] where goal-conditioned."""
        x, y, th, v, k = (cs[..., i] for i in (_X, _Y, _THETA, _V, _KAPPA))
        parts = [x, y, numerics.cos(th), numerics.sin(th), v, k]
        if self.conditioned:
            th_g = np.full_like(x, self.goal[0])
            parts += [numerics.cos(th_g), numerics.sin(th_g), np.full_like(x, self.goal[1])]
        return np.stack(parts, axis=-1)

    def is_success(self, cs: np.ndarray) -> np.ndarray:
        pos_tol, th_tol, v_tol = self.tol
        success: np.ndarray = (
            (np.hypot(cs[..., _X], cs[..., _Y]) <= pos_tol)
            & (np.abs(wrap_angle(cs[..., _THETA] - self.goal[0])) <= th_tol)
            & (np.abs(cs[..., _V] - self.goal[1]) <= v_tol)
        )
        return success

    def outcome(
        self, cs: np.ndarray, substep_cs: np.ndarray | None, controls: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(reward, success, failure) after a step ending at ``cs`` (k, 5); failure = left the arena.

        Both are judged at the step's end state: ``substep_cs`` ((k, substeps, 5)) is not needed here, and the
        simulator passes None (``outcome_uses_substeps``)."""
        success = self.is_success(cs)
        failure = (np.abs(cs[..., _X]) > self.half_width) | (np.abs(cs[..., _Y]) > self.half_width)
        if not self.arena_failure:
            failure = np.zeros_like(failure)
        success &= ~failure
        reward = np.where(success, self.success_reward, 0.0)
        return reward, success, failure

    def start_blocked(self, cs: np.ndarray) -> np.ndarray:
        """States a reset may not use beyond the box bounds (none for the car)."""
        return np.zeros(cs.shape[0], dtype=bool)

    def default_starts(self) -> np.ndarray:
        """The task's own start distribution (plain PPO trains from it): the test starts."""
        return self.test_starts()

    def test_starts(self) -> np.ndarray:
        """The ``test_starts.count`` deterministic starts "behind the goal" (k, 5); with ``test_starts.sampler``
        = "released", the released code's batch acceptance instead (:meth:`released_test_starts`)."""
        t = self.spec["test_starts"]
        if t.get("sampler", "oversample") == "released":
            return self.released_test_starts()
        rng = np.random.default_rng(t["seed"])
        theta_g = self.goal[0]
        out = np.empty((0, len(self.state_names)))
        while len(out) < t["count"]:
            m = START_OVERSAMPLE * t["count"]
            ang = theta_g + np.pi + rng.uniform(-t["angle_halfwidth"], t["angle_halfwidth"], m)
            rad = t["radius_max"] * (1.0 - rng.uniform(0.0, 1.0, m))  # in (0, radius_max]
            x, y = rad * numerics.cos(ang), rad * numerics.sin(ang)
            th = wrap_angle(theta_g + rng.uniform(-t["heading_halfwidth"], t["heading_halfwidth"], m))
            ok = (np.abs(x) <= t["box_half"]) & (np.abs(y) <= t["box_half"])
            cols = {"x": x, "y": y, "theta": th, "v": np.zeros(m), "kappa": np.zeros(m)}
            batch = np.stack([cols[n] for n in self.state_names], axis=1)[ok]
            out = np.concatenate([out, batch])
        return out[: t["count"]]

    def released_test_starts(self) -> np.ndarray:
        """The released code's ``sample_behind_goal`` (its ``code/problem.py``, called under seed
        ``test_starts.seed``): batches of ``count`` draws from numpy's legacy ``RandomState(seed)`` (polar
        angles, then radii in [0, radius_max), then headings), and every in-box point of a batch is kept until
        there are at least ``count``. Released goal, seed 2018, count 100: 153 starts (two batches)."""
        t = self.spec["test_starts"]
        rng = np.random.RandomState(t["seed"])
        theta_g, n = self.goal[0], t["count"]
        out = np.empty((0, len(self.state_names)))
        while len(out) < n:
            ang = rng.uniform(theta_g + np.pi - t["angle_halfwidth"], theta_g + np.pi + t["angle_halfwidth"], n)
            rad = rng.uniform(0.0, t["radius_max"], n)
            th = wrap_angle(rng.uniform(theta_g - t["heading_halfwidth"], theta_g + t["heading_halfwidth"], n))
            x, y = rad * numerics.cos(ang), rad * numerics.sin(ang)
            ok = (np.abs(x) <= t["box_half"]) & (np.abs(y) <= t["box_half"])
            cols = {"x": x, "y": y, "theta": th, "v": np.zeros(n), "kappa": np.zeros(n)}
            out = np.concatenate([out, np.stack([cols[k] for k in self.state_names], axis=1)[ok]])
        return out

    # -- rendering ----------------------------------------------------------------------------------------
    def configure_renderer(self, renderer: StateRenderer) -> None:
        """Nothing to switch on for the car (the goal marker is a mocap body)."""

    def world_point(self, cs: np.ndarray) -> np.ndarray:
        """World position (m) drawn for a curriculum state in videos (the rear axle, just above the floor)."""
        return np.array([cs[_X], cs[_Y], TRACE_Z])

    def video_decorations(self) -> list[tuple[Any, ...]]:
        """The goal pose as an arrow: from the goal position along theta_g, GOAL_ARROW_LENGTH (m)."""
        th, n, z = self.goal[0], GOAL_ARROW_LENGTH, GOAL_ARROW_Z
        return [("arrow", [0.0, 0.0, z], [n * np.cos(th), n * np.sin(th), z], GOAL_ARROW_WIDTH, GOAL_ARROW_RGBA)]

    def video_framing(self, states: np.ndarray) -> tuple[list[float], float, float, float]:
        """Top-down free camera (lookat, half extent, azimuth, elevation) framing the rollout and the goal: the
        goal position and its heading arrow's tip are always inside the frame."""
        th = self.goal[0]
        tip = [GOAL_ARROW_LENGTH * np.cos(th), GOAL_ARROW_LENGTH * np.sin(th)]
        pts = np.vstack([states[:, [_X, _Y]], [[0.0, 0.0], tip]])
        lo, hi = pts.min(0), pts.max(0)
        half = max(float(np.max(hi - lo)) / 2 + FRAME_MARGIN, FRAME_MIN_HALF)  # room for car body and goal arrow
        centre = (lo + hi) / 2
        return [float(centre[0]), float(centre[1]), 0.0], half, 90.0, -90.0

    def render(self, renderer: StateRenderer, state: np.ndarray) -> np.ndarray:
        """Top-down frame with the goal pose drawn (green disc of radius pos_tol, heading bar)."""
        half = self.goal[0] / 2
        return renderer.render(state, mocap_quat=np.array([np.cos(half), 0.0, 0.0, np.sin(half)]))

    def goal_state(self) -> np.ndarray:
        """The curriculum's seed state s_g: at the origin with the goal heading and speed, kappa = 0."""
        cols = {"x": 0.0, "y": 0.0, "theta": self.goal[0], "v": self.goal[1], "kappa": 0.0}
        return np.array([cols[n] for n in self.state_names])
