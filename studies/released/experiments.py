"""The released profile, item by item: which of the released code's choices make BaRC solve the car.

The profile is the named configuration ``barc-released`` on ``barc_bench/CarReleased-v1`` (the env and BRS
side in ``tasks/car_released.toml``, the curriculum and PPO side in ``barc_bench/curricula/__init__.py``);
its 15 protocol seeds, and ``barc-reference`` (the profile with Algorithm 1's pass test), are the jobs of
``studies/reference/experiments.py``. Each ablation here switches one group of released items back to
Car-v0's choice, on seeds 0-9 at one common budget (30 outer iterations, the claim's horizon, and the
protocol's 8 M frames), trained ``--portable``; its count is compared with the profile's 15 seeds.
``studies/released/README.md`` has the table of items.

The published experiments (``EXPERIMENTS``) are the profile on the protocol's five goals (its runs are on
the board, ``leaderboard/runs/released``) and on the quadrotor as released (``PlanarQuadReleased-v1``: the
released action scale and BRS ranges; its ten protocol seeds are on the board, ``leaderboard/runs/released``).

Usage::

    python studies/released/experiments.py list
    python studies/released/experiments.py run --root /work/runs/released [--only NAME ...]
    python studies/released/experiments.py publish --only quad_released   # a finished profile run onto the board
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

from barc_bench.curricula import CURRICULA, RELEASED_PPO
from barc_bench.experiment.job import Job
from barc_bench.experiment.sweep import run_queue

# the released profile as overrides of the base curriculum "barc": the named configuration's own settings
BARC = dict(CURRICULA["barc-released"].fixed_config)
PPO = {**RELEASED_PPO, "log_extremes": True}  # log_extremes: evidence that the wide bounds are never reached

# name -> task of the published experiments (trained with BARC and PPO on the task's protocol seeds and budget)
EXPERIMENTS: dict[str, str] = {
    "barc_released_goals": "barc_bench/CarReleasedGoals-v0",
    "quad_released": "barc_bench/PlanarQuadReleased-v1",
}

# trained before runs were portable: its published records retrain bit for bit on the CPU kind that trained
# them only; every later experiment trains --portable
NOT_PORTABLE = frozenset({"barc_released_goals"})

RELEASED = "barc_bench/CarReleased-v1"
SEEDS = tuple(range(10))
ITERS, FRAMES = 30, 8_000_000  # the common budget of every ablation


def _without(*keys: str) -> dict:
    return {k: v for k, v in PPO.items() if k not in keys}


def _ablation(name: str, what: str, barc: dict, ppo: dict, task: str = RELEASED) -> Job:
    return Job(
        task,
        "barc",
        seeds=SEEDS,
        ppo=ppo,
        curriculum_config=barc,
        max_iters=ITERS,
        max_frames=FRAMES,
        portable=True,
        name=f"ablations/{name}",
        what=what,
    )


# first the rows five seeds left undetermined (the sampler, the init and its parts, the BRS model, the Adam
# reset), then those whose 0 of 5 already differed from the profile's 4 of 5; the loop is barc-reference
ABLATIONS: dict[str, Job] = {
    job.name.split("/")[-1]: job
    for job in (
        _ablation(
            "ablate_sampler",
            "sampling: rejection sampling of the BRS",
            {"pass_criterion": "selected", "max_rounds": 0},
            PPO,
        ),
        _ablation(
            "ablate_ppo_init", "PPO item: orthogonal init (sqrt(2) hidden, 0.01 mean layer)", BARC, _without("init")
        ),
        _ablation(
            "ablate_ppo_init_policy",
            "PPO init, the policy's only: orthogonal policy, normc critic",
            BARC,
            {**PPO, "init": "orthogonal", "critic_init": "normc"},
        ),
        _ablation(
            "ablate_ppo_init_critic",
            "PPO init, the critic's only: normc policy, orthogonal critic",
            BARC,
            {**PPO, "critic_init": "orthogonal"},
        ),
        _ablation(
            "ablate_brs",
            "BRS model: derived speed and heading-rate bounds, kappa grid +-1, tube mode, ellipsoid target",
            BARC,
            PPO,
            "barc_bench/CarReleasedPaperBRS-v0",
        ),
        _ablation("ablate_ppo_adam", "PPO item: no Adam reset", BARC, _without("reset_adam")),
        _ablation(
            "ablate_env",
            "env (without the goal): Car-v0's bounds, 0.1 s step and arena failure",
            BARC,
            PPO,
            "barc_bench/CarReleasedPaperEnv-v0",
        ),
        _ablation("ablate_ppo", "PPO: 16 envs, no Adam reset, bootstrapped timeouts, orthogonal init", BARC, {}),
        _ablation("ablate_ppo_timeouts", "PPO item: bootstrapped timeouts", BARC, _without("timeout_terminal")),
        _ablation(
            "ablate_ppo_envs", "PPO item: 16 envs of Car-v0's batch", BARC, _without("num_envs", "frames_per_iter")
        ),
    )
}


def experiment(name: str) -> Job:
    """The job of a published experiment: the profile on its task's protocol seeds and budget."""
    portable = name not in NOT_PORTABLE
    return Job(EXPERIMENTS[name], "barc", ppo=PPO, curriculum_config=BARC, portable=portable, name=name)


