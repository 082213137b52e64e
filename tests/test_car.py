"""The MuJoCo car against the analytic 5D model; goal detection, arena, test starts, disturbances."""

import gymnasium as gym
import numpy as np
import pytest

import barc_bench
from barc_bench.envs.core import TaskSimulator
from barc_bench.numerics import wrap_angle

SPEC = barc_bench.load_spec("Car")
DYN, GOAL, TS = SPEC["dynamics"], SPEC["goal"], SPEC["test_starts"]
DT = SPEC["time"]["control_dt"]


def car_ode(s, u):
    """Analytic 5D car: xdot = v cos th, ydot = v sin th, thdot = v kappa, vdot = a_v, kappadot = a_kappa."""
    _, _, th, v, k = s.T
    return np.stack([v * np.cos(th), v * np.sin(th), v * k, u[:, 0], u[:, 1]], axis=1)


def rk4_step(s, u, dt, n=20):
    h = dt / n
    for _ in range(n):
        k1 = car_ode(s, u)
        k2 = car_ode(s + h / 2 * k1, u)
        k3 = car_ode(s + h / 2 * k2, u)
        k4 = car_ode(s + h * k3, u)
        s = s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return s


def smooth_controls(rng, n, steps, dyn=DYN):
    """Random smooth controls: cubic-free piecewise-linear interpolation of 6 random knots over the run."""
    knots = rng.uniform(-1, 1, (n, 6, 2))
    t = np.linspace(0, 5, steps)
    u = np.stack([[np.interp(t, np.arange(6), knots[i, :, j]) for j in range(2)] for i in range(n)])
    return np.moveaxis(u, 2, 0) * np.array([dyn["accel_limit"], dyn["kappa_rate_limit"]])  # (steps, n, 2)


@pytest.mark.parametrize("name, heading_tol", [("Car", 0.05), ("CarWideControl", 0.1)])
def test_fidelity_against_rk4(name, heading_tol):
    """From random states with smooth random controls, MuJoCo stays within 5 cm and 0.05 rad of an RK4
    integration of the analytic ODE over 2 s (v and kappa kept inside their limits by both); also with the
    wide control authority of CarWideControl (curvature rates up to 10 1/(m s), where the steering servo's
    lag shows: measured 2.9 cm and 0.051 rad, bound 0.1 rad)."""
    spec = barc_bench.load_spec(name)
    dyn = spec["dynamics"]
    rng = np.random.default_rng(0)
    n, steps = 64, round(2.0 / DT)
    v_max, k_max = dyn["v_limit"], dyn["kappa_limit"]
    cs = np.column_stack(
        [
            rng.uniform(-2, 2, n),
            rng.uniform(-2, 2, n),
            rng.uniform(-np.pi, np.pi, n),
            rng.uniform(-0.7, 0.7, n) * v_max,
            rng.uniform(-0.7, 0.7, n) * k_max,
        ]
    )
    sim = TaskSimulator(spec, n)
    sim.set_states(np.arange(n), cs)
    ref = cs.copy()
    u_all = smooth_controls(rng, n, steps, dyn)
    pos_err = th_err = 0.0
    for u in u_all:
        # keep the reference inside the activation limits the same way the actuators do (no saturation
        # happens for most runs; clip the command where it would)
        u = u.copy()
        u[:, 0] = np.where(np.abs(ref[:, 3] + u[:, 0] * DT) > v_max, 0.0, u[:, 0])
        u[:, 1] = np.where(np.abs(ref[:, 4] + u[:, 1] * DT) > k_max, 0.0, u[:, 1])
        sim.step(u)
        ref = rk4_step(ref, u, DT)
        got = sim.curriculum_state()
        pos_err = max(pos_err, np.abs(got[:, :2] - ref[:, :2]).max())
        th_err = max(th_err, np.abs(wrap_angle(got[:, 2] - ref[:, 2])).max())
    print(f"{name} fidelity over 2 s: max position error {pos_err:.4f} m, max heading error {th_err:.4f} rad")
    assert pos_err < 0.05 and th_err < heading_tol


