"""``barc-bench reproduce car|car-mismatch|quad``: one paper experiment on the full protocol, end to end.

The experiments are those of the paper file (``barc_bench/paper/barc.toml``).

1. **Train** the experiment's jobs (every (task, method) population with the experiment's seeds and the
   tasks' protocol budgets) with the sweep launchers (:func:`barc_bench.experiment.sweep.launch`); every
   population resumes from its checkpoints, so running the command again continues where it stopped and
   skips finished runs.
2. **Publish** each run into the leaderboard folder (:func:`barc_bench.benchmark.publish.publish`):
   ``runs/reproduce/<Task>/<method>/seed<k>`` gets the config and log of every run (finished or not, for
   the figures) and the final policy of a finished one, which is evaluated on the protocol into
   ``results/<Task>.jsonl`` (once per policy file); every record is verified (``barc-bench verify
   --update``) and the leaderboard page rebuilt.
3. **Report**: the experiment's figures (``figures/reproduce_*.png``, :mod:`barc_bench.paper.figures`) and the
   claims table (``claims.md``, also written into the project's README between the ``claims`` markers when
   the board is the project's ``leaderboard/``; :mod:`barc_bench.paper.report`).

``--no-train`` does steps 2-3 only (after a session stopped mid-grid: the figures and table show what
exists, marked "in progress").
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from barc_bench.paper.spec import Experiment, load_paper


@dataclass
class ReproduceSettings:
    """What ``barc-bench reproduce`` does (its options): the experiment, where its runs and the board go, which
    steps run, and the settings the sweep trains every population with."""

    experiment: str
    out: str = "runs/reproduce"
    board: str = "leaderboard"
    root: str | None = None  # the records' run_dir fields start here (default: the board's parent)
    seeds: list[int] | None = None  # default: the experiment's
    methods: list[str] | None = None  # default: all of the experiment's
    train: bool = True
    verify: bool = True
    brs: bool = True
    workers: int = 1
    launcher: str = "local"
    address: str | None = None
    retries: int = 3
    threads: int | None = 1
    ppo: dict[str, Any] | None = None
    curriculum_config: dict[str, Any] | None = None
    max_iters: int | None = None
    max_frames: int | None = None
    stop_when_solved: bool | None = None


def chosen(exp: Experiment, methods: list[str] | None, seeds: list[int] | None) -> Experiment:
    """``exp`` with only the jobs of ``methods`` (default all), each on ``seeds`` (default the experiment's)."""
    have = sorted({job.curriculum for job in exp.jobs})
    unknown = sorted(set(methods or ()) - set(have))
    if unknown:
        raise ValueError(f"--methods: {exp.name} has no method {unknown[0]!r}; it has {have}")
    seeds = exp.seeds() if seeds is None else seeds
    jobs = tuple(replace(j, seeds=tuple(seeds)) for j in exp.jobs if not methods or j.curriculum in methods)
    return replace(exp, jobs=jobs)


def train(args: ReproduceSettings, exp: Experiment, out: Path) -> int:
    """Step 1: the experiment's populations through the sweep launchers; returns 1 if any failed."""
    from barc_bench.experiment.sweep import SweepSettings, launch

    sweep_args = SweepSettings(
        seeds=list(exp.seeds()),
        out=str(out),
        threads=args.threads,
        workers=args.workers,
        launcher=args.launcher,
        address=args.address,
        retries=args.retries,
        ppo=args.ppo,
        curriculum_config=args.curriculum_config,
        max_iters=args.max_iters,
        max_frames=args.max_frames,
        stop_when_solved=args.stop_when_solved,
    )
    return launch(sweep_args, [(job.task, job.curriculum) for job in exp.jobs])


def reproduce(args: ReproduceSettings, say: Callable[[str], object] = print) -> int:
    """The command: train (unless ``--no-train``), publish, verify, rebuild the page, figures and claims."""
    from barc_bench.benchmark.publish import publish
    from barc_bench.paper.figures import brs_figures, claim_figures, figures
    from barc_bench.paper.report import write_claims

    paper = load_paper()
    exp = chosen(paper.experiments[args.experiment], args.methods, args.seeds)
    out = Path(args.out).resolve()
    board = Path(args.board).resolve()
    root = Path(args.root).resolve() if args.root else board.parent
    rc = train(args, exp, out) if args.train else 0
    if publish(exp.jobs, out, board, paper.runs, root, verify=args.verify, say=say):
        say("reproduce: some records do not verify (see above); the page marks them unverified")
        rc = rc or 1
    for path in figures(exp, board, paper) + (brs_figures(exp, board) if args.brs else []):
        say(f"figure: {path}")
    readme = root / "README.md" if board == (root / "leaderboard").resolve() else None
    for path in claim_figures(board, root, paper):
        say(f"figure: {path}")
    say(f"claims: {write_claims(board, root, readme, paper)}")
    return rc