def command(name: str, root: Path) -> list[str]:
    if name in ABLATIONS:
        return ABLATIONS[name].command(root)
    return experiment(name).command(root)


def run(names: list[str], root: Path) -> int:
    """Train the experiments one after the other (each resumes where a killed run stopped); a failure stops."""
    return run_queue({name: command(name, root) for name in names}, root)


REPO = Path(__file__).resolve().parents[2]


def publish(names: list[str], root: Path, repo: Path = REPO) -> int:
    """Publish finished profile experiments the benchmark's one way (:func:`barc_bench.benchmark.publish.publish`)
    into ``leaderboard/runs/released/<Task>/barc``: config, log and the first, solving and final policies of
    every seed, one record per final policy, then verify and rebuild the page. Refuses ablations (they are
    not leaderboard methods) and an experiment with a seed still training. Returns the number of records that
    do not verify."""
    import tempfile

    from barc_bench.benchmark.publish import is_finished
    from barc_bench.benchmark.publish import publish as publish_jobs

    jobs = []
    for name in names:
        if name not in EXPERIMENTS:
            raise SystemExit(f"{name} is an ablation; only {list(EXPERIMENTS)} are published")
        job = experiment(name)
        open_seeds = [s for s in job.seed_list() if not is_finished(job.run_dir(root, s))]
        if open_seeds:
            raise SystemExit(f"{name}: seeds {open_seeds} have not finished (under {root / name}); nothing published")
        jobs.append((root / job.folder(), replace(job, name=None)))  # on the board: the layout <Task>/barc
    with tempfile.TemporaryDirectory() as tmp:  # the sweep layout <Task>/barc over the lane's <name> folders
        for trained, job in jobs:
            (Path(tmp) / job.folder()).parent.mkdir(parents=True, exist_ok=True)
            (Path(tmp) / job.folder()).symlink_to(trained.resolve())
        return publish_jobs([job for _, job in jobs], Path(tmp), repo / "leaderboard", "runs/released", repo)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("action", choices=["list", "run", "publish"])
    ap.add_argument("--only", nargs="*", help="experiment names (default: the ablations, in order)")
    ap.add_argument("--root", type=Path, default=Path("/work/runs/released"))
    args = ap.parse_args()
    known = [*EXPERIMENTS, *ABLATIONS]
    names = args.only or list(ABLATIONS)
    unknown = [n for n in names if n not in known]
    if unknown:
        ap.error(f"unknown experiments {unknown}; choose from {known}")
    if args.action == "list":
        for n in names:
            print(n, " ".join(command(n, args.root)))
        return 0
    if args.action == "publish":
        return 1 if publish(names, args.root) else 0
    return run(names, args.root)


if __name__ == "__main__":
    sys.exit(main())
