"""The planar quadrotor task: fly from the start around the obstacles into the goal box (design.md, PlanarQuad).

All functions are vectorized over curriculum states ``(..., 6)`` = (x, vx, y, vy, phi, omega).
"""

from __future__ import annotations

import mujoco
import numpy as np
from gymnasium import spaces

from barc_bench.sim.quad import STATE_NAMES, QuadPhysics, max_thrust, thrusts
from barc_bench.spec import TaskSpec


def disc_collides(xy: np.ndarray, walls, obstacles, radius: float) -> np.ndarray:
    """True where a disc of ``radius`` centred at ``xy`` (..., 2) overlaps a wall or an obstacle.

    ``walls`` = (x_min, x_max, y_min, y_max) bounds the free box; ``obstacles`` rows are discs (x, y, r).
    Touching (distance exactly ``radius``) is not a collision, as in the released code.
    """
    x, y = xy[..., 0], xy[..., 1]
    x0, x1, y0, y1 = walls
    hit = (x - radius < x0) | (x + radius > x1) | (y - radius < y0) | (y + radius > y1)
    for ox, oy, r in obstacles:
        hit |= np.hypot(x - ox, y - oy) < radius + r
    return hit


class QuadTask:
    """Planar quadrotor with 8 rangefinders flying through clutter to a goal box (paper section V-B).

    Action (2,) in [-1, 1]: rotor thrusts T_i = (1 + a_i) m g / 2 N (a = 0 hovers; rotor 1 at body x = -l).
    Observation (15,): x, vx, y, vy (m, m/s), cos phi, sin phi, omega (rad/s), r_1..r_8 (m, capped at
    ``sensors.max_range``; ray k at body angle 2 pi k / 8, hitting walls and obstacles only).
    Reward per step: -control_cost (T1^2 + T2^2) - dense_goal_cost ||(x, y) - goal centre||^2 (step end),
    plus +goal_bonus when the step ends in the goal region, or the collision cost
    -(horizon control_cost 2 T_max^2) (the maximum control cost of an episode, T_max = m g per rotor) when
    the body disc touched a wall or obstacle at any physics substep of the step. Both are terminal; if
    both happen in one step, the collision wins (failure, no bonus).
    Start: ``start.state`` (at rest below the goal, on the far side of an obstacle).
    """

    state_names = STATE_NAMES
    physics_class = QuadPhysics
    blocked_reason = "the quad's body disc overlaps a wall or an obstacle"

    def __init__(self, spec: TaskSpec, goal=None):
        if goal is not None:
            raise ValueError(f"{spec.name} has a fixed goal region; got goal={goal!r}")
        self.spec = spec
        arena, rew, start = spec["arena"], spec["reward"], spec["start"]
        self.walls = tuple(arena["walls"])
        self.obstacles = np.asarray(arena["obstacles"], dtype=np.float64).reshape(-1, 3)
        self.radius = arena["body_radius"]
        self.region = tuple(spec["goal"]["region"])
        x0, x1, y0, y1 = self.region
        self.goal_centre = np.array([(x0 + x1) / 2, (y0 + y1) / 2])
        self.control_cost, self.goal_bonus, self.dense_goal_cost = (
            rew["control_cost"], rew["goal_bonus"], rew["dense_goal_cost"])
        self.collision_cost = -spec["time"]["horizon"] * self.control_cost * 2 * max_thrust(spec) ** 2
        v, w = start["speed_bound"], start["omega_bound"]
        wx0, wx1, wy0, wy1 = self.walls
        self.state_low = np.array([wx0, -v, wy0, -v, -np.pi, -w])
        self.state_high = np.array([wx1, v, wy1, v, np.pi, w])
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        n = spec["sensors"]["count"]
        # Positions and velocities are unbounded (a terminal step may end beyond a wall).
        o_lo = np.concatenate([[-np.inf] * 4, [-1.0, -1.0, -np.inf], np.zeros(n)])
        o_hi = np.concatenate([[np.inf] * 4, [1.0, 1.0, np.inf], np.full(n, spec["sensors"]["max_range"])])
        self.observation_space = spaces.Box(o_lo, o_hi, dtype=np.float64)

    def observe(self, physics: QuadPhysics, rows: np.ndarray | None = None) -> np.ndarray:
        """Observations of env ``rows`` (default all) at the current state."""
        state = physics.state if rows is None else physics.state[rows]
        cs = physics.curriculum_state(state)
        x, vx, y, vy, phi, w = np.moveaxis(cs, -1, 0)
        return np.concatenate([np.stack([x, vx, y, vy, np.cos(phi), np.sin(phi), w], -1), physics.ranges(state)], -1)

    def collides(self, cs: np.ndarray) -> np.ndarray:
        return disc_collides(cs[..., [0, 2]], self.walls, self.obstacles, self.radius)

    def in_goal(self, cs: np.ndarray) -> np.ndarray:
        x0, x1, y0, y1 = self.region
        x, y = cs[..., 0], cs[..., 2]
        return (x >= x0) & (x <= x1) & (y >= y0) & (y <= y1)

    def outcome(self, cs: np.ndarray, substep_cs: np.ndarray, controls: np.ndarray):
        """(reward, success, failure) of steps ending at ``cs`` (k, 6) through ``substep_cs`` (k, substeps, 6)
        under controls (k, 2): collision at any substep, goal at the step end."""
        failure = self.collides(substep_cs).any(axis=-1)
        success = self.in_goal(cs) & ~failure
        reward = -self.control_cost * np.sum(thrusts(self.spec, controls) ** 2, axis=-1)
        if self.dense_goal_cost:
            reward -= self.dense_goal_cost * np.sum((cs[..., [0, 2]] - self.goal_centre) ** 2, axis=-1)
        reward += np.where(success, self.goal_bonus, 0.0) + np.where(failure, self.collision_cost, 0.0)
        return reward, success, failure

    def start_blocked(self, cs: np.ndarray) -> np.ndarray:
        """Starts whose body disc overlaps a wall or an obstacle."""
        return self.collides(cs)

    def default_starts(self) -> np.ndarray:
        """The task's own start (plain PPO trains from it): the test start."""
        return self.test_starts()

    def goal_state(self) -> np.ndarray:
        """The curriculum's seed state s_g: at rest, level, at the centre of the part of the goal region the
        body disc can occupy without touching a wall."""
        (x0, x1, y0, y1), (wx0, wx1, wy0, wy1), r = self.region, self.walls, self.radius
        x = (max(x0, wx0 + r) + min(x1, wx1 - r)) / 2
        y = (max(y0, wy0 + r) + min(y1, wy1 - r)) / 2
        return np.array([x, 0.0, y, 0.0, 0.0, 0.0])

    def test_starts(self) -> np.ndarray:
        """The single start ``start.state`` (1, 6)."""
        return np.asarray(self.spec["start"]["state"], dtype=np.float64).reshape(1, len(STATE_NAMES))

    # -- rendering ----------------------------------------------------------------------------------------
    def configure_renderer(self, renderer) -> None:
        """Draw the rangefinder rays."""
        renderer.option.flags[mujoco.mjtVisFlag.mjVIS_RANGEFINDER] = True

    def world_point(self, cs: np.ndarray) -> np.ndarray:
        """World position (m) drawn for a curriculum state in videos (the body centre in the x-z plane)."""
        return np.array([cs[0], -0.3, cs[2]])

    def video_decorations(self) -> list[tuple]:
        return []  # the goal region is part of the model

    def video_framing(self, states: np.ndarray) -> None:
        return None  # the model's side camera already shows the whole arena

    def render(self, renderer, state: np.ndarray) -> np.ndarray:
        """Side view of the arena: walls, obstacles, goal region (green), the quad and its rays."""
        return renderer.render(state)

