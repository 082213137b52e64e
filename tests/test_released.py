"""The released profile's switches: each does what the released code did, and each defaults to
Car-v0's behaviour."""

import numpy as np
import pytest
import torch

import barc_bench
from barc_bench.envs.core import TaskSimulator
from barc_bench.kinds.car.task import CarTask
from barc_bench.models import from_spec
from barc_bench.reach import expand_backwards
from barc_bench.rl import PPOConfig
from barc_bench.rl.agent import Agent
from barc_bench.spec import SpecError, load_spec_file

CAR, RELEASED, GOALS = (barc_bench.load_spec(n) for n in ("Car", "CarReleased", "CarReleasedGoals"))
RELEASED_GOAL = (-0.3691, 0.4524)


def _variant(tmp_path, body: str):
    """A spec file extending car_released.toml (written next to copies of it and car.toml)."""
    for spec in (CAR, RELEASED):
        (tmp_path / spec.path.name).write_text(spec.path.read_text())
    path = tmp_path / "variant.toml"
    path.write_text('extends = "car_released.toml"\n' + body)
    return load_spec_file(path)


def test_released_variants_load_through_gym_make():
    for spec in (RELEASED, GOALS):
        env = barc_bench.make(spec.id)
        obs, _ = env.reset(seed=0)
        assert obs.shape == (6,)
        env.close()
    # one released goal per protocol seed
    assert RELEASED["protocol"]["goals"] == [list(RELEASED_GOAL)] * len(RELEASED["protocol"]["seeds"])
    assert GOALS["protocol"]["goals"] == CAR["protocol"]["goals"]
    assert RELEASED["time"]["control_dt"] == 0.099 and RELEASED.substeps == 20


def test_released_test_starts_are_the_153_of_batch_acceptance():
    starts = CarTask(RELEASED, goal=RELEASED_GOAL).test_starts()
    assert starts.shape == (153, 5)
    # the released draw: legacy RandomState(2018), angles, radii, headings per batch of 100
    rng = np.random.RandomState(2018)
    ang = rng.uniform(RELEASED_GOAL[0] + np.pi - np.pi / 4, RELEASED_GOAL[0] + np.pi + np.pi / 4, 100)
    rad = rng.uniform(0.0, 3 * np.sqrt(2), 100)
    x, y = rad * np.cos(ang), rad * np.sin(ang)
    ok = (np.abs(x) <= 3) & (np.abs(y) <= 3)
    np.testing.assert_allclose(starts[: ok.sum(), 0], x[ok])
    np.testing.assert_allclose(starts[: ok.sum(), 1], y[ok])
    assert np.all(starts[:, 3:] == 0)
    # the default sampler is untouched: Car-v0 keeps exactly count starts
    assert CarTask(CAR).test_starts().shape == (100, 5)


def test_actions_beyond_car_bounds_are_not_clipped_up_to_the_wide_bound():
    action = np.array([[6.0, 8.0]])  # a_v 3 x Car-v0's bound, a_kappa 16 x; both inside CarReleased's 10
    after = {}
    for spec in (CAR, RELEASED):
        sim = TaskSimulator(spec, 1, goals=[RELEASED_GOAL], nthread=1)
        sim.set_states(np.array([0]), np.array([[0.0, 0.0, 0.0, 0.0, 0.0]]))
        for _ in range(3):
            sim.step(action)
        after[spec.name] = sim.curriculum_state()[0]
        dt = spec["time"]["control_dt"]
    # CarReleased: v and kappa follow the unclipped rates (servo-tracked: within a few percent)
    np.testing.assert_allclose(after["CarReleased"][3:], [6.0 * 3 * dt, 8.0 * 3 * dt], rtol=0.05)
    assert after["CarReleased"][4] > CAR["dynamics"]["kappa_limit"]  # beyond Car-v0's |kappa| <= 1
    # Car-v0 (the default): actions clipped to 2 and 0.5
    np.testing.assert_allclose(after["Car"][3:], [2.0 * 0.3, 0.5 * 0.3], rtol=0.05)
    # the wide bounds themselves hold: a huge command stops at |a| <= 10
    sim = TaskSimulator(RELEASED, 1, goals=[RELEASED_GOAL], nthread=1)
    np.testing.assert_allclose(sim.check_actions([[100.0, -100.0]], 1), [[10.0, -10.0]])
    assert RELEASED["dynamics"]["v_limit"] == 10.0 and RELEASED["dynamics"]["kappa_limit"] == 4.0


