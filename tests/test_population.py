"""The population learner: its PPO loss and gradients are ClipPPOLoss's; a seed trained in a population is
bit-identical to the same seed trained alone; populations resume."""

import json
import subprocess
import sys

import numpy as np
import pytest
import torch
from every_row_rollouts import every_row_evaluate_population
from tensordict import TensorDict
from torchrl.objectives import ClipPPOLoss

import barc_bench
from barc_bench.experiment import runner
from barc_bench.experiment.runner import Population, RunConfig, population_dirs, strip_timing
from barc_bench.rl import PPOConfig, rollouts
from barc_bench.rl.ppo import HALF_LOG_2PI, Minibatch, ppo_losses_and_grads
from barc_bench.rl.stacked import StackedPolicy, Working

SPEC = barc_bench.load_spec("Car")


def _policy(k: int, cfg: PPOConfig, obs_dim=6, act_dim=2) -> StackedPolicy:
    space = barc_bench.make(SPEC.id).action_space
    policy = StackedPolicy(obs_dim, act_dim, cfg, k, space.low, space.high)
    gen = torch.Generator().manual_seed(7)
    for j in range(k):
        policy.init_seed(j, 100 + j)
        policy.norms.update(j, torch.randn(500, obs_dim, generator=gen) * (1 + j) + j)  # non-trivial norms
        # move the last layers and log-std away from their (near-zero) initialization
        state = policy.export_agent(j)
        for key in ("head.net.4.weight", "head.net.4.bias", "head.log_std", "value_net.net.4.bias"):
            state[key] = state[key] + 0.3 * torch.randn(state[key].shape, generator=gen)
        policy.import_agent(j, state)
    policy.norms.refresh()
    return policy


def _minibatch(policy: StackedPolicy, k: int, b: int = 64) -> Minibatch:
    gen = torch.Generator().manual_seed(3)
    obs = torch.randn(k, b, policy.obs_dim, generator=gen) * 2
    action = torch.randn(k, b, policy.act_dim, generator=gen)
    # old log-probs near the current ones, so some ratios fall inside the clip range and some outside
    work = Working(policy.flat, policy.layout)
    loc, log_scale, _ = policy.forward(work.views, policy.normalize(obs, policy.norms.of(list(range(k)))))
    z = (action - loc) * torch.exp(-log_scale)
    log_prob = (-0.5 * z * z - log_scale).sum(-1) + 0.3 * torch.randn(k, b, generator=gen)
    return Minibatch(obs, action, log_prob, torch.randn(k, b, generator=gen), torch.randn(k, b, generator=gen))


@pytest.fixture(params=["float64", "float32"])
def precision(request):
    """(atol, rtol). float64: the maths must agree to 1e-6 (rounding is ~1e-15). float32, the trainer's
    precision: to 1e-5 absolute or 1e-4 relative. Summation order differs from autograd's and with the thread
    count and CPU kernels: a log_std gradient of 4.8 differed by 2.1e-5 (4.4e-6 relative) on one thread of an
    AMD EPYC, so an absolute 1e-5 alone held on one machine only; a wrong formula is off by O(1)."""
    old = torch.get_default_dtype()
    torch.set_default_dtype(getattr(torch, request.param))
    yield (1e-6, 0.0) if request.param == "float64" else (1e-5, 1e-4)
    torch.set_default_dtype(old)