def test_goal_detection_at_known_states():
    env = gym.make("barc_bench/Car-v0")
    task = env.unwrapped.task
    th_g, v_g = task.goal
    assert (th_g, v_g) == tuple(SPEC["protocol"]["goals"][0])
    at_goal = np.array([[0.0, 0.0, th_g, v_g, 0.3]])
    assert task.is_success(at_goal).all()
    eps = 1e-6
    off = [
        [GOAL["pos_tol"] + eps, 0.0, th_g, v_g, 0.0],
        [0.0, 0.0, th_g + GOAL["theta_tol"] + eps, v_g, 0.0],
        [0.0, 0.0, th_g, v_g + GOAL["v_tol"] + eps, 0.0],
    ]
    assert not task.is_success(np.array(off)).any()
    # heading wraps: theta_g + 2 pi - small is still at the goal
    assert task.is_success(np.array([[0.0, 0.0, wrap_angle(th_g + 2 * np.pi - 0.05), v_g, 0.0]])).all()
    # driving through the goal: start just behind it at the goal speed, heading the goal heading
    back = 0.5 * v_g * DT
    start = [-back * np.cos(th_g), -back * np.sin(th_g), th_g, v_g, 0.0]
    env.reset(seed=0, options={"state": start})
    _, reward, term, trunc, info = env.step(np.zeros(2))
    assert info["is_success"] and term and not trunc and reward == SPEC["reward"]["success"]


def test_leaving_arena_is_terminal_failure():
    env = gym.make("barc_bench/Car-v0")
    hw = SPEC["arena"]["half_width"]
    env.reset(seed=0, options={"state": [hw - 0.05, 0.0, 0.0, DYN["v_limit"], 0.0]})
    _, reward, term, trunc, info = env.step(np.zeros(2))
    assert info["is_failure"] and not info["is_success"] and term and not trunc and reward == 0.0


def test_actions_are_clipped():
    a, b = gym.make("barc_bench/Car-v0"), gym.make("barc_bench/Car-v0")
    for env in (a, b):
        env.reset(seed=0, options={"state": [0.0, 1.0, 0.0, 0.0, 0.0]})
    a.step(np.array([100.0, -100.0]))
    b.step(np.array([DYN["accel_limit"], -DYN["kappa_rate_limit"]]))
    np.testing.assert_array_equal(a.unwrapped.curriculum_state(), b.unwrapped.curriculum_state())


def test_test_starts_behind_the_goal():
    for goal in SPEC["protocol"]["goals"]:
        env = gym.make("barc_bench/Car-v0", goal=goal)
        starts = env.unwrapped.test_starts()
        assert starts.shape == (TS["count"], 5)
        np.testing.assert_array_equal(starts, env.unwrapped.test_starts())  # deterministic
        th_g = goal[0]
        r = np.hypot(starts[:, 0], starts[:, 1])
        ang = np.arctan2(starts[:, 1], starts[:, 0])
        assert np.all((r > 0) & (r <= TS["radius_max"]))
        assert np.all(np.abs(starts[:, :2]) <= TS["box_half"])
        assert np.all(np.abs(wrap_angle(ang - (th_g + np.pi))) <= TS["angle_halfwidth"] + 1e-12)
        assert np.all(np.abs(wrap_angle(starts[:, 2] - th_g)) <= TS["heading_halfwidth"] + 1e-12)
        assert np.all(starts[:, 3:] == 0)


def test_bad_goal_raises():
    with pytest.raises(ValueError, match="v_g"):
        gym.make("barc_bench/Car-v0", goal=(0.0, 5.0))
    with pytest.raises(ValueError, match="theta_g"):
        gym.make("barc_bench/Car-v0", goal=(7.0, 0.5))


# -- disturbances --------------------------------------------------------------------------------------------
START = np.array([0.0, 0.0, 0.3, 1.0, 0.2])


def _run(env_id, actions, seed=0):
    env = gym.make(env_id)
    env.reset(seed=seed, options={"state": START})
    states = []
    for a in actions:
        env.step(a)
        states.append(env.unwrapped.curriculum_state())
    return np.array(states)


def test_nominal_car_has_no_disturbance():
    acts = np.tile([0.5, 0.1], (10, 1))
    np.testing.assert_array_equal(_run("barc_bench/Car-v0", acts, 0), _run("barc_bench/Car-v0", acts, 1))


