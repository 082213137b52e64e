"""Planar quadrotor: rangefinders, dynamics, collision/goal detection and the env API against independent
references (analytic ray casts, an RK4 integration of the paper's ODE, hand-made poses)."""

from __future__ import annotations

# isort: off
import barc_bench  # noqa: F401  (first: sets MUJOCO_GL before mujoco is imported; registers the ids)

# isort: on
import copy
import time

import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from mujoco import rollout

from barc_bench.envs.env import BarcEnv
from barc_bench.kinds.planar_quad.physics import QuadPhysics, ranges_per_env
from barc_bench.kinds.planar_quad.task import QuadTask
from barc_bench.spec import load_spec, validate

SPEC = load_spec("PlanarQuad")
DYN = SPEC["dynamics"]
MG = DYN["mass"] * DYN["gravity"]
CONTROL_COST = SPEC["reward"]["control_cost"]
HOVER_COST = -CONTROL_COST * 2 * (MG / 2) ** 2
COLLISION_COST = -SPEC["time"]["horizon"] * CONTROL_COST * 2 * MG**2


# -- independent references -------------------------------------------------------------------------------
def analytic_ranges(cs: np.ndarray, walls, obstacles, count: int, max_range: float) -> np.ndarray:
    """Ray casts (k, count) from (x, y) along phi + 2 pi j / count against the wall lines and obstacle discs."""
    x, y, phi = cs[:, 0:1], cs[:, 2:3], cs[:, 4:5]
    ang = phi + 2 * np.pi * np.arange(count) / count
    dx, dy = np.cos(ang), np.sin(ang)
    x0, x1, y0, y1 = walls
    with np.errstate(divide="ignore", invalid="ignore"):
        tx = np.where(dx > 0, (x1 - x) / dx, np.where(dx < 0, (x0 - x) / dx, np.inf))
        ty = np.where(dy > 0, (y1 - y) / dy, np.where(dy < 0, (y0 - y) / dy, np.inf))
    best = np.minimum(tx, ty)
    for ox, oy, r in obstacles:
        px, py = x - ox, y - oy
        b = px * dx + py * dy
        disc = b**2 - (px**2 + py**2 - r**2)
        t = -b - np.sqrt(np.maximum(disc, 0.0))  # the near root: the origin lies outside the disc
        best = np.where((disc >= 0) & (t >= 0), np.minimum(best, t), best)
    return np.minimum(best, max_range)


def quad_ode(s: np.ndarray, t1: float, t2: float) -> np.ndarray:
    """The paper's planar quadrotor dynamics (appendix, eq. quad6D), state (x, vx, y, vy, phi, omega)."""
    m, iyy, arm, g = DYN["mass"], DYN["inertia"], DYN["arm"], DYN["gravity"]
    _, vx, _, vy, phi, w = s
    return np.array(
        [
            vx,
            -(DYN["drag_v"] * vx + (t1 + t2) * np.sin(phi)) / m,
            vy,
            -g - DYN["drag_v"] * vy / m + (t1 + t2) * np.cos(phi) / m,
            w,
            (-DYN["drag_phi"] * w + arm * (t2 - t1)) / iyy,
        ]
    )


def rk4(s: np.ndarray, t1: float, t2: float, duration: float, h: float = 1e-4) -> np.ndarray:
    for _ in range(round(duration / h)):
        k1 = quad_ode(s, t1, t2)
        k2 = quad_ode(s + h / 2 * k1, t1, t2)
        k3 = quad_ode(s + h / 2 * k2, t1, t2)
        k4 = quad_ode(s + h * k3, t1, t2)
        s = s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return s