def test_no_arena_failure_switch():
    far = np.array([[6.0, 0.0, 0.0, 0.5, 0.0]])
    z = np.zeros((1, 20, 5))
    _, _, failure = CarTask(RELEASED, goal=RELEASED_GOAL).outcome(far, z, None)
    assert not failure.any()
    _, _, failure = CarTask(CAR).outcome(far, z, None)
    assert failure.all()  # the default keeps the arena failure


def test_spec_checks_of_the_new_keys(tmp_path):
    with pytest.raises(SpecError, match="arena.failure"):
        _variant(tmp_path, "[arena]\nfailure = 1\n")
    with pytest.raises(SpecError, match="test_starts.sampler"):
        _variant(tmp_path, '[test_starts]\nsampler = "bogus"\n')
    with pytest.raises(SpecError, match="curriculum.speed_range"):
        _variant(tmp_path, "[curriculum]\nspeed_range = [2.0, 0.0]\n")
    with pytest.raises(SpecError, match="curriculum.heading_rate_limit"):
        _variant(tmp_path, "[curriculum]\nheading_rate_limit = -1.0\n")


def _planar_bounds(spec):
    model = from_spec(spec)
    sub = next(s for s in model.subsystems if s.name == "x_theta")
    dyn = sub.build({3: (-0.5, 1.5), 4: (-0.2, 0.2)})  # v and kappa ranges of some earlier stage
    return np.asarray(dyn.u_lo), np.asarray(dyn.u_hi)


def test_brs_speed_and_heading_rate_switches(tmp_path):
    lo, hi = _planar_bounds(RELEASED)
    np.testing.assert_allclose(lo, [0.0, -1.0])  # released: d in [0, 2], |w| <= 1
    np.testing.assert_allclose(hi, [2.0, 1.0])
    lo, hi = _planar_bounds(CAR)  # default: from the v and kappa sets (reverse speeds, interval product)
    np.testing.assert_allclose(lo, [-0.5, -0.3])
    np.testing.assert_allclose(hi, [1.5, 0.3])
    # each switch on its own: without the speed range, then without the heading rate
    sp = _variant(tmp_path, "")
    del sp.data["curriculum"]["speed_range"]
    np.testing.assert_allclose(_planar_bounds(sp), [[-0.5, -1.0], [1.5, 1.0]])
    sp = _variant(tmp_path, "")
    del sp.data["curriculum"]["heading_rate_limit"]
    np.testing.assert_allclose(_planar_bounds(sp), [[0.0, -0.3], [2.0, 0.3]])
    model = from_spec(RELEASED)
    assert model.mode == "set"
    np.testing.assert_allclose(model.state_hi[3:], [2.0, 0.1])  # the released v and kappa grids


def test_released_brs_model_changes_the_set():
    goal = CarTask(RELEASED, goal=RELEASED_GOAL).goal_state()[None]
    spec_default = _default_brs(RELEASED)
    a, b = expand_backwards(from_spec(RELEASED), goal), expand_backwards(from_spec(spec_default), goal)
    # no reverse speed: the released set reaches further behind the goal's heading (d >= 0 only)
    assert not np.allclose(a.bounds[0], b.bounds[0])
    rng = np.random.default_rng(0)
    pts = rng.uniform(a.bounds[0], a.bounds[1], size=(4000, 5))
    assert (a.contains(pts) != b.contains(pts)).any()


def _default_brs(spec):
    """``spec`` with every BRS key of the released profile switched back to car.toml's."""
    from barc_bench.spec import TaskSpec

    data = {**spec.data, "curriculum": dict(spec.data["curriculum"])}
    for key in ("speed_range", "heading_rate_limit", "v_limit", "kappa_limit"):
        data["curriculum"].pop(key)
    data["curriculum"]["mode"] = CAR["curriculum"]["mode"]
    data["dynamics"] = dict(CAR["dynamics"])
    return TaskSpec(spec.path, data)


def test_normc_init_statistics():
    torch.manual_seed(0)
    agent = Agent(6, 2, PPOConfig(init="normc"))
    for name, norm in (("head.net.0", 1.0), ("head.net.2", 1.0), ("head.net.4", 0.01), ("value_net.net.4", 1.0)):
        w = dict(agent.named_parameters())[f"{name}.weight"].detach()
        np.testing.assert_allclose(w.norm(dim=1).numpy(), norm, rtol=1e-5)  # each unit's incoming weights
        assert not torch.any(dict(agent.named_parameters())[f"{name}.bias"])
    torch.manual_seed(0)
    default = Agent(6, 2, PPOConfig())
    w = default.head.net[2].weight.detach()
    # orthogonal with gain sqrt(2): W W^T = 2 I (the default, unchanged)
    np.testing.assert_allclose((w @ w.T).numpy(), 2 * np.eye(64), atol=1e-5)
    assert PPOConfig().init == "orthogonal" and not PPOConfig().timeout_terminal
    with pytest.raises(ValueError, match="init"):
        PPOConfig(init="xavier")


