"""The released profile of issue 24: BaRC as the authors' released code ran the car, every item a switch.

Env side: the task ``barc_bench/CarReleased-v0`` (``tasks/car_released.toml``, the released single goal) and
``barc_bench/CarReleasedGoals-v0`` (the protocol's five goals); the quad's is ``barc_bench/PlanarQuadReleased-v0``.
BRS side: the ``[curriculum]`` keys of those files. Curriculum and PPO sides: :data:`BARC` and :data:`PPO`
below, passed as ``--curriculum-config`` and ``--ppo``. Each key is one item; dropping it switches that item
back to Car-v0's choice. The ablations of groups 1 and 2 are task variants (``CarReleasedPaperEnv-v0``,
``CarReleasedPaperBRS-v0``).
``studies/released/README.md`` has the table.

Usage::

    python studies/released/experiments.py list                  # the command lines
    python studies/released/experiments.py run --root /work/runs/released [--only NAME ...]
    python studies/released/experiments.py publish --only quad_released   # a finished profile run onto the board
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import NamedTuple

from barc_bench.experiment.sweep import run_queue, train_command
from barc_bench.spec import load_spec

# the curriculum side: the released contour_edges sampler; its pass test |selected| / |unique starts of rho|
# >= 0.5 from the training episodes, with no round cap. (Select by mean training return in [0.5, 1.0] and
# replay with replacement are BaRC's defaults already.)
BARC = {"sampler": "contour_edges", "pass_criterion": "selected", "max_rounds": 0}
# the PPO side: one env with 2048-frame batches, Adam reset at every TrainPolicy, timeouts terminal, ppo1's
# normc initialization. (In-progress episodes dropped at each TrainPolicy, gamma 0.998, std 1 in physical
# units and observations clipped to +-5 are the defaults already.)
PPO = {
    "num_envs": 1,
    "frames_per_iter": 2048,
    "reset_adam": True,
    "timeout_terminal": True,
    "init": "normc",
    "log_extremes": True,  # not a released item: the evidence that the wide bounds are never reached
}
# name -> task; each at the task's protocol budget and its protocol seeds, stopping when solved (the car: 100
# outer iterations, 8 M frames, seeds 0-4; the quad: 40, 4 M, seeds 0-9)
EXPERIMENTS: dict[str, str] = {
    "barc_released": "barc_bench/CarReleased-v0",
    "barc_released_goals": "barc_bench/CarReleasedGoals-v0",
    "quad_released": "barc_bench/PlanarQuadReleased-v0",  # the quad's profile: its task side, BARC and PPO
}
# Ablations on the released single goal: one group of released items switched back to Car-v0's choice at a
# time. The claim reads outer iterations 1-30, so they stop at 30, or at ABLATION_FRAMES.
RELEASED = EXPERIMENTS["barc_released"]


# Since session 15, an ablation seed also stops at 4 M frames, half the car's protocol budget of 8 M. The released
# pass test has no round cap, so a seed stuck in a stage otherwise runs to 8 M frames (100+ rounds, hours of a
# core) without changing its ablation's verdict. No car seed of the profile or its ablations has solved after
# 1.68 M frames (barc_released_seeds_5_9 seed 6); ablate_ppo_init seed 0, which ran to 7.4 M, rose from 0.22 to
# 0.41 after 4 M. The budget is a setting a resume may change (runconfig.CHANGEABLE): the log rows before it are
# unchanged, and the ablations finished before session 15 keep the rows they ran to under 8 M.
ABLATION_FRAMES = 4_000_000


class Ablation(NamedTuple):
    what: str  # what is switched back
    barc: dict  # --curriculum-config
    ppo: dict  # --ppo
    task: str = RELEASED
    seeds: str | None = None  # default: the task's protocol seeds
    frames: int | None = ABLATION_FRAMES  # the frame budget per seed; None: the task's protocol budget


def _without(*keys: str) -> dict:
    return {k: v for k, v in PPO.items() if k not in keys}


ABLATIONS: dict[str, Ablation] = {
    "ablate_ppo": Ablation(
        "PPO (group 5): 16 envs, no Adam reset, bootstrapped timeouts, orthogonal init", BARC, {"log_extremes": True}
    ),
    "ablate_loop": Ablation(
        "loop (group 4): the Evaluate(rho) pass test with at most 10 rounds", {"sampler": "contour_edges"}, PPO
    ),
    "ablate_sampler": Ablation(
        "sampling (group 3): rejection sampling of the BRS", {"pass_criterion": "selected", "max_rounds": 0}, PPO
    ),
    # the PPO group item by item: one released PPO item switched back at a time (ablate_ppo switched all four)
    "ablate_ppo_init": Ablation("PPO item: orthogonal init (sqrt(2) hidden, 0.01 mean layer)", BARC, _without("init")),
    # the init item split by network (PPOConfig.critic_init): at initialization both inits give the same
    # action field and critic scale; their hidden layers differ (studies/released/init_probe.py)
    "ablate_ppo_init_policy": Ablation(
        "PPO init, the policy's only: orthogonal policy, normc critic",
        BARC,
        {**PPO, "init": "orthogonal", "critic_init": "normc"},
    ),
    "ablate_ppo_init_critic": Ablation(
        "PPO init, the critic's only: normc policy, orthogonal critic", BARC, {**PPO, "critic_init": "orthogonal"}
    ),
    "ablate_ppo_adam": Ablation("PPO item: no Adam reset", BARC, _without("reset_adam")),
    "ablate_ppo_timeouts": Ablation("PPO item: bootstrapped timeouts", BARC, _without("timeout_terminal")),
    "ablate_ppo_envs": Ablation("PPO item: 16 envs of Car-v0's batch", BARC, _without("num_envs", "frames_per_iter")),
    # groups 1 and 2 are task variants (tasks/car_released_paper_env.toml, car_released_paper_brs.toml); the
    # goal item of group 1 is barc_released_goals
    "ablate_env": Ablation(
        "env (group 1 without the goal): Car-v0's bounds, 0.1 s step and arena failure",
        BARC,
        PPO,
        "barc_bench/CarReleasedPaperEnv-v0",
    ),
    "ablate_brs": Ablation(
        "BRS model (group 2): derived speed and heading-rate bounds, kappa grid +-1, tube mode, ellipsoid target",
        BARC,
        PPO,
        "barc_bench/CarReleasedPaperBRS-v0",
    ),
    # not an ablation: the full profile on five more seeds (session 17), at 30 outer iterations (the claim reads
    # outer iterations 1-30) and barc_released's budget of 8 M frames (session 18; it ran to 4 M until then, when
    # seeds 5, 7 and 9 had spent them before outer iteration 30). barc_released's 4 of 5 has a 95 % interval of
    # [0.28, 0.99]; seeds beyond the task's protocol seeds give no leaderboard rows, only a count. Finished in
    # session 19: 1 of 5 (seed 6 at 28), so 5 of 10 with seeds 0-4.
    "barc_released_seeds_5_9": Ablation(
        "nothing: the full profile on seeds 5-9, beyond the task's protocol seeds", BARC, PPO, seeds="5-9", frames=None
    ),
}
ABLATION_ITERS = 30


def seeds(task: str) -> str:
    """The task's protocol seeds as a seed string (``"0-4"``)."""
    got = load_spec(task)["protocol"]["seeds"]
    if got != list(range(got[0], got[-1] + 1)):
        raise ValueError(f"{task}: protocol seeds {got} are not a range")
    return f"{got[0]}-{got[-1]}"


