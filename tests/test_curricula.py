"""Curricula: BaRC (Algorithm 1), random (Florensa et al.), none; selection rules and state round trips."""

import numpy as np
import pytest

import barc_bench
from barc_bench.curricula import make_curriculum
from barc_bench.curricula.base import Trained, valid_starts
from barc_bench.rl.success import SuccessMap


def _task(name):
    return barc_bench.make(f"barc_bench/{name}-v0").unwrapped.task


class Driver:
    """Steps a curriculum's outer iterations as the runner does: a Train request, then an answer."""

    def __init__(self, cur):
        self.cur, self.outer = cur, None

    def request(self):
        if self.outer is None:
            self.outer = self.cur.outer_iteration()
        return next(self.outer)

    def propose(self):
        return self.request().rho

    def answer(self, smap, evaluate=None):
        end = self.outer.send(Trained(smap, None if evaluate is None else evaluate(smap.starts)))
        if end.done:
            self.outer.close()
            self.outer = None
        return end


def _fake_map(starts, rates, episodes=4):
    smap = SuccessMap(starts)
    smap.episodes[:] = episodes
    smap.successes[:] = np.round(np.asarray(rates) * episodes).astype(int)
    return smap


@pytest.mark.parametrize("name", ["Car", "PlanarQuad"])
def test_barc_first_stage_samples_valid_starts_near_the_goal(name):
    spec, task = barc_bench.load_spec(name), _task(name)
    cur = make_curriculum("barc", spec, task, np.random.default_rng(0))
    run = Driver(cur)
    req = run.request()
    rho = req.rho
    assert req.evaluate  # BaRC asks for Evaluate(rho)
    assert rho.shape == (cur.config.n_new, len(task.state_names))  # no old starts yet
    assert valid_starts(task, rho).all()
    assert cur.brs.contains(rho).all()
    info = run.answer(_fake_map(rho, np.zeros(len(rho))), lambda s: np.zeros(len(s), dtype=bool)).stage
    lo, hi = info["brs_bounds"]
    assert np.all(np.asarray(lo) <= task.goal_state() + 1e-9) and np.all(task.goal_state() <= np.asarray(hi) + 1e-9)


def test_barc_select_pass_and_replay():
    spec, task = barc_bench.load_spec("Car"), _task("Car")
    cur = make_curriculum("barc", spec, task, np.random.default_rng(1), {"max_rounds": 3})
    run = Driver(cur)
    rho = run.propose()
    rates = np.zeros(len(rho))
    rates[:40] = 1.0  # 40 of 200 >= C_select
    reach = np.arange(len(rho)) < 90  # Evaluate: the policy reaches the goal from 45 % of rho < C_pass
    res = run.answer(_fake_map(rho, rates), lambda s: reach[: len(s)])
    assert not res.done and res.log["frac_selected"] == pytest.approx(0.2)
    assert res.log["frac_successful"] == pytest.approx(0.45)
    np.testing.assert_array_equal(cur.starts, rho[:40])
    assert len(cur.old_starts) == 40
    rho2 = run.propose()
    assert len(rho2) == cur.config.n_new + cur.config.n_old
    # the replayed part comes from old_starts
    assert all(any(np.array_equal(r, o) for o in cur.old_starts) for r in rho2[cur.config.n_new :])
    evaluated = []

    def evaluate(starts):
        evaluated.append(starts)
        return np.arange(len(starts)) < len(starts) // 2  # exactly C_pass = 0.5: passes

    res = run.answer(_fake_map(rho2, np.full(len(rho2), 0.5)), evaluate)  # all at exactly C_select: selected
    assert res.done and res.log["passed"]
    np.testing.assert_array_equal(evaluated[0], rho2)  # Evaluate runs on this round's rho
    # the next stage expands from the selected starts: a bigger set than from the goal alone
    rho3 = run.propose()
    info = run.answer(_fake_map(rho3, np.zeros(len(rho3))), lambda s: np.zeros(len(s), dtype=bool)).stage
    assert info["brs_from"] == len(rho2)


def test_barc_gives_up_after_max_rounds_and_keeps_starts():
    spec, task = barc_bench.load_spec("Car"), _task("Car")
    cur = make_curriculum("barc", spec, task, np.random.default_rng(2), {"max_rounds": 2})
    run = Driver(cur)
    goal = cur.starts.copy()
    for _ in range(2):
        rho = run.propose()
        res = run.answer(_fake_map(rho, np.zeros(len(rho))), lambda s: np.zeros(len(s), dtype=bool))
    assert res.done and not res.log["passed"]
    np.testing.assert_array_equal(cur.starts, goal)  # nothing selected: expand from the same starts again