def test_oversteer_scales_kappa_rate_only():
    scale = barc_bench.load_spec("CarOversteer")["disturbance"]["kappa_rate_scale"]
    acts = np.tile([0.0, 0.2], (5, 1))
    nom, over = _run("barc_bench/Car-v0", acts), _run("barc_bench/CarOversteer-v0", acts)
    dk_nom, dk_over = nom[-1, 4] - START[4], over[-1, 4] - START[4]
    assert dk_over / dk_nom == pytest.approx(scale, rel=1e-3)
    # speed untouched (up to the cornering drag of the front no-slip servo, which grows with kappa)
    np.testing.assert_allclose(over[:, 3], nom[:, 3], atol=1e-4)
    # an a_v command is not scaled
    acts = np.tile([1.0, 0.0], (5, 1))
    np.testing.assert_allclose(_run("barc_bench/CarOversteer-v0", acts), _run("barc_bench/Car-v0", acts), atol=1e-9)


@pytest.mark.parametrize("name", ["CarControlBias", "CarControlNoise"])
def test_control_noise_statistics(name):
    """The speed change over a step reveals the a_v noise: its mean and std match the spec."""
    d = barc_bench.load_spec(name)["disturbance"]
    env = gym.make(f"barc_bench/{name}-v0")
    env.reset(seed=0, options={"state": [0.0, 0.0, 0.0, 0.0, 0.0]})
    dv = []
    for _ in range(150):
        s0 = env.unwrapped.curriculum_state()
        env.step(np.zeros(2))
        dv.append((env.unwrapped.curriculum_state()[3] - s0[3]) / DT)
        env.unwrapped.sim.set_states(np.array([0]), [0.0, 0.0, 0.0, 0.0, 0.0])
    dv = np.array(dv)
    assert dv.mean() == pytest.approx(d["mean"], abs=4 * d["std"] / np.sqrt(len(dv)) + 0.01)
    assert dv.std() == pytest.approx(d["std"], rel=0.25)


def test_velocity_noise_moves_but_is_not_observed():
    std = barc_bench.load_spec("CarVelocityNoise")["disturbance"]["std"]
    acts = np.zeros((20, 2))
    nom, noisy = _run("barc_bench/Car-v0", acts), _run("barc_bench/CarVelocityNoise-v0", acts)
    np.testing.assert_allclose(noisy[:, 3], nom[:, 3], atol=1e-3)  # v itself is not perturbed
    # displacement along the heading per step = (v + d_v) dt: its spread is std * dt
    env = gym.make("barc_bench/CarVelocityNoise-v0")
    env.reset(seed=0)
    steps = []
    for _ in range(200):
        env.unwrapped.sim.set_states(np.array([0]), [0.0, 0.0, 0.0, 1.0, 0.0])
        env.step(np.zeros(2))
        steps.append(env.unwrapped.curriculum_state()[0])
    assert np.std(steps) / DT == pytest.approx(std, rel=0.2)
    assert np.mean(steps) / DT == pytest.approx(1.0, abs=0.2)


def test_same_seed_same_noise():
    acts = np.zeros((10, 2))
    a = _run("barc_bench/CarControlBias-v0", acts, seed=5)
    np.testing.assert_array_equal(a, _run("barc_bench/CarControlBias-v0", acts, seed=5))
    assert not np.array_equal(a, _run("barc_bench/CarControlBias-v0", acts, seed=6))


def test_speed_and_curvature_stay_within_limits():
    """Saturating commands drive v and kappa to their limits and no further (circles of radius >= 1 m)."""
    for sign in (1, -1):
        env = gym.make("barc_bench/Car-v0")
        env.reset(seed=0, options={"state": [0.0, 0.0, 0.0, 0.0, 0.0]})
        for _ in range(25):
            env.step(sign * env.action_space.high)
            s = env.unwrapped.curriculum_state()
            assert abs(s[3]) <= DYN["v_limit"] * (1 + 1e-3) and abs(s[4]) <= DYN["kappa_limit"] * (1 + 1e-6)
        assert s[3] == pytest.approx(sign * DYN["v_limit"], abs=1e-2)
        assert s[4] == pytest.approx(sign * DYN["kappa_limit"], abs=1e-6)