@pytest.mark.parametrize("normalized_actions, entropy_coeff", [(False, 0.0), (True, 0.01)])
def test_loss_and_gradients_equal_clip_ppo_loss(normalized_actions, entropy_coeff, precision):
    tol, rtol = precision
    cfg = PPOConfig(normalized_actions=normalized_actions, entropy_coeff=entropy_coeff)
    k = 3
    policy = _policy(k, cfg)
    mb = _minibatch(policy, k)
    work = Working(policy.flat, policy.layout)
    ours, grads = ppo_losses_and_grads(
        policy, work.views, policy.norms.of(list(range(k))), mb, cfg.clip_epsilon, cfg.critic_coeff, entropy_coeff
    )
    rows = work.unpack(work.gather(grads))
    clipped_somewhere = False
    for j in range(k):
        agent = policy.agent(j)
        loss = ClipPPOLoss(
            agent.actor,
            agent.critic,
            clip_epsilon=cfg.clip_epsilon,
            entropy_bonus=entropy_coeff > 0,
            entropy_coeff=entropy_coeff if entropy_coeff > 0 else None,
            critic_coeff=cfg.critic_coeff,
            loss_critic_type="l2",
            normalize_advantage=False,
        )
        td = TensorDict(
            {
                "observation": mb.obs[j],
                "action": mb.action[j],
                loss.tensor_keys.sample_log_prob: mb.log_prob[j] - policy.act_dim * HALF_LOG_2PI,
                "advantage": mb.advantage[j][:, None],
                "value_target": mb.value_target[j][:, None],
            },
            batch_size=[mb.obs.shape[1]],
        )
        out = loss(td)
        total = sum(v for key, v in out.items() if key.startswith("loss_"))
        agent.zero_grad()
        total.backward()
        for key in ("loss_objective", "loss_critic", "kl_approx", "clip_fraction") + (
            ("loss_entropy",) if entropy_coeff > 0 else ()
        ):
            torch.testing.assert_close(
                ours[key][j], out[key].detach().reshape(()).to(ours[key].dtype), rtol=rtol, atol=tol
            )
        clipped_somewhere |= float(out["clip_fraction"]) > 0
        expected = policy.unflatten(rows[j])
        for name, param in agent.named_parameters():
            if name.startswith(("actor.", "critic.")):
                continue
            torch.testing.assert_close(
                expected[name],
                param.grad.to(expected[name].dtype),
                rtol=rtol,
                atol=tol,
                msg=lambda m, name=name: f"{name}: {m}",
            )
    assert clipped_somewhere  # the clipped branch was exercised


def test_stacked_forward_equals_agent():
    cfg = PPOConfig()
    policy = _policy(2, cfg)
    obs = torch.randn(2, 10, 6)
    loc = policy.act_deterministic([0, 1], obs)
    for j in range(2):
        agent = policy.agent(j)
        torch.testing.assert_close(loc[j], agent.head(obs[j])[0], rtol=0, atol=1e-6)
        np.testing.assert_allclose(agent.act_deterministic(obs[j].numpy()), loc[j].numpy(), atol=1e-6)


def test_export_import_round_trip():
    cfg = PPOConfig()
    a, b = _policy(3, cfg), StackedPolicy(6, 2, cfg, 3)
    for j in range(3):
        b.import_agent(j, a.export_agent(j))
    assert torch.equal(a.flat, b.flat) and torch.equal(a.norms.mean, b.norms.mean)


TINY_PPO = {"num_envs": 16, "frames_per_iter": 512, "epochs": 2, "minibatch_size": 64}
TINY_CUR = {
    "barc": {"ppo_iters": 1, "max_rounds": 3, "c_pass": 0.3, "n_new": 20, "n_old": 10},
    "random": {"ppo_iters": 1, "n_new": 20, "n_old": 10, "visited": 100},
}


def _population(root, curriculum, seeds, iters=2, ppo=None):
    cfgs = [
        RunConfig(
            task=SPEC.id,
            curriculum=curriculum,
            seed=s,
            max_iters=iters,
            ppo={**TINY_PPO, **(ppo or {})},
            curriculum_config=TINY_CUR[curriculum],
            threads=1,
            stop_when_solved=False,
        )
        for s in seeds
    ]
    pop = Population(population_dirs(root, seeds), cfgs)
    logs = pop.run(progress=False, verbose=False)
    pop.close()
    return logs


@pytest.mark.parametrize("curriculum", ["barc", "random"])
def test_seed_in_population_is_bit_identical_to_seed_alone(tmp_path, curriculum):
    alone = _population(tmp_path / "alone", curriculum, [3])[0]
    together = _population(tmp_path / "pop", curriculum, [0, 1, 2, 3, 4])
    assert [r["iteration"] for r in alone] == [0, 1]
    assert [strip_timing(r) for r in together[3]] == [strip_timing(r) for r in alone]
    assert any(strip_timing(r) != strip_timing(together[3][i]) for i, r in enumerate(together[0]))  # seeds differ
    for it in (0, 1):
        a = torch.load(tmp_path / "alone" / "seed3" / "policies" / f"iter_{it:04d}.pt", weights_only=True)
        p = torch.load(tmp_path / "pop" / "seed3" / "policies" / f"iter_{it:04d}.pt", weights_only=True)
        assert all(torch.equal(a["agent"][key], p["agent"][key]) for key in a["agent"])
    if curriculum == "barc":  # rounds and stages of different seeds ran out of step with each other
        assert len({tuple(r["rounds"] for r in log) for log in together}) > 1