def free_poses(task: QuadTask, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    x0, x1, y0, y1 = task.walls
    cs = np.zeros((4 * n, 6))
    cs[:, 0], cs[:, 2] = rng.uniform(x0, x1, 4 * n), rng.uniform(y0, y1, 4 * n)
    cs[:, 4] = rng.uniform(-np.pi, np.pi, 4 * n)
    return cs[~task.collides(cs)][:n]


def make_env(name: str = "PlanarQuad", **kwargs) -> BarcEnv:
    return BarcEnv(name, **kwargs)


# -- rangefinders -----------------------------------------------------------------------------------------
def _other_layout():
    data = copy.deepcopy(SPEC.data)
    data["arena"]["obstacles"] = [[2.5, 2.5, 0.7], [3.8, 1.2, 0.4]]
    data["arena"]["walls"] = [0.0, 6.0, 0.0, 4.0]
    data["goal"]["region"] = [5.0, 6.0, 3.0, 4.0]
    data["start"]["state"] = [1.0, 0.0, 1.0, 0.0, 0.0, 0.0]
    return validate(SPEC.path, data)


@pytest.mark.parametrize("spec", [SPEC, _other_layout()], ids=["spec", "other_layout"])
def test_rangefinders_match_analytic_ray_casts(spec):
    task = QuadTask(spec)
    goal = np.array([[4.3, 0, 4.2, 0, a, 0] for a in np.linspace(-np.pi, np.pi, 16, endpoint=False)])
    cs = np.concatenate([free_poses(task, 600, seed=1), goal[~task.collides(goal)]])
    assert len(cs) >= 500
    physics = QuadPhysics(spec, len(cs), nthread=0)
    physics.set_curriculum_state(np.arange(len(cs)), cs)
    got = physics.ranges()
    want = analytic_ranges(cs, task.walls, task.obstacles, spec["sensors"]["count"], spec["sensors"]["max_range"])
    err = np.abs(got - want).max()
    assert err < 1e-4, f"max rangefinder error {err:.2e} m"
    assert got.min() >= task.radius - 1e-9  # free poses: every surface is at least the body radius away


def test_rays_skip_the_quad_and_the_goal_region():
    """The sensors exclude their own body: an unexcluded ray from the same site hits the quad's own geoms."""
    physics = QuadPhysics(SPEC, 1, nthread=0)
    cs = np.array([[4.3, 0.0, 4.2, 0.0, 0.3, 0.0]])  # inside the goal region, rays cross its box
    physics.set_curriculum_state(np.array([0]), cs)
    m = physics.model
    d = mujoco.MjData(m)
    mujoco.mj_setState(m, d, physics.state[0], mujoco.mjtState.mjSTATE_FULLPHYSICS)
    mujoco.mj_forward(m, d)
    quad = m.body("quad").id
    ranges = physics.ranges()[0]
    geomid = np.zeros(1, dtype=np.int32)
    for k in range(SPEC["sensors"]["count"]):
        site = m.site(f"ray_{k}")
        ray = d.site_xmat[site.id].reshape(3, 3)[:, 2].copy()
        dist = mujoco.mj_ray(m, d, d.site_xpos[site.id], ray, None, 1, quad, geomid)
        hit = m.geom(geomid[0]).name
        assert m.geom_bodyid[geomid[0]] == 0 and (hit.startswith("wall") or hit.startswith("obstacle")), hit
        assert abs(dist - ranges[k]) < 1e-12
        mujoco.mj_ray(m, d, d.site_xpos[site.id], ray, None, 1, -1, geomid)
        assert m.geom_bodyid[geomid[0]] == quad


def random_states(physics: QuadPhysics, n: int, seed: int) -> np.ndarray:
    """Full physics states (n, nstate) inside the arena and up to 15 m beyond its walls (where most rays
    miss), at any attitude, velocity and time."""
    rng = np.random.default_rng(seed)
    x0, x1, y0, y1 = SPEC["arena"]["walls"]
    state = np.tile(physics.initial, (n, 1))
    state[:, 0] = rng.uniform(0.0, 20.0, n)
    state[:, [physics.i_x, physics.i_y]] = rng.uniform([x0 - 15, y0 - 15], [x1 + 15, y1 + 15], (n, 2))
    state[:, physics.i_phi] = rng.uniform(-3 * np.pi, 3 * np.pi, n)  # unwrapped, as the hinge's qpos can be
    state[:, [physics.i_vx, physics.i_vy, physics.i_w]] = rng.normal(0.0, 3.0, (n, 3))
    return state


@pytest.mark.parametrize("nthread", [0, 2])
def test_batched_rangefinders_equal_the_per_env_loop(nthread):
    """The batched read gives the per-env loop's bits, rays that miss included, at any thread count and batch
    size: more states than envs take several batch calls, the last a partial one."""
    physics = QuadPhysics(SPEC, 64, nthread=nthread)
    states = random_states(physics, 1000, seed=nthread)
    want = ranges_per_env(physics, states)
    max_range = SPEC["sensors"]["max_range"]
    assert 0.2 < (want == max_range).mean() < 0.98  # misses, and hits beyond the walls too
    assert np.array_equal(physics.ranges(states), want)
    physics.state[:] = states[:64]
    assert np.array_equal(physics.ranges(), want[:64])
    assert np.array_equal(physics.ranges(states[7:10]), want[7:10])
    physics.close()


def test_stepping_skips_the_sensors_and_keeps_the_states():
    """The rollouts step a copy of the model without its sensors: the states are the same bits as with them."""
    physics = QuadPhysics(SPEC, 200, nthread=0)
    assert physics.step_model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_SENSOR
    assert not physics.model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_SENSOR
    cs = free_poses(QuadTask(SPEC), 200, seed=3)
    cs[:, [1, 3, 5]] = np.random.default_rng(3).normal(0.0, 2.0, (200, 3))
    physics.set_curriculum_state(np.arange(200), cs)
    start = physics.state.copy()
    controls = physics.controls(np.random.default_rng(4).uniform(-1, 1, (200, 2)))
    got = physics.step(controls).copy()
    data = mujoco.MjData(physics.model)
    want, _ = rollout.rollout(physics.model, data, start, controls[:, None], nstep=physics.substeps)
    assert np.array_equal(got, want)


# -- dynamics ---------------------------------------------------------------------------------------------
def test_hover_holds_position():
    env = make_env()
    start = np.array([2.5, 0.0, 2.5, 0.0, 0.0, 0.0])
    env.reset(options={"state": start})
    drift = 0.0
    for _ in range(round(1.0 / SPEC["time"]["control_dt"])):
        env.step(np.zeros(2))
        drift = max(drift, np.abs(env.curriculum_state() - start).max())
    assert drift < 1e-3, f"hover drift {drift:.2e}"


@pytest.mark.parametrize(
    "actions",
    [[(-1.0, -1.0)] * 10, [(-0.05, 0.05)] * 10, [(-1.0, 1.0)] + [(0.0, 0.0)] * 9, [(0.4, -0.3)] * 10],
    ids=["free_fall", "differential", "torque_pulse", "mixed"],
)
def test_matches_the_analytic_model(actions):
    """1 s of MuJoCo against a fine RK4 of the paper's ODE: error within 1 % of each component's change."""
    dt = SPEC["time"]["control_dt"]
    s0 = np.array([2.5, 0.3, 2.8, -0.2, 0.1, 0.5])
    physics = QuadPhysics(SPEC, 1, nthread=0)
    physics.set_curriculum_state(np.array([0]), s0[None])
    ref = s0.copy()
    for a in actions:
        physics.step(physics.controls(np.array([a])))
        t1, t2 = (1.0 + np.array(a)) * MG / 2
        ref = rk4(ref, t1, t2, dt)
    got = physics.curriculum_state()[0]
    err = got - ref
    err[4] = (err[4] + np.pi) % (2 * np.pi) - np.pi
    change = np.abs(ref - s0)
    assert np.all(np.abs(err) <= 0.01 * change + 1e-9), f"error {err}, change {change}"


# -- outcome ----------------------------------------------------------------------------------------------
def _step(state, action=(0.0, 0.0), name="PlanarQuad"):
    env = make_env(name)
    env.reset(options={"state": np.asarray(state, dtype=np.float64)})
    _, reward, terminated, truncated, info = env.step(np.asarray(action))
    return env, reward, terminated, info


def test_collision_between_control_steps():
    """Passing under the obstacle at (4, 2.5): the disc overlaps it only mid-step, not at either step end."""
    ox, oy, r = SPEC["arena"]["obstacles"][0]
    reach = SPEC["arena"]["body_radius"] + r
    start = [ox - 0.2, 4.0, oy - 0.99 * reach, 0.0, 0.0, 0.0]
    env, reward, terminated, info = _step(start)
    task = env.task
    assert not task.collides(np.array(start)) and not task.collides(env.curriculum_state())
    assert info["is_failure"] and terminated and not info["is_success"]
    assert reward == pytest.approx(HOVER_COST + COLLISION_COST, rel=1e-12)
    # a pass 2 % wider stays clear
    env, reward, terminated, info = _step([ox - 0.2, 4.0, oy - 1.02 * reach, 0.0, 0.0, 0.0])
    assert not terminated and not info["is_failure"]
    assert reward == pytest.approx(HOVER_COST, rel=1e-12)


def test_climbing_into_the_top_wall_ends_with_the_collision_cost():
    """Full thrust from hover climbs into the top wall. Every step before the hit costs the full-thrust control
    cost alone; the episode ends at the step that hits, a failure whose reward adds the collision cost of
    tasks/planar_quad.toml: horizon * control_cost * 2 * (m g)^2, the control cost of a whole episode at full
    thrust (both rotors at T = m g when thrust_to_weight = 2)."""
    assert DYN["thrust_to_weight"] == 2.0  # the spec's derivation of the cost assumes it
    horizon, cost = SPEC["time"]["horizon"], SPEC["reward"]["control_cost"]
    mg = DYN["mass"] * DYN["gravity"]
    full_thrust = -cost * 2 * mg**2
    collision = -horizon * cost * 2 * mg**2
    top = SPEC["arena"]["walls"][3] - SPEC["arena"]["body_radius"]
    env = make_env()
    env.reset(options={"state": np.array([2.5, 0.0, 2.5, 0.0, 0.0, 0.0])})
    rewards, heights = [], []
    for _ in range(horizon):
        _, reward, terminated, truncated, info = env.step(np.ones(2))
        rewards.append(reward)
        heights.append(env.curriculum_state()[2])
        if terminated or truncated:
            break
    assert terminated and not truncated and info["is_failure"] and not info["is_success"]
    assert 3 <= len(rewards) < 20  # about sqrt(2 * 2 m / g) = 0.64 s of climbing
    assert heights[-2] < top <= heights[-1]  # the disc reaches the wall within the last step (none earlier)
    np.testing.assert_allclose(rewards[:-1], full_thrust, rtol=1e-12)
    assert rewards[-1] == pytest.approx(full_thrust + collision, rel=1e-12)
    assert rewards[-1] - rewards[-2] == pytest.approx(collision, rel=1e-9) and collision < -100


def test_wall_collision_goal_and_both():
    x0, x1, y0, y1 = SPEC["arena"]["walls"]
    rad = SPEC["arena"]["body_radius"]
    gx0, _, gy0, _ = SPEC["goal"]["region"]
    _, reward, terminated, info = _step([x1 - rad - 0.05, 1.0, 1.0, 0.0, 0.0, 0.0])  # into the right wall
    assert terminated and info["is_failure"] and reward == pytest.approx(HOVER_COST + COLLISION_COST)
    _, reward, terminated, info = _step([gx0 - 0.05, 1.0, gy0 + 0.1, 0.0, 0.0, 0.0])  # into the goal box
    assert terminated and info["is_success"] and not info["is_failure"]
    assert reward == pytest.approx(HOVER_COST + SPEC["reward"]["goal_bonus"])
    _, reward, terminated, info = _step([gx0 - 0.05, 0.0, gy0 + 0.1, 0.0, 0.0, 0.0])  # short of it
    assert not terminated and reward == pytest.approx(HOVER_COST)
    _, reward, terminated, info = _step([x1 - rad - 0.05, 1.0, gy0 + 0.1, 0.0, 0.0, 0.0])  # goal and wall
    assert terminated and info["is_failure"] and not info["is_success"]
    assert reward == pytest.approx(HOVER_COST + COLLISION_COST)
    _, reward, _, _ = _step([2.5, 0.0, 2.5, 0.0, 0.0, 0.0], action=(1.0, 1.0))  # full thrust
    assert reward == pytest.approx(-CONTROL_COST * 2 * MG**2)


def test_dense_variant_adds_distance_cost():
    dense = load_spec("PlanarQuadDense")
    x0, x1, y0, y1 = dense["goal"]["region"]
    env, reward, _, _ = _step([2.5, 0.0, 2.5, 0.0, 0.0, 0.0], name="PlanarQuadDense")
    x, _, y, *_ = env.curriculum_state()
    dist2 = (x - (x0 + x1) / 2) ** 2 + (y - (y0 + y1) / 2) ** 2
    assert reward == pytest.approx(HOVER_COST - dense["reward"]["dense_goal_cost"] * dist2, rel=1e-12)


# -- env API ----------------------------------------------------------------------------------------------
def test_reset_round_trip_and_starts():
    env = make_env()
    start = np.asarray(SPEC["start"]["state"])
    assert env.test_starts().shape == (1, 6) and np.array_equal(env.test_starts()[0], start)
    assert np.array_equal(env.task.default_starts(), env.test_starts())
    obs, _ = env.reset(seed=0)
    assert obs.shape == (15,) and np.array_equal(env.curriculum_state(), start)
    rng = np.random.default_rng(0)
    for cs in free_poses(env.task, 50, seed=2):
        cs[[1, 3, 5]] = rng.uniform(-3, 3, 3)
        obs, _ = env.reset(options={"state": cs})
        assert np.abs(env.curriculum_state() - cs).max() < 1e-9
        assert np.allclose(obs[:7], [cs[0], cs[1], cs[2], cs[3], np.cos(cs[4]), np.sin(cs[4]), cs[5]])


@pytest.mark.parametrize(
    "state",
    [
        [4.0, 0.0, 0.75, 0.0, 0.0],  # wrong shape
        [4.0, 0.0, np.nan, 0.0, 0.0, 0.0],
        [-1.0, 0.0, 0.75, 0.0, 0.0, 0.0],  # outside the walls
        [4.0, 0.0, 0.75, 0.0, 4.0, 0.0],  # phi outside [-pi, pi]
        [4.0, 1e3, 0.75, 0.0, 0.0, 0.0],
        [1.0, 0.0, 1.0, 0.0, 0.0, 0.0],  # inside an obstacle
        [0.3, 0.0, 2.5, 0.0, 0.0, 0.0],  # disc overlaps the left wall
    ],
)
def test_bad_starts_raise(state):
    with pytest.raises(ValueError):
        make_env().reset(options={"state": state})


def test_bad_actions_and_goal_raise():
    env = make_env()
    env.reset(seed=0)
    for action in (np.array([np.nan, 0.0]), np.zeros(3)):
        with pytest.raises(ValueError):
            env.step(action)
    with pytest.raises(ValueError):
        make_env(goal=(1.0, 2.0))


def test_check_env_and_random_steps():
    env = make_env()
    check_env(env, skip_render_check=True)
    env.reset(seed=0)
    env.action_space.seed(0)
    t = time.perf_counter()
    for _ in range(1000):
        obs, _, terminated, _, _ = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs)
        if terminated:
            env.reset()
    rate = 1000 / (time.perf_counter() - t)
    print(f"PlanarQuad random steps: {rate:.0f} steps/s")


def test_render_shows_rays():
    env = make_env(render_mode="rgb_array", width=160, height=160)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (160, 160, 3) and frame.dtype == np.uint8
    ray = (frame[..., 0] > 200) & (frame[..., 1] > 160) & (frame[..., 2] < 80)  # the yellow rays
    env._renderer.option.flags[mujoco.mjtVisFlag.mjVIS_RANGEFINDER] = False
    plain = env.render()
    ray_plain = (plain[..., 0] > 200) & (plain[..., 1] > 160) & (plain[..., 2] < 80)
    assert ray.sum() > 50 and ray_plain.sum() < ray.sum() / 10
    env.close()