def test_critic_init_splits_the_init_between_the_networks():
    """critic_init initializes the value MLP alone: the policy's weights stay those of ``init`` (it is drawn
    first), the critic's are those of the other init; None or init's own value changes nothing, and to_dict
    leaves it out while None (earlier runs' config.json keep their content)."""

    def build(**kw):
        torch.manual_seed(3)
        return {k: v.detach() for k, v in Agent(6, 2, PPOConfig(**kw)).state_dict().items()}

    ortho, normc = build(), build(init="normc")
    split = build(critic_init="normc")
    for key in (k for k in split if k.startswith("head.")):
        assert torch.equal(split[key], ortho[key]), key
    w = split["value_net.net.2.weight"]
    np.testing.assert_allclose(w.norm(dim=1).numpy(), 1.0, rtol=1e-5)  # normc's rows, not orthogonal's
    assert not torch.allclose(w @ w.T, 2 * torch.eye(64), atol=1e-3)
    for key, value in build(critic_init="orthogonal").items():
        assert torch.equal(value, ortho[key]), key
    assert not torch.equal(
        build(init="normc", critic_init="orthogonal")["value_net.net.0.weight"], normc["value_net.net.0.weight"]
    )
    assert (
        "critic_init" not in PPOConfig().to_dict()
        and PPOConfig(critic_init="normc").to_dict()["critic_init"] == "normc"
    )
    with pytest.raises(ValueError, match="critic_init"):
        PPOConfig(critic_init="xavier")


def test_timeout_terminal_stops_the_bootstrap(monkeypatch):
    """With timeout_terminal the GAE sees horizon cuts as terminal; by default they bootstrap."""
    import barc_bench.rl.train as train

    seen = {}

    def spy(gamma, lmbda, value, next_value, reward, done, terminated, time_dim):
        seen["done"], seen["terminated"] = done.clone(), terminated.clone()
        return torch.zeros_like(value), torch.zeros_like(value)

    monkeypatch.setattr(train, "generalized_advantage_estimate", spy)
    spec = barc_bench.load_spec("Car")
    far = np.array([[-3.0, -3.0, 0.0, 0.0, 0.0]])  # no success within the horizon
    for flag in (False, True):
        cfg = PPOConfig(num_envs=1, frames_per_iter=256, minibatch_size=64, epochs=1, timeout_terminal=flag)
        trainer = train.PopulationTrainer(spec, cfg, [0], nthread=1)
        trainer.horizon = 50  # cut episodes within one batch
        trainer.train_policy([0], [far], 1)
        trainer.close()
        assert seen["done"].any()
        assert bool(torch.equal(seen["terminated"], seen["done"])) == flag


def test_squared_target_is_the_released_cylinder_with_the_same_set():
    from barc_bench.reach.grid import Grid
    from barc_bench.reach.targets import ellipsoid_union

    grid = Grid([-1.0, -np.pi], [1.0, np.pi], [41, 32], [False, True])
    centres, r = np.array([[0.2, 0.5], [-0.3, -1.0]]), np.array([0.1, 0.1])
    sq = ellipsoid_union(grid, centres, r, squared=True)
    el = ellipsoid_union(grid, centres, r)
    nodes = grid.states().reshape(-1, 2)
    d2 = np.min([np.sum((nodes - c) ** 2, axis=1) for c in centres], axis=0)
    np.testing.assert_allclose(sq.reshape(-1), np.minimum(d2 - 0.01, 2.0), atol=1e-12)
    assert np.array_equal(sq <= 0, el <= 0)
    assert from_spec(RELEASED).target == "squared" and from_spec(CAR).target == "ellipsoid"


def test_log_extremes_records_the_largest_actions_and_observations():
    import barc_bench.rl.train as train

    far = np.array([[-3.0, -3.0, 0.0, 0.0, 0.0]])
    for flag in (False, True):
        cfg = PPOConfig(num_envs=1, frames_per_iter=128, minibatch_size=64, epochs=1, log_extremes=flag)
        trainer = train.PopulationTrainer(RELEASED, cfg, [0], goals=[RELEASED_GOAL], nthread=1)
        trainer.train_policy([0], [far], 2)
        stats = trainer.last_stats[0]
        trainer.close()
        assert ("max_abs_action" in stats) == flag and ("max_abs_obs" in stats) == flag
    assert len(stats["max_abs_action"]) == 2 and len(stats["max_abs_obs"]) == 6
    assert 0 < max(stats["max_abs_action"]) < 10  # std-1 noise: far from the +-10 bound
    assert stats["max_abs_obs"][0] >= 3.0  # x starts at -3


