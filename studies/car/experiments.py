"""Why BaRC does not solve the car: the controlled experiments, as populations of seeds.

Every experiment is one ``barc-bench train --seeds`` population (the protocol seeds, one thread) with one
change against the default; all share the budget below. Run folders go to ``--root`` (default
``runs/car_study`` in the repository root, which git ignores: checkpoints and per-iteration policies are
large); a killed or stopped run resumes where it stopped. ``summarize`` reads the logs of the runs under
``--root`` and writes the table (``summary.md``, ``summary.json``) and the figure (``curves.png``), which
are committed.

Usage::

    python studies/car/experiments.py list
    python studies/car/experiments.py run [--only NAME ...] [--lane 0 --lanes 2]   # lanes split the list
    python studies/car/experiments.py summarize [--root DIR]
    python studies/car/experiments.py publish [--root DIR]   # leaderboard rows of the default methods
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from barc_bench.experiment.job import Job
from barc_bench.experiment.rundir import read_log
from barc_bench.experiment.sweep import run_queue

HERE = Path(__file__).resolve().parent
CAR, WIDE, QUAD = "barc_bench/Car-v0", "barc_bench/CarWideControl-v0", "barc_bench/PlanarQuad-v0"
# per seed: frames capped alike; outer iterations: the paper's 30 for BaRC, 40 for the one-round-per-iteration
# baselines (the paper's random curriculum is flat after 40)
MAX_FRAMES = 1_200_000
MAX_ITERS = {"barc": 30, "random": 40, "none": 40}
RELEASED_PASS = {"pass_criterion": "selected", "max_rounds": 0}


def study(
    name: str,
    task: str,
    curriculum: str,
    *,
    what: str,
    hypothesis: str = "-",
    ppo: dict | None = None,
    curriculum_config: dict | None = None,
    protocol: bool = False,
) -> Job:
    """One experiment of the study: a population on the study's budget (the car's 5 protocol seeds; the quad,
    smaller, 3), its run folders ``ROOT/<name>/seed<k>``. ``protocol``: the task's protocol budget instead (the
    paper grid's: the car's 100 outer iterations and 8 M frames), where the grid's late collapses happened."""
    return Job(
        task,
        curriculum,
        seeds=(0, 1, 2) if task == QUAD else None,
        ppo=ppo or {},
        curriculum_config=curriculum_config or {},
        max_iters=None if protocol else MAX_ITERS[curriculum],
        max_frames=None if protocol else MAX_FRAMES,
        name=name,
        what=what,
        hypothesis=hypothesis,
    )


