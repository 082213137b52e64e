"""Why BaRC does not solve the car: the controlled experiments of issue 11, as populations of seeds.

Every experiment is one ``barc-bench train --seeds`` population (the protocol seeds, one thread) with one
change against the default; all share the budget below. Run folders go to ``--root`` (default
``runs/car_study`` in the repository root, which git ignores: checkpoints and per-iteration policies are
large); a killed or stopped run resumes where it stopped. ``summarize`` copies each seed's ``config.json``
and ``log.jsonl`` into ``studies/car/logs/`` (small files, committed) and writes the table and figure from
them.

Usage::

    python studies/car/experiments.py list
    python studies/car/experiments.py run [--only NAME ...] [--lane 0 --lanes 2]   # lanes split the list
    python studies/car/experiments.py summarize [--root DIR]
    python studies/car/experiments.py publish [--root DIR]   # leaderboard rows of the default methods
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

from barc_bench.experiment.rundir import read_log
from barc_bench.experiment.sweep import run_queue, train_command

HERE = Path(__file__).resolve().parent
SEEDS = "0-4"
# per seed: frames capped alike; outer iterations: the paper's 30 for BaRC, 40 for the one-round-per-iteration
# baselines (the paper's random curriculum is flat after 40)
MAX_FRAMES = 1_200_000
MAX_ITERS = {"barc": 30, "random": 40, "none": 40}

# name -> (task, curriculum, PPO overrides, curriculum overrides, hypothesis, what changes)
EXPERIMENTS: dict[str, tuple[str, str, dict, dict, str, str]] = {
    "barc_default": ("barc_bench/Car-v0", "barc", {}, {}, "-", "the default (paper's bounded car, Algorithm 1)"),
    "random_default": ("barc_bench/Car-v0", "random", {}, {}, "-", "random curriculum, default"),
    "barc_certified": (
        "barc_bench/Car-v0",
        "barc",
        {},
        {"certify": True},
        "H2",
        "BRS samples certified by the full 5D model",
    ),
    "barc_wide_control": (
        "barc_bench/CarWideControl-v0",
        "barc",
        {},
        {},
        "H1",
        "released control authority (actions ~unclipped, kappa up to 4)",
    ),
    "random_wide_control": (
        "barc_bench/CarWideControl-v0",
        "random",
        {},
        {},
        "H1",
        "random curriculum with the released control authority",
    ),
    "barc_released_pass": (
        "barc_bench/Car-v0",
        "barc",
        {},
        {"pass_criterion": "selected", "max_rounds": 0},
        "H4",
        "released pass test: selected / rho from training, no round cap",
    ),
    "barc_contour_edges": (
        "barc_bench/Car-v0",
        "barc",
        {},
        {"sampler": "contour_edges"},
        "H3",
        "released contour_edges sampler",
    ),
    "barc_normalized": (
        "barc_bench/Car-v0",
        "barc",
        {"normalized_actions": True},
        {},
        "H5",
        "Gaussian in action-box units",
    ),
    "barc_reset_adam": (
        "barc_bench/Car-v0",
        "barc",
        {"reset_adam": True},
        {},
        "H5",
        "Adam reset every TrainPolicy (released)",
    ),
    "ppo_default": ("barc_bench/Car-v0", "none", {}, {}, "-", "PPO alone from the test starts"),
    # the quadrotor, same spirit, smaller (3 seeds): hypotheses 3 and 4
    "quad_barc_default": ("barc_bench/PlanarQuad-v0", "barc", {}, {}, "-", "quad: the default"),
    "quad_barc_contour_edges": (
        "barc_bench/PlanarQuad-v0",
        "barc",
        {},
        {"sampler": "contour_edges"},
        "H3",
        "quad: released contour_edges sampler",
    ),
    "quad_barc_released_pass": (
        "barc_bench/PlanarQuad-v0",
        "barc",
        {},
        {"pass_criterion": "selected", "max_rounds": 0},
        "H4",
        "quad: released pass test, no round cap",
    ),
}


def seeds_of(name: str) -> str:
    return "0-2" if name.startswith("quad_") else SEEDS


def command(name: str, root: Path) -> list[str]:
    task, curriculum, ppo, cur, _, _ = EXPERIMENTS[name]
    return train_command(
        task,
        curriculum,
        seeds_of(name),
        root / name,
        ppo=ppo,
        curriculum_config=cur,
        max_iters=MAX_ITERS[curriculum],
        max_frames=MAX_FRAMES,
    )


def run(names: list[str], root: Path) -> int:
    """Every experiment of ``names`` in turn; one that fails does not stop the lane."""
    run_queue({name: command(name, root) for name in names}, root, stop_on_failure=False)
    return 0


def read_logs(folder: Path) -> dict[int, list[dict]]:
    return {int(d.name[4:]): rows for d in sorted(folder.glob("seed*")) if (rows := read_log(d, missing_ok=True))}


def summarize(root: Path) -> None:
    logs_dir = HERE / "logs"
    rows = []
    for name, (_, _, _, _, hyp, what) in EXPERIMENTS.items():
        src = root / name
        if src.is_dir():
            for seed_dir in src.glob("seed*"):
                dst = logs_dir / name / seed_dir.name
                dst.mkdir(parents=True, exist_ok=True)
                for f in ("config.json", "log.jsonl"):
                    if (seed_dir / f).is_file():
                        shutil.copy2(seed_dir / f, dst / f)
        logs = read_logs(logs_dir / name)
        if not logs:
            continue
        final = [rs[-1]["test_success"] for rs in logs.values()]
        best = [max(r["test_success"] for r in rs) for rs in logs.values()]
        iters = [len(rs) for rs in logs.values()]
        frames = [rs[-1]["frames"] for rs in logs.values()]
        cert = [r.get("certified_fraction") for rs in logs.values() for row in rs for r in row["round_log"]]
        cert = [c for c in cert if c is not None]
        passed = [r.get("passed") for rs in logs.values() for row in rs for r in row["round_log"] if "passed" in r]
        rows.append(
            {
                "name": name,
                "hypothesis": hyp,
                "what": what,
                "seeds": sorted(logs),
                "final": final,
                "best": best,
                "iterations": iters,
                "frames": frames,
                "solved": sum(f >= 0.95 for f in best),
                "certified_fraction": sum(cert) / len(cert) if cert else None,
                "round_pass_rate": sum(passed) / len(passed) if passed else None,
            }
        )
    (HERE / "summary.json").write_text(json.dumps(rows, indent=1) + "\n")
    lines = [
        "| experiment | hypothesis | change | seeds | final test success per seed | best | solved (>= 0.95) "
        "| iterations | frames (M) | rounds passed | BRS samples certified |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        fmt = lambda xs: " ".join(f"{x:.2f}" for x in xs)  # noqa: E731
        lines.append(
            f"| {r['name']} | {r['hypothesis']} | {r['what']} | {len(r['seeds'])} | {fmt(r['final'])} | "
            f"{fmt(r['best'])} | {r['solved']}/{len(r['seeds'])} | {' '.join(map(str, r['iterations']))} | "
            f"{sum(r['frames']) / len(r['frames']) / 1e6:.2f} | "
            f"{'-' if r['round_pass_rate'] is None else format(r['round_pass_rate'], '.2f')} | "
            f"{'-' if r['certified_fraction'] is None else format(r['certified_fraction'], '.2f')} |"
        )
    (HERE / "summary.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    figure(logs_dir, HERE / "curves.png")


PUBLISH = ("barc_default", "random_default", "ppo_default", "barc_wide_control", "random_wide_control")


def publish(root: Path) -> None:
    """Copy the default methods' run folders (config, log, first, solving and final policies) into
    ``leaderboard/runs/car_study`` and append their records to ``leaderboard/results``
    (run from the repository root)."""
    from barc_bench.benchmark.scoring import evaluate_run
    from barc_bench.experiment.rundir import publish_run

    repo = HERE.parent.parent
    for name in PUBLISH:
        for seed_dir in sorted((root / name).glob("seed*")):
            if not (seed_dir / "log.jsonl").is_file():
                continue
            dst = repo / "leaderboard" / "runs" / "car_study" / name / seed_dir.name
            publish_run(seed_dir, dst)
            rec = evaluate_run(dst.relative_to(repo), results_dir=repo / "leaderboard" / "results")
            print(f"{name} {seed_dir.name}: {rec['method']} on {rec['task']}, success {rec['success_rate']:.2f}")


def figure(logs_dir: Path, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [n for n in EXPERIMENTS if read_logs(logs_dir / n)]
    cols = 4
    nrows = -(-len(names) // cols)
    fig, axes = plt.subplots(nrows, cols, figsize=(4 * cols, 3 * nrows), squeeze=False, sharey=True)
    for ax, name in zip(axes.flat, names, strict=False):
        for seed, rows in read_logs(logs_dir / name).items():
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
        publish(args.root)
        return 0
    summarize(args.root)
    return 0


if __name__ == "__main__":
    sys.exit(main())