PAPER_ENV, PAPER_BRS = (barc_bench.load_spec(n) for n in ("CarReleasedPaperEnv", "CarReleasedPaperBRS"))
ENV_TABLES = ("time", "dynamics", "arena")


def test_each_ablation_variant_switches_exactly_its_group_back():
    """CarReleasedPaperEnv is CarReleased with car.toml's env tables; CarReleasedPaperBRS is CarReleased with
    Car-v0's BRS model (the same value function as Car-v0's, node for node)."""
    tables = [t for t in RELEASED.data if t not in ("task", "paper")]
    own = ("seeds", "goals")  # the ablations keep CarReleased-v0's five protocol seeds, each the released goal

    def mine(spec, table):
        return {k: v for k, v in spec[table].items() if k not in own}

    for table in tables:
        want = mine(CAR if table in ENV_TABLES else RELEASED, table)
        assert {k: PAPER_ENV[table][k] for k in want} == want, table
        if table != "curriculum":
            assert mine(PAPER_BRS, table) == mine(RELEASED, table), table
    for variant in (PAPER_ENV, PAPER_BRS):
        assert variant["protocol"]["seeds"] == CAR["protocol"]["seeds"]
        assert variant["protocol"]["goals"] == [list(RELEASED_GOAL)] * len(CAR["protocol"]["seeds"])
    assert PAPER_ENV["arena"]["failure"] is True and PAPER_ENV.substeps == CAR.substeps
    goal = CarTask(RELEASED, goal=RELEASED_GOAL).goal_state()[None]
    mine, car = expand_backwards(from_spec(PAPER_BRS), goal), expand_backwards(from_spec(CAR), goal)
    assert from_spec(PAPER_BRS).mode == "tube" and from_spec(PAPER_BRS).target == "ellipsoid"
    for a, b in zip(mine.parts, car.parts, strict=True):
        assert np.array_equal(a.values, b.values)
    assert not np.array_equal(expand_backwards(from_spec(RELEASED), goal).parts[2].values, car.parts[2].values)


def test_derived_names_car_v0s_bounds_and_nothing_else_is_a_string(tmp_path):
    lo, hi = _planar_bounds(
        _variant(tmp_path, '[curriculum]\nspeed_range = "derived"\nheading_rate_limit = "derived"\n')
    )
    np.testing.assert_allclose([lo, hi], _planar_bounds(CAR))
    for key in ("speed_range", "heading_rate_limit"):
        with pytest.raises(SpecError, match=f"curriculum.{key}"):
            _variant(tmp_path, f'[curriculum]\n{key} = "bogus"\n')


def test_the_quads_released_variant_is_the_released_step_scale_brs_and_set_mode():
    """PlanarQuadReleased: the released 0.099 s step, the released action scale (a in [-3, 3], thrust
    (0.5 + a / 6) T_max, so PPO's unit std explores a third of the suite's thrust noise), the released BRS
    ranges and omega radius, the set mode; everything else is PlanarQuad's."""
    from barc_bench.kinds.planar_quad.physics import max_thrust, thrusts

    quad, released = barc_bench.load_spec("PlanarQuad"), barc_bench.load_spec("PlanarQuadReleased")
    assert released["time"]["control_dt"] == 0.099 and released.substeps == quad.substeps == 20
    assert from_spec(released).mode == "set" and from_spec(quad).mode == "tube"
    for table in quad.data:
        if table not in ("task", "paper", "time", "curriculum", "dynamics"):
            assert released[table] == quad[table], table
    assert {**released["dynamics"], "action_limit": 1.0} == quad["dynamics"]
    a = np.array([-3.0, -1.0, 0.0, 1.5, 3.0])
    np.testing.assert_allclose(thrusts(released, a), (0.5 + a / 6) * max_thrust(released))
    cur = released["curriculum"]
    assert cur["range"] == {"vx": [-2.5, 2.5], "vy": [-2.5, 2.5], "omega": [-0.5236, 0.5236]}
    assert cur["radius"]["omega"] == 0.1 and {**cur["radius"], "omega": 0.25} == quad["curriculum"]["radius"]
    assert barc_bench.make(released.id).action_space.high.tolist() == [3.0, 3.0]
    env = barc_bench.make(released.id)
    obs, _ = env.reset(seed=0)
    obs2, *_ = env.step(np.zeros(2))
    # a = 0 is the released exact hover: the start stays put
    assert obs.shape == (15,) and np.allclose(obs2[:4], obs[:4], atol=1e-6)
    env.close()
