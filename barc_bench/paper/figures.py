"""An experiment's figures from its published logs: learning curves (mean and 95 % bootstrap band over seeds,
``figures/reproduce_<name>.png``) and the BRS evolution of its first task (``figures/<Task>_brs.png``).

Figure kinds (``figure.kind`` of an experiment in the paper file):

- ``success``: test-start success, one panel per task and x axis (``figure.x``: outer iterations and/or
  wall-clock minutes), one line per method;
- ``start_return``: the return and the goal reached from the task's start against outer iterations, one
  line per population, all tasks in the same two panels.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from barc_bench.paper.evidence import Board, Population
from barc_bench.paper.spec import Experiment, Paper
from barc_bench.spec import load_spec


def _band(ax, pop: Population, xkey: str, ykey: str, label: str, colour: str | None) -> None:
    from barc_bench.viz.curves import method_curves

    scale = 1 / 60 if xkey == "wall_time" else 1.0
    grid, m, lo, hi = method_curves([run.rows for run in pop.runs], xkey, ykey)
    (line,) = ax.plot(grid * scale, m, color=colour, label=label, marker="o" if np.ptp(grid) == 0 else None)
    ax.fill_between(grid * scale, lo, hi, color=line.get_color(), alpha=0.2, lw=0)


def _legend(exp: Experiment, pop: Population) -> str:
    from barc_bench.viz.curves import label

    style = exp.figure.styles.get(pop.task)
    suffix = "" if pop.done == len(pop.runs) else f", {len(pop.runs) - pop.done} in progress"
    base = label(pop.method) + (f" ({style.label})" if style and style.label else "")
    return f"{base} (n={len(pop.runs)}{suffix})"


def _colour(exp: Experiment, pop: Population) -> str | None:
    from barc_bench.viz.curves import colour

    style = exp.figure.styles.get(pop.task)
    return style.colour if style and style.colour else colour(pop.method)


def _start_return(exp: Experiment, pops: list[Population]):
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
    for pop in pops:
        _band(axes[0], pop, "iteration", "test_return", _legend(exp, pop), _colour(exp, pop))
        _band(axes[1], pop, "iteration", "test_success", _legend(exp, pop), _colour(exp, pop))
    axes[0].set_ylabel("return from the start (deterministic policy)")
    axes[1].set_ylabel("goal reached (0/1)")
    for ax in axes:
        ax.set_xlabel("outer iteration")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(exp.figure.title or f"{exp.what}: mean and 95% bootstrap band over seeds", fontsize=10)
    return fig


def _success(exp: Experiment, pops: list[Population]):
    import matplotlib.pyplot as plt

    panels = [(task, xkey) for task in exp.tasks() for xkey in exp.figure.x]
    fig, axes = plt.subplots(1, len(panels), figsize=(5.5 * len(panels), 3.8), squeeze=False)
    for ax, (task, xkey) in zip(axes[0], panels, strict=True):
        mine = [pop for pop in pops if pop.task == task]
        for pop in mine:
            _band(ax, pop, xkey, "test_success", _legend(exp, pop), _colour(exp, pop))
        ax.axhline(load_spec(task)["protocol"]["solved_threshold"], color="grey", ls=":", lw=1)
        ax.set_ylim(-0.03, 1.03)
        ax.set_xlabel("outer iteration" if xkey == "iteration" else "wall-clock minutes (one CPU thread)")
        ax.set_ylabel("test-start success rate")
        ax.set_title(task, fontsize=10)
        ax.grid(alpha=0.3)
        if mine:
            ax.legend(fontsize=7)
        else:
            ax.text(0.5, 0.5, "not run yet", ha="center", va="center", transform=ax.transAxes, color="grey")
    fig.suptitle(exp.figure.title or f"{exp.what}: mean and 95% bootstrap band over seeds", fontsize=10)
    return fig


FIGURES = {"success": _success, "start_return": _start_return}


def figures(exp: Experiment, board_dir: Path, paper: Paper) -> list[Path]:
    """The learning-curve figure of ``exp`` from the runs of its jobs published under ``board_dir`` (none
    while nothing is published)."""
    import matplotlib.pyplot as plt

    board = Board(Path(board_dir), Path(board_dir), paper)
    pops = [board.population(job.task_name, job.curriculum, seeds=job.seed_list()) for job in exp.jobs]
    pops = [pop for pop in pops if pop.runs]
    if not pops:
        return []
    out_dir = Path(board_dir) / "figures"
    out_dir.mkdir(parents=True, exist_ok=True)
    fig = FIGURES[exp.figure.kind](exp, pops)
    fig.tight_layout()
    path = out_dir / f"reproduce_{exp.name.replace('-', '_')}.png"
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return [path]


def brs_figures(exp: Experiment, board_dir: Path) -> list[Path]:
    """The BRS evolution figure of the experiment's first task, at its ``brs_horizons``."""
    from barc_bench.viz.curves import plot_task_brs

    return [plot_task_brs(exp.jobs[0].task, Path(board_dir) / "figures", exp.brs_horizons)]