def test_curriculum_state_round_trip():
    spec, task = barc_bench.load_spec("Car"), _task("Car")
    a = make_curriculum("barc", spec, task, np.random.default_rng(3))
    run = Driver(a)
    rho = run.propose()
    run.answer(_fake_map(rho, np.ones(len(rho))), lambda s: np.ones(len(s), dtype=bool))
    b = make_curriculum("barc", spec, task, np.random.default_rng(3))
    b.load_state_dict(a.state_dict())
    np.testing.assert_array_equal(a.starts, b.starts)
    np.testing.assert_array_equal(a.old_starts, b.old_starts)


def test_random_curriculum_selects_intermediate_difficulty():
    spec, task = barc_bench.load_spec("Car"), _task("Car")
    cur = make_curriculum("random", spec, task, np.random.default_rng(4))
    run = Driver(cur)
    rho = run.propose()
    assert rho.shape == (cur.config.n_new, 5) and valid_starts(task, rho).all()
    # random rollouts from the goal stay within T_B steps of motion of it
    reach = cur.config.brownian_steps * spec["time"]["control_dt"] * spec["dynamics"]["v_limit"]
    assert np.all(np.hypot(rho[:, 0], rho[:, 1]) <= reach + 1e-9)
    smap = _fake_map(rho, np.linspace(0, 1, len(rho)), episodes=100)
    res = run.answer(smap)
    assert res.done
    good = cur.starts
    rates = smap.success_rate
    kept = (rates >= cur.config.r_min) & (rates <= cur.config.r_max)
    assert 0 < kept.sum() < len(rho)
    np.testing.assert_array_equal(good, rho[kept])


def test_random_curriculum_quad_drops_colliding_states():
    spec, task = barc_bench.load_spec("PlanarQuad"), _task("PlanarQuad")
    cur = make_curriculum("random", spec, task, np.random.default_rng(5), {"brownian_steps": 20})
    states = cur.sample_nearby()
    assert len(states) > 0 and not task.start_blocked(states).any()


def test_none_trains_from_task_starts():
    spec, task = barc_bench.load_spec("PlanarQuad"), _task("PlanarQuad")
    run = Driver(make_curriculum("none", spec, task, np.random.default_rng(0)))
    np.testing.assert_array_equal(run.propose(), task.test_starts())
    assert run.answer(_fake_map(task.test_starts(), [0.0])).done


def test_barc_needs_evaluate():
    spec, task = barc_bench.load_spec("Car"), _task("Car")
    run = Driver(make_curriculum("barc", spec, task, np.random.default_rng(0)))
    rho = run.propose()
    with pytest.raises(ValueError, match="Evaluate"):
        run.answer(_fake_map(rho, [1.0] * len(rho)))


def test_unknown_curriculum_and_config_key():
    spec, task = barc_bench.load_spec("Car"), _task("Car")
    with pytest.raises(ValueError, match="unknown curriculum"):
        make_curriculum("magic", spec, task, np.random.default_rng(0))
    with pytest.raises(ValueError, match=r"unknown barc curriculum config keys \['n_neww'\]"):
        make_curriculum("barc", spec, task, np.random.default_rng(0), {"n_neww": 3})
    with pytest.raises(ValueError, match="'n_new' must be"):
        make_curriculum("barc", spec, task, np.random.default_rng(0), {"n_new": "3"})
    with pytest.raises(ValueError, match="sampler must be one of"):
        make_curriculum("barc", spec, task, np.random.default_rng(0), {"sampler": "magic"})