EXPERIMENTS: dict[str, Job] = {
    job.name: job
    for job in (
        study("barc_default", CAR, "barc", what="the default (paper's bounded car, Algorithm 1)"),
        study("random_default", CAR, "random", what="random curriculum, default"),
        study(
            "barc_certified",
            CAR,
            "barc",
            what="BRS samples certified by the full 5D model",
            hypothesis="H2",
            curriculum_config={"certify": True},
        ),
        study(
            "barc_wide_control",
            WIDE,
            "barc",
            what="released control authority (actions ~unclipped, kappa up to 4)",
            hypothesis="H1",
        ),
        study(
            "random_wide_control",
            WIDE,
            "random",
            what="random curriculum with the released control authority",
            hypothesis="H1",
        ),
        study(
            "barc_released_pass",
            CAR,
            "barc",
            what="released pass test: selected / rho from training, no round cap",
            hypothesis="H4",
            curriculum_config=RELEASED_PASS,
        ),
        study(
            "barc_contour_edges",
            CAR,
            "barc",
            what="released contour_edges sampler",
            hypothesis="H3",
            curriculum_config={"sampler": "contour_edges"},
        ),
        study(
            "barc_normalized",
            CAR,
            "barc",
            what="Gaussian in action-box units",
            hypothesis="H5",
            ppo={"normalized_actions": True},
        ),
        study(
            "barc_reset_adam",
            CAR,
            "barc",
            what="Adam reset every TrainPolicy (released)",
            hypothesis="H5",
            ppo={"reset_adam": True},
        ),
        study("ppo_default", CAR, "none", what="PPO alone from the test starts"),
        # rows the first grid left untested: C_pass below 0.5, longer and growing BRS horizons, the released sampler
        # with the released control authority, and two guards against PPO's late collapses (not the defaults)
        *(
            study(
                f"barc_{short}_{v:.1f}".replace(".", ""),
                CAR,
                "barc",
                what=f"{label} {v}",
                hypothesis=hypothesis,
                curriculum_config={key: v},
            )
            for short, key, label, hypothesis, values in (
                ("cpass", "c_pass", "C_pass", "H6", (0.3, 0.4)),
                ("horizon", "horizon", "BRS horizon T (s)", "H7", (0.2, 0.5)),
            )
            for v in values
        ),
        study(
            "barc_horizon_schedule",
            CAR,
            "barc",
            what="T grows linearly from 0.1 s to 0.5 s over 20 outer iterations (a fork of the released code)",
            hypothesis="H7",
            curriculum_config={"horizon_schedule": [0.1, 0.5, 20]},
        ),
        study(
            "barc_wide_contour_edges",
            WIDE,
            "barc",
            what="released control authority and the released contour_edges sampler together",
            hypothesis="H1+H3",
            curriculum_config={"sampler": "contour_edges"},
        ),
        # the two released items whose ablation undid the released profile's result (studies/released:
        # ablate_ppo_init and ablate_sampler, 2 of 5 each against 4 of 5), on the paper's car
        study(
            "barc_normc",
            CAR,
            "barc",
            what="the released normc initialization (ppo1's) instead of orthogonal",
            hypothesis="H5",
            ppo={"init": "normc"},
        ),
        study(
            "barc_normc_contour_edges",
            CAR,
            "barc",
            what="the released normc initialization and the released contour_edges sampler together",
            hypothesis="H3+H5",
            ppo={"init": "normc"},
            curriculum_config={"sampler": "contour_edges"},
        ),
        study(
            "barc_target_kl",
            CAR,
            "barc",
            what="PPO's epochs stop at approximate KL 0.02 (SB3's rule): against late collapses",
            hypothesis="H8",
            ppo={"target_kl": 0.02},
        ),
        study(
            "barc_lr_1e-4",
            CAR,
            "barc",
            what="PPO step size 1e-4 instead of 3e-4: against late collapses",
            hypothesis="H8",
            ppo={"lr": 1e-4},
        ),
        # the two guards at the protocol budget, against the grid's barc on Car-v0 (leaderboard/runs/reproduce/
        # Car/barc: seed 3 peaked at 0.87 at outer iteration 46 and fell to 0.00 by 77, at 4.4 M frames)
        *(
            study(
                f"{name}_protocol",
                CAR,
                "barc",
                what=f"{what}, at the protocol budget (the grid's)",
                hypothesis="H8",
                ppo=ppo,
                protocol=True,
            )
            for name, what, ppo in (
                ("barc_target_kl", "PPO's epochs stop at approximate KL 0.02", {"target_kl": 0.02}),
                ("barc_lr_1e-4", "PPO step size 1e-4", {"lr": 1e-4}),
            )
        ),
        # the quadrotor, same spirit, smaller (3 seeds): hypotheses 3 and 4
        study("quad_barc_default", QUAD, "barc", what="quad: the default"),
        study(
            "quad_barc_contour_edges",
            QUAD,
            "barc",
            what="quad: released contour_edges sampler",
            hypothesis="H3",
            curriculum_config={"sampler": "contour_edges"},
        ),
        study(
            "quad_barc_released_pass",
            QUAD,
            "barc",
            what="quad: released pass test, no round cap",
            hypothesis="H4",
            curriculum_config=RELEASED_PASS,
        ),
    )
}


def command(name: str, root: Path) -> list[str]:
    return EXPERIMENTS[name].command(root)


def run(names: list[str], root: Path) -> int:
    """Every experiment of ``names`` in turn; one that fails does not stop the lane."""
    run_queue({name: command(name, root) for name in names}, root, stop_on_failure=False)
    return 0


def read_logs(folder: Path) -> dict[int, list[dict]]:
    return {int(d.name[4:]): rows for d in sorted(folder.glob("seed*")) if (rows := read_log(d, missing_ok=True))}


def percentile(xs: list[float], q: float) -> float:
    import numpy as np

    return float(np.percentile(xs, q)) if xs else float("nan")


def largest_fall(successes: list[float]) -> float:
    """How far test success fell below the best it had reached before (0 when it never fell): the paper grid's
    collapses (seed 3: 0.87 to 0.00) against the guards' swings."""
    best, fall = float("-inf"), 0.0
    for s in successes:
        best = max(best, s)
        fall = max(fall, best - s)
    return fall


# the runs the PPO guards at the protocol budget are read against: the paper grid's BaRC on Car-v0 (published by
# `barc-bench reproduce car`), where seed 3 fell from 0.87 to 0.00; a row of the table, never trained here
REFERENCE = {
    "grid_barc (reference)": (
        HERE.parent.parent / "leaderboard" / "runs" / "reproduce" / "Car" / "barc",
        "the paper grid's BaRC on Car-v0 at the protocol budget (leaderboard/runs/reproduce)",
    )
}


