"""The planar quadrotor task: fly from the start around the obstacles into the goal box (:class:`QuadTask`
is its spec).

All functions are vectorized over curriculum states ``(..., 6)`` in the layout
``barc_bench.kinds.planar_quad.layout.STATE`` = (x, vx, y, vy, phi, omega).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np
from gymnasium import spaces

from barc_bench import numerics
from barc_bench.kinds.planar_quad.layout import OMEGA as _OMEGA
from barc_bench.kinds.planar_quad.layout import PHI as _PHI
from barc_bench.kinds.planar_quad.layout import STATE
from barc_bench.kinds.planar_quad.layout import VX as _VX
from barc_bench.kinds.planar_quad.layout import VY as _VY
from barc_bench.kinds.planar_quad.layout import X as _X
from barc_bench.kinds.planar_quad.layout import Y as _Y
from barc_bench.kinds.planar_quad.physics import ARENA_HALF_DEPTH, QuadPhysics, action_limit, max_thrust, thrusts
from barc_bench.spec import TaskSpec

if TYPE_CHECKING:
    from barc_bench.envs.render import StateRenderer

_XY = [_X, _Y]  # the position in the plane


def disc_collides(
    xy: np.ndarray, walls: Sequence[float], obstacles: np.ndarray | Sequence[Sequence[float]], radius: float
) -> np.ndarray:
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
    """Planar quadrotor with rangefinders flying through clutter into a goal box.

    Ids: ``barc_bench/PlanarQuad-v0``, ``barc_bench/PlanarQuadDense-v0`` and
    ``barc_bench/PlanarQuadReleased-v1``. Task numbers are cited by their key in ``tasks/planar_quad.toml``
    (planar_quad_dense.toml overrides one; planar_quad_released.toml the step, the action scale and the BRS), with
    planar_quad.toml's value in parentheses.

    **Dynamics.** A MuJoCo body (``planar_quad.xml``, compiled by
    :func:`barc_bench.kinds.planar_quad.physics.build_quad_model`) in the vertical plane: the task's (x, y) is
    MuJoCo's (x, z),
    gravity ``dynamics.gravity`` (9.81 m/s^2) along -y. Mass ``dynamics.mass`` (1.25 kg), inertia
    ``dynamics.inertia`` (0.03 kg m^2), rotors at body x = -``dynamics.arm`` (rotor 1) and +arm (rotor 2)
    (0.5 m), thrust along the body's up axis; linear drag ``dynamics.drag_v`` (0.25 N/(m/s)) on both
    velocities and ``dynamics.drag_phi`` (0.02255 N m/(rad/s)) on omega. phi > 0 turns the body x axis
    towards +y and tilts the thrust towards -x; T2 > T1 increases omega. Each env step holds the controls for
    ``time.control_dt / time.physics_dt`` physics steps (0.1 s / 0.005 s = 20, RK4). There are no contacts:
    collisions are a geometric check (episode end, below).

    **Action space.** ``Box(-L, L, (2,), float32)``, L = ``dynamics.action_limit`` (1; the released scale:
    3); actions outside it are clipped (a wrong shape, NaN or inf raises ``ValueError``).

    | Index | Action | Range | Unit |
    |-------|--------|-------|------|
    | 0 | a_1, rotor 1 (body x = -arm) command | [-L, L] | - |
    | 1 | a_2, rotor 2 (body x = +arm) command | [-L, L] | - |

    Rotor thrust T_i = (1 + a_i / L) m g / 2 N, within [0, T_max], T_max = ``dynamics.thrust_to_weight`` (2)
    x m g / 2 = 12.26 N: a = 0 hovers, a_i = -L gives no thrust, a_i = L gives T_max.

    **Observation.** ``Box((7 + sensors.count,), float64)`` = (15,), at the step's end state.

    | Index | Observation | Declared bounds | Unit |
    |-------|-------------|-----------------|------|
    | 0 | x, body centre | unbounded | m |
    | 1 | vx | unbounded | m/s |
    | 2 | y, body centre (height) | unbounded | m |
    | 3 | vy | unbounded | m/s |
    | 4 | cos phi (attitude) | [-1, 1] | - |
    | 5 | sin phi | [-1, 1] | - |
    | 6 | omega = dphi/dt | unbounded | rad/s |
    | 7 + k | r_k, range along body angle 2 pi k / count | [0, ``sensors.max_range``] (10) | m |

    k = 0 .. ``sensors.count`` - 1 (count = 8), ray 0 along body x. A range is the distance from the body
    centre to the nearest wall or obstacle (the goal region and the quad itself do not block rays),
    ``sensors.max_range`` on a miss or beyond it. Curriculum states (``curriculum_state()``,
    ``options["state"]``) are (x, vx, y, vy, phi, omega) in m, m/s, m, m/s, rad (wrapped to [-pi, pi)),
    rad/s: ``barc_bench.kinds.planar_quad.layout.STATE``.

    **Reward** per step, with T_i the thrusts of the step's (clipped) actions:

    - ``-reward.control_cost`` (0.01) x (T_1^2 + T_2^2) (N^2), every step;
    - ``-reward.dense_goal_cost`` (0; 0.1 in PlanarQuadDense-v0) x ||(x, y) - c||^2 at the step end, c the
      centre of ``goal.region`` (4.5, 4.5) m;
    - ``+reward.goal_bonus`` (1000) on the step that reaches the goal region;
    - the collision cost ``-time.horizon x reward.control_cost x 2 T_max^2`` (-601.48, the largest control
      cost an episode can have) on the step that collides.

    **Starting state.** ``reset()`` starts at ``start.state`` = (4, 0, 0.75, 0, 0, 0): at rest and level below
    the goal region, an obstacle in between. ``reset(options={"state": s})`` starts exactly at ``s``, which
    must have (x, y) inside ``arena.walls`` ([0, 5] x [0, 5] m), ``|vx|, |vy| <= start.speed_bound`` (20 m/s),
    phi in [-pi, pi], ``|omega| <= start.omega_bound`` (100 rad/s), and a body disc that overlaps no wall or
    obstacle.

    **Episode end.** The body is a disc of radius ``arena.body_radius`` (0.5 m) about its centre; the walls
    bound the box ``arena.walls`` ([0, 5] x [0, 5] m) and ``arena.obstacles`` are discs (x, y, r):
    (4, 2.5, 0.5), (1, 1, 1), (1, 4, 0.5) m.

    | Kind | Condition | ``info`` |
    |------|-----------|----------|
    | terminated | success: the step ends with (x, y) in ``goal.region`` ([4, 5] x [4, 5] m) | ``is_success`` |
    | terminated | failure: the disc overlaps a wall or an obstacle after any physics substep | ``is_failure`` |
    | truncated | ``time.horizon`` (200) steps, = 20 s (``max_episode_steps``) | - |

    The goal region includes its boundary; touching a wall or an obstacle (distance exactly the radius) is
    not a collision. A step that both collides and ends in the goal region is a failure (no bonus).
    Stepping a terminated episode raises ``RuntimeError``.

    **Arguments** of ``gymnasium.make(id, ...)``:

    | Argument | Default | Meaning |
    |----------|---------|---------|
    | ``goal`` | None | must be None: the goal region is fixed (anything else raises ``ValueError``) |
    | ``render_mode`` | None | None or ``"rgb_array"`` (offscreen; rays drawn) |
    | ``width``, ``height`` | 480, 480 | frame size in pixels |
    | ``camera`` | None: ``"side"`` | ``"side"`` (the whole arena) or ``"track"`` (follows the quad) |
    | ``max_episode_steps`` | ``time.horizon`` | gymnasium's step limit (truncation) |

    ``gymnasium.make_vec(id, num_envs=N)`` (the native :class:`~barc_bench.envs.vector.BarcVectorEnv`) takes
    ``max_episode_steps``, ``render_mode``, ``autoreset_mode`` (``SAME_STEP`` or ``DISABLED``) and ``nthread``
    (stepping threads; default one per core, at most N). Other keywords (beyond gymnasium's own) raise
    ``TypeError``.

    **Version history.**

    - v0: initial release. PlanarQuad-v0 is the paper's planar quadrotor (section V-B); PlanarQuadDense-v0 is
      its "PPO + smoothed reward" baseline (the dense distance-to-goal cost); PlanarQuadReleased-v0 is the
      task side of the released code's quad profile (its 0.099 s step, the BRS at exactly T).
    - PlanarQuadReleased-v1: the released action scale (``dynamics.action_limit`` = 3) and the released BRS
      ranges and omega radius; records of v0 left the board.
    """

    state_names = STATE
    outcome_uses_substeps = True  # outcome() checks collisions at every substep
    # the observation's named parts, in order (None: the rest; dm_control suite observations)
    observation_groups = (("position_velocity", 4), ("attitude", 2), ("angular_velocity", 1), ("ranges", None))
    blocked_reason = "the quad's body disc overlaps a wall or an obstacle"

    def __init__(self, spec: TaskSpec, goal: Sequence[float] | None = None):  # no goal: any raises
        if goal is not None:
            raise ValueError(f"{spec.name} has a fixed goal region; got goal={goal!r}")
        self.spec, self.goal = spec, None  # one goal region for every seed
        arena, rew, start = spec["arena"], spec["reward"], spec["start"]
        self.walls = tuple(arena["walls"])
        self.obstacles = np.asarray(arena["obstacles"], dtype=np.float64).reshape(-1, 3)
        self.radius = arena["body_radius"]
        self.region = tuple(spec["goal"]["region"])
        x0, x1, y0, y1 = self.region
        self.goal_centre = np.array([(x0 + x1) / 2, (y0 + y1) / 2])
        self.control_cost, self.goal_bonus, self.dense_goal_cost = (
            rew["control_cost"],
            rew["goal_bonus"],
            rew["dense_goal_cost"],
        )
        self.collision_cost = -spec["time"]["horizon"] * self.control_cost * 2 * max_thrust(spec) ** 2
        v, w = start["speed_bound"], start["omega_bound"]
        wx0, wx1, wy0, wy1 = self.walls
        low = {"x": wx0, "vx": -v, "y": wy0, "vy": -v, "phi": -np.pi, "omega": -w}
        high = {"x": wx1, "vx": v, "y": wy1, "vy": v, "phi": np.pi, "omega": w}
        self.state_low = np.array([low[n] for n in self.state_names])
        self.state_high = np.array([high[n] for n in self.state_names])
        limit = action_limit(spec)
        self.action_space = spaces.Box(-limit, limit, shape=(2,), dtype=np.float32)
        n = spec["sensors"]["count"]
        # Positions and velocities are unbounded (a terminal step may end beyond a wall).
        o_lo = np.concatenate([[-np.inf] * 4, [-1.0, -1.0, -np.inf], np.zeros(n)])
        o_hi = np.concatenate([[np.inf] * 4, [1.0, 1.0, np.inf], np.full(n, spec["sensors"]["max_range"])])
        self.observation_space = spaces.Box(o_lo, o_hi, dtype=np.float64)

    def observe(self, physics: QuadPhysics, rows: np.ndarray | None = None) -> np.ndarray:
        """Observations of env ``rows`` (default all) at the current state."""
        state = physics.state if rows is None else physics.state[rows]
        cs = physics.curriculum_state(state)
        x, vx, y, vy, phi, w = (cs[..., i] for i in (_X, _VX, _Y, _VY, _PHI, _OMEGA))
        kinematic = np.stack([x, vx, y, vy, numerics.cos(phi), numerics.sin(phi), w], -1)
        return np.concatenate([kinematic, physics.ranges(state)], -1)

    def collides(self, cs: np.ndarray) -> np.ndarray:
        return disc_collides(cs[..., _XY], self.walls, self.obstacles, self.radius)

    def in_goal(self, cs: np.ndarray) -> np.ndarray:
        x0, x1, y0, y1 = self.region
        x, y = cs[..., _X], cs[..., _Y]
        inside: np.ndarray = (x >= x0) & (x <= x1) & (y >= y0) & (y <= y1)
        return inside

    def outcome(
        self, cs: np.ndarray, substep_cs: np.ndarray | None, controls: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(reward, success, failure) of steps ending at ``cs`` (k, 6) through ``substep_cs`` (k, substeps, 6)
        under controls (k, 2): collision at any substep, goal at the step end."""
        if substep_cs is None:
            raise ValueError("the quad judges every substep's state (outcome_uses_substeps), got none")
        failure = np.asarray(self.collides(substep_cs).any(axis=-1))
        success: np.ndarray = self.in_goal(cs) & ~failure
        reward: np.ndarray = -self.control_cost * np.sum(thrusts(self.spec, controls) ** 2, axis=-1)
        if self.dense_goal_cost:
            reward -= self.dense_goal_cost * np.sum((cs[..., _XY] - self.goal_centre) ** 2, axis=-1)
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
        cols = {"x": x, "vx": 0.0, "y": y, "vy": 0.0, "phi": 0.0, "omega": 0.0}
        return np.array([cols[n] for n in self.state_names])

    def test_starts(self) -> np.ndarray:
        """The single start ``start.state`` (1, 6)."""
        return np.asarray(self.spec["start"]["state"], dtype=np.float64).reshape(1, len(self.state_names))

    # -- rendering ----------------------------------------------------------------------------------------
    def configure_renderer(self, renderer: StateRenderer) -> None:
        """Draw the rangefinder rays."""
        renderer.option.flags[mujoco.mjtVisFlag.mjVIS_RANGEFINDER] = True

    def world_point(self, cs: np.ndarray) -> np.ndarray:
        """World position (m) drawn for a curriculum state in videos (the body centre in the x-z plane)."""
        return np.array([cs[_X], -ARENA_HALF_DEPTH, cs[_Y]])  # in front of walls and obstacles

    def video_decorations(self) -> list[tuple[Any, ...]]:
        return []  # the goal region is part of the model

    def video_framing(self, states: np.ndarray) -> None:
        return None  # the model's side camera already shows the whole arena

    def render(self, renderer: StateRenderer, state: np.ndarray) -> np.ndarray:
        """Side view of the arena: walls, obstacles, goal region (green), the quad and its rays."""
        return renderer.render(state)
