"""Issue 24: what differs between the released ``normc`` and the default orthogonal initial networks, per seed.

No training: each protocol seed's initial networks are built exactly as a run builds them
(``StackedPolicy.init_seed``: ``Agent`` after ``torch.manual_seed(seed)``) for both ``PPOConfig.init`` values,
and read at two sets of observations of ``CarReleased-v0`` with the initial observation normalization
(identity, clipped to +-obs_clip): the 153 test starts and the goal region (the first stage's starts lie
there). Per network it prints:

- ``pre1``, ``pre2``: the RMS pre-activation of the policy's hidden layers 1 and 2;
- ``sat1``, ``sat2``: the fraction of hidden units with |tanh| > 0.9 (saturated: gradient below 0.19);
- ``|mean|``: the RMS initial mean action (the initial action field; the noise has std 1);
- ``V``: the critic's initial values, mean and spread (std) over the observations.

These are the three properties the issue names (tanh saturation, the initial action field, the critic's initial
values). Which of them decides a seed needs training runs; this script shows how the two inits differ in them.

Usage::

    python studies/released/init_probe.py [--task barc_bench/CarReleased-v0] [--seeds 0-4]
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from barc_bench.cli import seeds_arg
from barc_bench.rl.agent import Agent, initial_agent
from barc_bench.rl.config import PPOConfig

TASK = "barc_bench/CarReleased-v0"


def observations(task_id: str) -> tuple[dict[str, np.ndarray], int]:
    """Observations at the test starts and at 200 states of the goal region (within the goal tolerances), and
    the task's action dimension."""
    import gymnasium as gym

    import barc_bench  # noqa: F401  (registers the tasks)

    env = gym.make(task_id)
    task = env.unwrapped.task
    starts = task.test_starts()
    rng = np.random.default_rng(0)
    goal = np.zeros((200, starts.shape[1]))
    pos_tol, th_tol, v_tol = task.tol
    r, phi = pos_tol * np.sqrt(rng.random(200)), rng.uniform(-np.pi, np.pi, 200)
    goal[:, 0], goal[:, 1] = r * np.cos(phi), r * np.sin(phi)
    goal[:, 2] = task.goal[0] + rng.uniform(-th_tol, th_tol, 200)
    goal[:, 3] = task.goal[1] + rng.uniform(-v_tol, v_tol, 200)
    act_dim = env.action_space.shape[0]
    env.close()
    return {"test starts": task.observation(starts), "goal region": task.observation(goal)}, act_dim


@torch.no_grad()
def properties(agent: Agent, obs: np.ndarray) -> dict[str, float]:
    x = agent.norm(torch.as_tensor(obs, dtype=torch.float32))
    net = agent.head.net
    pre1 = net[0](x)
    h1 = torch.tanh(pre1)
    pre2 = net[2](h1)
    h2 = torch.tanh(pre2)
    mean = net[4](h2)
    v = agent.value_net(torch.as_tensor(obs, dtype=torch.float32))[:, 0]
    return {
        "pre1": pre1.square().mean().sqrt().item(),
        "pre2": pre2.square().mean().sqrt().item(),
        "sat1": (h1.abs() > 0.9).float().mean().item(),
        "sat2": (h2.abs() > 0.9).float().mean().item(),
        "|mean|": mean.square().mean().sqrt().item(),
        "V mean": v.mean().item(),
        "V std": v.std().item(),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default=TASK)
    ap.add_argument("--seeds", type=seeds_arg, default=seeds_arg("0-4"))
    args = ap.parse_args()
    sets, act_dim = observations(args.task)
    obs_dim = next(iter(sets.values())).shape[1]
    cols = ["pre1", "pre2", "sat1", "sat2", "|mean|", "V mean", "V std"]
    for where, obs in sets.items():
        print(f"\n{args.task}, initial networks at the {where} ({len(obs)} observations)\n")
        print("| init | seed | " + " | ".join(cols) + " |")
        print("|---|---:|" + "---:|" * len(cols))
        for init in ("normc", "orthogonal"):
            for seed in args.seeds:
                p = properties(initial_agent(obs_dim, act_dim, PPOConfig(init=init), seed), obs)
                print(f"| {init} | {seed} | " + " | ".join(f"{p[c]:.3f}" for c in cols) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