def summarize(root: Path) -> None:
    rows = []
    sources = [(name, root / name, job.hypothesis, job.what) for name, job in EXPERIMENTS.items()]
    sources += [(name, folder, "-", what) for name, (folder, what) in REFERENCE.items()]
    for name, folder, hypothesis, what in sources:
        logs = read_logs(folder)
        if not logs:
            continue
        final = [rs[-1]["test_success"] for rs in logs.values()]
        best = [max(r["test_success"] for r in rs) for rs in logs.values()]
        iters = [len(rs) for rs in logs.values()]
        frames = [rs[-1]["frames"] for rs in logs.values()]
        cert = [r.get("certified_fraction") for rs in logs.values() for row in rs for r in row["round_log"]]
        cert = [c for c in cert if c is not None]
        passed = [r.get("passed") for rs in logs.values() for row in rs for r in row["round_log"] if "passed" in r]
        ppo = [r["ppo"] for rs in logs.values() for row in rs for r in row["round_log"] if "ppo" in r]
        rows.append(
            {
                "name": name,
                "hypothesis": hypothesis,
                "what": what,
                "seeds": sorted(logs),
                "final": final,
                "best": best,
                "fall": [largest_fall([r["test_success"] for r in rs]) for rs in logs.values()],
                "iterations": iters,
                "frames": frames,
                "solved": sum(f >= 0.95 for f in best),
                "certified_fraction": sum(cert) / len(cert) if cert else None,
                "round_pass_rate": sum(passed) / len(passed) if passed else None,
                # PPO's step sizes over every round of every seed (the released profile's instability: KL up to 0.38)
                "kl_p95": percentile([p["kl_approx"] for p in ppo], 95),
                "clip_p95": percentile([p["clip_fraction"] for p in ppo], 95),
            }
        )
    (HERE / "summary.json").write_text(json.dumps(rows, indent=1) + "\n")
    lines = [
        "| experiment | hypothesis | change | seeds | final test success per seed | best | largest fall below the best "
        "| solved (>= 0.95) "
        "| iterations | frames (M) | rounds passed | BRS samples certified | PPO KL, 95th pct. of rounds "
        "| PPO clip fraction, 95th pct. |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        fmt = lambda xs: " ".join(f"{x:.2f}" for x in xs)  # noqa: E731
        lines.append(
            f"| {r['name']} | {r['hypothesis']} | {r['what']} | {len(r['seeds'])} | {fmt(r['final'])} | "
            f"{fmt(r['best'])} | {fmt(r['fall'])} | {r['solved']}/{len(r['seeds'])} | "
            f"{' '.join(map(str, r['iterations']))} | "
            f"{sum(r['frames']) / len(r['frames']) / 1e6:.2f} | "
            f"{'-' if r['round_pass_rate'] is None else format(r['round_pass_rate'], '.2f')} | "
            f"{'-' if r['certified_fraction'] is None else format(r['certified_fraction'], '.2f')} | "
            f"{r['kl_p95']:.3f} | {r['clip_p95']:.2f} |"
        )
    (HERE / "summary.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    figure(root, HERE / "curves.png")


PUBLISH = ("barc_default", "random_default", "ppo_default", "barc_wide_control", "random_wide_control")


def publish(root: Path) -> int:
    """Publish the default methods' runs the benchmark's one way (:func:`barc_bench.benchmark.publish.publish`):
    config and log of every run, the first, solving and final policies of a finished one, into
    ``leaderboard/runs/car_study``; one record per final policy in ``leaderboard/results``, then verify and
    rebuild the page (run from the repository root). Returns the number of records that do not verify."""
    from barc_bench.benchmark.publish import publish as publish_jobs

    repo = HERE.parent.parent
    jobs = [EXPERIMENTS[name] for name in PUBLISH]
    return publish_jobs(jobs, root, repo / "leaderboard", "runs/car_study", repo)


def figure(root: Path, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [n for n in EXPERIMENTS if read_logs(root / n)]
    cols = 4
    nrows = -(-len(names) // cols)
    fig, axes = plt.subplots(nrows, cols, figsize=(4 * cols, 3 * nrows), squeeze=False, sharey=True)
    for ax, name in zip(axes.flat, names, strict=False):
        for seed, rows in read_logs(root / name).items():
            ax.plot([r["iteration"] for r in rows], [r["test_success"] for r in rows], label=f"seed {seed}")
        ax.axhline(0.95, color="k", lw=0.5, ls="--")
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("outer iteration")
        ax.set_ylim(0, 1)
    for ax in axes.flat[len(names) :]:
        ax.axis("off")
    axes[0, 0].set_ylabel("test-start success")
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out, dpi=80)
    plt.close(fig)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("action", choices=["list", "run", "summarize", "publish"])
    ap.add_argument("--only", nargs="*", help="experiment names (default: all)")
    ap.add_argument("--lane", type=int, default=0)
    ap.add_argument("--lanes", type=int, default=1)
    ap.add_argument("--root", type=Path, default=HERE.parent.parent / "runs" / "car_study")
    args = ap.parse_args()
    names = args.only or list(EXPERIMENTS)
    unknown = [n for n in names if n not in EXPERIMENTS]
    if unknown:
        ap.error(f"unknown experiments {unknown}; choose from {list(EXPERIMENTS)}")
    if args.action == "list":
        for n in names:
            print(n, " ".join(command(n, args.root)))
        return 0
    if args.action == "run":
        return run(names[args.lane :: args.lanes], args.root)
    if args.action == "publish":
        return 1 if publish(args.root) else 0
    summarize(args.root)
    return 0


if __name__ == "__main__":
    sys.exit(main())