# -- the claims' figures: times to solve and performance profiles -------------------------------------------
def time_to_solve(rows: list[dict], threshold: float, horizon: int) -> tuple[int, bool]:
    """The outer iterations (1-based) until test success first reaches ``threshold``, and whether it did
    within ``horizon``; else censored at its last iteration within the horizon (the frame budget may end a
    run sooner)."""
    first = next((r["iteration"] + 1 for r in rows[:horizon] if r["test_success"] >= threshold), None)
    return (first, True) if first is not None else (min(len(rows), horizon), False)


def survival_populations(board: Board) -> dict[str, tuple[int, list[Population]]]:
    """By task: the horizon and the populations of the ``reaches_within`` claims on it, with logged seeds, and
    the other methods the paper's experiments train on that task."""
    from barc_bench.paper.rules import ReachesWithin

    out: dict[str, tuple[int, list[Population]]] = {}
    for claim in board.paper.claims:
        if isinstance(claim.rule, ReachesWithin):
            pop = board.population(claim.task, claim.methods[0], claim.runs)
            if pop.runs:
                horizon, pops = out.setdefault(claim.task, (claim.rule.iterations, []))
                pops.append(pop)
    for task, method in board.paper.grid():  # the baselines the paper's experiments train beside them
        if task in out and method not in {pop.method for pop in out[task][1]}:
            pop = board.population(task, method, board.paper.runs)
            if pop.runs:
                out[task][1].append(pop)
    return out


def claim_figures(board_dir: Path, root: Path, paper: Paper) -> list[Path]:
    """Per task of a ``reaches_within`` claim, ``figures/claims_<Task>.png``: Kaplan-Meier curves of the
    outer iterations to solve (censored at the claim's horizon or the frame budget, with the log-rank p
    between the arms) and the performance profile of the best success by the horizon (the fraction of seeds
    above each threshold)."""
    import matplotlib.pyplot as plt

    from barc_bench.benchmark import inference
    from barc_bench.viz.curves import colour, label

    board = Board(Path(board_dir), Path(root), paper)
    out_dir = Path(board_dir) / "figures"
    paths = []
    for task, (horizon, pops) in survival_populations(board).items():
        threshold = load_spec(task)["protocol"]["solved_threshold"]
        fig, (km, prof) = plt.subplots(1, 2, figsize=(11, 3.8))
        taus = np.linspace(0.0, 1.0, 101)
        times, events = [], []
        for pop in pops:
            t, e = zip(*(time_to_solve(run.rows, threshold, horizon) for run in pop.runs), strict=True)
            times.append(t)
            events.append(e)
            steps, surv = inference.kaplan_meier(t, e)
            name = f"{label(pop.method)} ({sum(e)}/{len(e)} by {horizon})"
            km.step(
                np.append(steps, horizon),
                np.append(1 - surv, 1 - surv[-1]),
                where="post",
                label=name,
                color=colour(pop.method),
            )
            best = [max(r["test_success"] for r in run.rows[:horizon]) for run in pop.runs]
            prof.step(
                taus,
                inference.performance_profile(best, taus),
                where="post",
                color=colour(pop.method),
                label=f"{label(pop.method)} (n={len(best)})",
            )
        test = f"; log-rank p = {inference.log_rank(times, events):.2f}" if len(pops) > 1 else ""
        km.set_title(f"{task}: seeds solved (Kaplan-Meier){test}", fontsize=10)
        km.set_xlabel("outer iteration")
        km.set_ylabel(f"fraction of seeds at >= {threshold:g}")
        km.set_xlim(0, horizon)
        prof.set_title(f"{task}: performance profile of the best success by iteration {horizon}", fontsize=10)
        prof.set_xlabel("test-start success threshold tau")
        prof.set_ylabel("fraction of seeds above tau")
        for ax in (km, prof):
            ax.set_ylim(-0.03, 1.03)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7)
        fig.tight_layout()
        out_dir.mkdir(parents=True, exist_ok=True)
        path = out_dir / f"claims_{task}.png"
        fig.savefig(path, dpi=80)
        plt.close(fig)
        paths.append(path)
    return paths