def command(name: str, root: Path) -> list[str]:
    if name in ABLATIONS:
        ab = ABLATIONS[name]
        return train_command(
            ab.task,
            "barc",
            ab.seeds or seeds(ab.task),
            root / name,
            threads=1,
            ppo=ab.ppo,
            curriculum_config=ab.barc,
            max_iters=ABLATION_ITERS,
            # explicit even at the protocol budget: a resume keeps a stored budget that its command line leaves out
            max_frames=ab.frames if ab.frames is not None else load_spec(ab.task)["protocol"]["max_frames"],
        )
    task = EXPERIMENTS[name]
    return train_command(task, "barc", seeds(task), root / name, threads=1, ppo=PPO, curriculum_config=BARC)


def run(names: list[str], root: Path) -> int:
    """Train the experiments one after the other (each resumes where a killed run stopped); a failure stops."""
    return run_queue({name: command(name, root) for name in names}, root)


REPO = Path(__file__).resolve().parents[2]


def publish(names: list[str], root: Path, repo: Path = REPO) -> int:
    """Publish finished profile experiments the benchmark's one way (:func:`barc_bench.benchmark.publish.publish`)
    into ``leaderboard/runs/released/<Task>/barc`` (where ``barc_released`` went): config, log and the first,
    solving and final policies of every seed, one record per final policy, then verify and rebuild the page.
    Refuses ablations (they are not leaderboard methods) and an experiment with a seed still training. Returns
    the number of records that do not verify."""
    import tempfile

    from barc_bench.benchmark.publish import is_finished
    from barc_bench.benchmark.publish import publish as publish_jobs
    from barc_bench.experiment.job import Job

    jobs = []
    for name in names:
        if name not in EXPERIMENTS:
            raise SystemExit(f"{name} is an ablation; only {list(EXPERIMENTS)} are published")
        job = Job(EXPERIMENTS[name], "barc", ppo=PPO, curriculum_config=BARC)
        open_seeds = [s for s in job.seed_list() if not is_finished(root / name / f"seed{s}")]
        if open_seeds:
            raise SystemExit(f"{name}: seeds {open_seeds} have not finished (under {root / name}); nothing published")
        jobs.append((name, job))
    with tempfile.TemporaryDirectory() as tmp:  # the sweep layout <Task>/barc over the lane's <name> folders
        for name, job in jobs:
            (Path(tmp) / job.folder()).parent.mkdir(parents=True, exist_ok=True)
            (Path(tmp) / job.folder()).symlink_to((root / name).resolve())
        return publish_jobs([job for _, job in jobs], Path(tmp), repo / "leaderboard", "runs/released", repo)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("action", choices=["list", "run", "publish"])
    ap.add_argument("--only", nargs="*", help="experiment names (default: all, in order)")
    ap.add_argument("--root", type=Path, default=Path("/work/runs/released"))
    args = ap.parse_args()
    known = [*EXPERIMENTS, *ABLATIONS]
    names = args.only or list(EXPERIMENTS)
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
