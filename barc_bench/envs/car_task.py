"""The car task: goal, observation, reward and termination, test starts (design.md, Tasks: Car).

All functions are vectorized over a batch of curriculum states ``(k, 5)`` = (x, y, theta, v, kappa).
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from barc_bench.sim.car import STATE_NAMES, CarPhysics, wrap_angle
from barc_bench.spec import TaskSpec


class CarTask:
    """Goal (theta_g, v_g) at the origin; reward ``reward.success`` on reaching it (terminal), else 0."""

    state_names = STATE_NAMES
    physics_class = CarPhysics

    def __init__(self, spec: TaskSpec, goal: tuple[float, float] | None = None):
        self.spec = spec
        g, dyn, arena = spec["goal"], spec["dynamics"], spec["arena"]
        if goal is None:
            goal = spec["protocol"]["goals"][0]
        goal = tuple(float(v) for v in np.asarray(goal, dtype=np.float64).reshape(-1))
        if len(goal) != 2 or not all(np.isfinite(goal)):
            raise ValueError(f"goal must be (theta_g, v_g), got {goal}")
        (th_lo, th_hi), (v_lo, v_hi) = g["theta_range"], g["v_range"]
        if not (th_lo <= goal[0] <= th_hi):
            raise ValueError(f"goal theta_g={goal[0]} outside [{th_lo}, {th_hi}]")
        if not (v_lo <= goal[1] <= v_hi):
            raise ValueError(f"goal v_g={goal[1]} outside [{v_lo}, {v_hi}]")
        self.goal = goal
        self.half_width = arena["half_width"]
        self.success_reward = spec["reward"]["success"]
        self.tol = (g["pos_tol"], g["theta_tol"], g["v_tol"])
        # Curriculum-state bounds accepted by reset (theta is periodic: [-pi, pi]).
        self.state_low = np.array([-self.half_width, -self.half_width, -np.pi, -dyn["v_limit"], -dyn["kappa_limit"]])
        self.state_high = -self.state_low
        a_hi = np.array([dyn["accel_limit"], dyn["kappa_rate_limit"]], dtype=np.float32)
        self.action_space = spaces.Box(-a_hi, a_hi, dtype=np.float32)
        # x, y are unbounded (a terminal step may leave the arena, velocity noise is unbounded);
        # v, kappa get 5 % headroom over the set-point limits for servo transients.
        o_hi = np.array([np.inf, np.inf, 1.0, 1.0, 1.05 * dyn["v_limit"], 1.05 * dyn["kappa_limit"]])
        self.observation_space = spaces.Box(-o_hi, o_hi, dtype=np.float64)

    def observe(self, physics: CarPhysics, rows: np.ndarray | None = None) -> np.ndarray:
        """Observations of env ``rows`` (default all) at the current state."""
        return self.observation(physics.curriculum_state(physics.state if rows is None else physics.state[rows]))

    def observation(self, cs: np.ndarray) -> np.ndarray:
        """[x, y, cos theta, sin theta, v, kappa]."""
        x, y, th, v, k = np.moveaxis(cs, -1, 0)
        return np.stack([x, y, np.cos(th), np.sin(th), v, k], axis=-1)

    def is_success(self, cs: np.ndarray) -> np.ndarray:
        pos_tol, th_tol, v_tol = self.tol
        return (
            (np.hypot(cs[..., 0], cs[..., 1]) <= pos_tol)
            & (np.abs(wrap_angle(cs[..., 2] - self.goal[0])) <= th_tol)
            & (np.abs(cs[..., 3] - self.goal[1]) <= v_tol)
        )

    def outcome(self, cs: np.ndarray, substep_cs: np.ndarray, controls: np.ndarray):
        """(reward, success, failure) after a step ending at ``cs`` (k, 5); failure = left the arena.

        Both are judged at the step's end state (``substep_cs``, (k, substeps, 5), is not needed here)."""
        success = self.is_success(cs)
        failure = (np.abs(cs[..., 0]) > self.half_width) | (np.abs(cs[..., 1]) > self.half_width)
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
        """The ``test_starts.count`` deterministic starts "behind the goal" (k, 5)."""
        t = self.spec["test_starts"]
        rng = np.random.default_rng(t["seed"])
        theta_g = self.goal[0]
        out = np.empty((0, 5))
        while len(out) < t["count"]:
            m = 4 * t["count"]
            ang = theta_g + np.pi + rng.uniform(-t["angle_halfwidth"], t["angle_halfwidth"], m)
            rad = t["radius_max"] * (1.0 - rng.uniform(0.0, 1.0, m))  # in (0, radius_max]
            x, y = rad * np.cos(ang), rad * np.sin(ang)
            th = wrap_angle(theta_g + rng.uniform(-t["heading_halfwidth"], t["heading_halfwidth"], m))
            ok = (np.abs(x) <= t["box_half"]) & (np.abs(y) <= t["box_half"])
            batch = np.stack([x, y, th, np.zeros(m), np.zeros(m)], axis=1)[ok]
            out = np.concatenate([out, batch])
        return out[: t["count"]]

    # -- rendering ----------------------------------------------------------------------------------------
    def configure_renderer(self, renderer) -> None:
        """Nothing to switch on for the car (the goal marker is a mocap body)."""

    def world_point(self, cs: np.ndarray) -> np.ndarray:
        """World position (m) drawn for a curriculum state in videos (the rear axle, just above the floor)."""
        return np.array([cs[0], cs[1], 0.03])

    def video_decorations(self) -> list[tuple]:
        """The goal pose as an arrow: from the goal position along theta_g, 0.6 m."""
        th = self.goal[0]
        return [("arrow", [0.0, 0.0, 0.05], [0.6 * np.cos(th), 0.6 * np.sin(th), 0.05], 0.08, [0.05, 0.6, 0.15, 1.0])]

    def video_framing(self, states: np.ndarray) -> tuple[list[float], float, float, float]:
        """Top-down free camera (lookat, half extent, azimuth, elevation) framing the rollout and the goal."""
        pts = np.vstack([states[:, :2], [[0.0, 0.0]]])
        lo, hi = pts.min(0), pts.max(0)
        half = max(float(np.max(hi - lo)) / 2 + 0.6, 1.0)  # margin for the car body and the goal arrow
        centre = (lo + hi) / 2
        return [float(centre[0]), float(centre[1]), 0.0], half, 90.0, -90.0

    def render(self, renderer, state: np.ndarray) -> np.ndarray:
        """Top-down frame with the goal pose drawn (green disc of radius pos_tol, heading bar)."""
        half = self.goal[0] / 2
        return renderer.render(state, mocap_quat=[np.cos(half), 0.0, 0.0, np.sin(half)])

    def goal_state(self) -> np.ndarray:
        """The curriculum's seed state s_g: at the origin with the goal heading and speed, kappa = 0."""
        return np.array([0.0, 0.0, self.goal[0], self.goal[1], 0.0])