def test_kl_early_stop_is_per_seed_and_leaves_the_population_uncoupled(tmp_path):
    """With target_kl each seed stops its epochs on its own KL: seed 3 in a population makes the same updates
    and numbers as alone, seeds stop after different numbers of updates, and the log says how many."""
    ppo = {"target_kl": 0.002}
    alone = _population(tmp_path / "alone", "random", [3], iters=1, ppo=ppo)[0]
    together = _population(tmp_path / "pop", "random", [0, 1, 2, 3, 4], iters=1, ppo=ppo)
    assert [strip_timing(r) for r in together[3]] == [strip_timing(r) for r in alone]
    full = 2 * TINY_PPO["frames_per_iter"] // TINY_PPO["minibatch_size"]  # epochs x minibatches
    updates = [log[0]["round_log"][-1]["ppo"]["ppo_updates"] for log in together]
    assert all(1 <= n <= full for n in updates) and min(updates) < full, updates
    assert len(set(updates)) > 1, updates  # the seeds stopped apart
    plain = _population(tmp_path / "plain", "random", [3], iters=1)[0]
    assert "ppo_updates" not in plain[0]["round_log"][-1]["ppo"]  # no early stop: the row as before


@pytest.mark.slow
def test_barc_rows_are_those_of_the_evaluation_that_steps_every_start(tmp_path, monkeypatch):
    """A BaRC population of 2 over 3 outer iterations: Evaluate(rho), which simulates each distinct start of
    rho once (rho replays old starts with replacement), gives every log row (timings aside) and every pass or
    fail of the evaluation that stepped every start of rho (``tests/every_row_rollouts.py``)."""
    simulated, starts = [], []
    new_evaluate = rollouts.evaluate_population

    def counting(policy, spec, items):
        starts.append(sum(len(s) for _, s, _, _ in items))
        simulated.append(sum(len(rollouts.distinct_starts(s)[0]) for _, s, _, _ in items))
        return new_evaluate(policy, spec, items)

    monkeypatch.setattr(runner, "evaluate_population", counting)
    new = _population(tmp_path / "new", "barc", [0, 1], iters=3)
    monkeypatch.setattr(runner, "evaluate_population", every_row_evaluate_population)
    old = _population(tmp_path / "old", "barc", [0, 1], iters=3)
    assert [[strip_timing(r) for r in log] for log in new] == [[strip_timing(r) for r in log] for log in old]
    passed = [r["passed"] for log in new for row in log for r in row["round_log"]]
    assert True in passed and False in passed
    assert sum(simulated) < sum(starts)  # duplicates were simulated once


def test_population_folders_are_ordinary_runs(tmp_path):
    from barc_bench.benchmark.scoring import evaluate_run

    _population(tmp_path, "random", [0, 1], iters=1)
    for s in (0, 1):
        rec = evaluate_run(tmp_path / f"seed{s}", results_dir=tmp_path / "results")
        assert rec["seed"] == s and rec["method"] == "random"
        cfg = json.loads((tmp_path / f"seed{s}" / "config.json").read_text())
        assert cfg["run"]["seed"] == s and tuple(cfg["goal"]) == tuple(SPEC["protocol"]["goals"][s])


def test_population_rejects_mixed_or_duplicate_seeds(tmp_path):
    cfg = RunConfig(task=SPEC.id, curriculum="none", seed=0, ppo=TINY_PPO)
    with pytest.raises(ValueError, match="seeds of a population must differ"):
        Population([tmp_path / "a", tmp_path / "b"], [cfg, cfg])
    other = RunConfig(task=SPEC.id, curriculum="random", seed=1, ppo=TINY_PPO)
    with pytest.raises(ValueError, match="shares curriculum"):
        Population([tmp_path / "c", tmp_path / "d"], [cfg, other])


def test_cli_trains_a_population(tmp_path):
    cmd = [
        sys.executable,
        "-m",
        "barc_bench.cli",
        "train",
        "--task",
        SPEC.id,
        "--curriculum",
        "none",
        "--seeds",
        "0-1",
        "--out",
        str(tmp_path),
        "--max-iters",
        "1",
        "--threads",
        "1",
        "--ppo",
        json.dumps(TINY_PPO),
        "--curriculum-config",
        json.dumps({"ppo_iters": 1}),
    ]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    for s in (0, 1):
        rows = [json.loads(line) for line in (tmp_path / f"seed{s}" / "log.jsonl").read_text().splitlines()]
        assert [r["iteration"] for r in rows] == [0]
        assert (tmp_path / f"seed{s}" / "policies" / "iter_0000.pt").is_file()