def test_barc_horizon_schedule_grows_t_per_outer_iteration_and_resumes_with_its_t():
    spec, task = barc_bench.load_spec("Car"), _task("Car")
    sched = {"horizon_schedule": [0.1, 0.5, 4], "max_rounds": 2}
    cur = make_curriculum("barc", spec, task, np.random.default_rng(4), sched)
    assert [cur.horizon(k) for k in (0, 1, 2, 4, 9)] == pytest.approx([0.1, 0.2, 0.3, 0.5, 0.5])
    run, seen = Driver(cur), []
    for _ in range(2):  # two outer iterations (nothing passes: each ends after max_rounds)
        for _ in range(2):
            rho = run.propose()
            seen.append(cur.brs.horizon)
            run.answer(_fake_map(rho, np.zeros(len(rho))), lambda s: np.zeros(len(s), dtype=bool))
    assert seen == pytest.approx([0.1, 0.1, 0.2, 0.2])
    # interrupted after the first round of the third iteration: the resume keeps that iteration's T
    run.propose()
    held, state = cur.open_state(), cur.state_dict()
    assert held["horizon"] == pytest.approx(0.3) and state["expansions"] == 3
    again = make_curriculum("barc", spec, task, np.random.default_rng(4), sched)
    again.load_state_dict(state)
    next(again.outer_iteration(resume=held))
    assert again.brs.horizon == pytest.approx(0.3)
    assert again.expansions == 3 and again.horizon(again.expansions) == pytest.approx(0.4)  # the next one's T
    # a fixed T writes no schedule state (old checkpoints keep their contents)
    plain = make_curriculum("barc", spec, task, np.random.default_rng(4))
    Driver(plain).propose()
    assert "horizon" not in plain.open_state() and "expansions" not in plain.state_dict()


@pytest.mark.parametrize(
    "bad",
    [
        {"horizon_schedule": [0.1, 0.5]},
        {"horizon_schedule": [0.0, 0.5, 20]},
        {"horizon_schedule": [0.1, 0.5, 2.5]},
        {"horizon_schedule": [0.1, 0.5, 20], "horizon": 0.2},
    ],
)
def test_barc_horizon_schedule_refuses_bad_values(bad):
    spec, task = barc_bench.load_spec("Car"), _task("Car")
    with pytest.raises(ValueError, match="horizon"):
        make_curriculum("barc", spec, task, np.random.default_rng(0), bad)


@pytest.mark.parametrize("name", ["Car", "PlanarQuad"])
def test_alp_gmm_draws_uniform_starts_then_follows_the_learning_progress(name):
    """ALP-GMM: uniform valid starts until ``fit_rate`` of them have a competence; then a mixture (2 to
    max_components, by AIC) whose components with learning progress draw most of the starts. The state
    round-trips, and the same seed gives the same draws."""
    from barc_bench.curricula.alpgmm import fit_mixture

    spec, task = barc_bench.load_spec(name), _task(name)
    config = {"n_new": 100, "fit_rate": 150, "max_components": 4, "em_iters": 20}
    cur = make_curriculum("alp-gmm", spec, task, np.random.default_rng(0), config)
    run = Driver(cur)
    rho = run.propose()
    assert rho.shape == (100, len(task.state_low)) and valid_starts(task, rho).all()
    span = task.state_high - task.state_low
    near = lambda s: (s - task.state_low)[:, 0] / span[0] < 0.3  # noqa: E731
    # progress only in one slab of the box: competence rises there from one round to the next
    assert run.answer(_fake_map(rho, np.zeros(len(rho)))).log["components"] == 0
    rho2 = run.propose()
    end = run.answer(_fake_map(rho2, near(rho2).astype(float)))
    assert cur.mixture is not None and 2 <= end.log["components"] <= 4 and end.log["mean_alp"] > 0
    rho3 = run.propose()
    assert near(rho3).mean() > near(rho2).mean()  # the teacher moves towards the progress
    twin = make_curriculum("alp-gmm", spec, task, np.random.default_rng(1), config)
    twin.load_state_dict(cur.state_dict())
    np.testing.assert_array_equal(twin.mixture.means, cur.mixture.means)
    again = make_curriculum("alp-gmm", spec, task, np.random.default_rng(0), config)
    np.testing.assert_array_equal(Driver(again).propose(), rho)
    x = np.random.default_rng(3).normal(size=(200, 2)) + np.repeat([[0, 0], [6, 6]], 100, axis=0)
    two, aic2 = fit_mixture(x, 2, np.random.default_rng(0), 30)
    _, aic1 = fit_mixture(x, 1, np.random.default_rng(0), 30)
    assert aic2 < aic1 and sorted(np.round(two.means[:, 0]).tolist()) == [0.0, 6.0]


@pytest.mark.parametrize(("name", "key"), [("barc", "n_new"), ("random", "visited"), ("alp-gmm", "max_components")])
def test_a_huge_count_is_refused_before_training(name, key):
    from barc_bench.curricula import COUNT_LIMITS, build_curriculum_config

    build_curriculum_config(name, {key: COUNT_LIMITS[key]})  # the limit itself is fine
    with pytest.raises(ValueError, match=f"{name} curriculum config key '{key}' is 1000000000000: at most"):
        build_curriculum_config(name, {key: 10**12})
