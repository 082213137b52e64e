"""Learning-curve figures like the paper's: test-start success (return tasks: mean return) against outer
iterations, environment frames and wall-clock time, plus the training-episode return; mean and 95 %
bootstrap band over seeds, one line per method (``barc-bench plot``).

Runs of one method differ in length (a run stops once solved): a run that ended holds its last value up to
the longest run of its method. Runs are grouped by the task they trained on (a baseline variant such as
PlanarQuadDense logs its own reward, so it gets its own figure).
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from barc_bench.curricula import CURRICULA, NAMES  # noqa: E402
from barc_bench.experiment.rundir import read_config, read_log  # noqa: E402
from barc_bench.spec import TaskSpec, load_spec  # noqa: E402

GRID_POINTS = 200
BAND_REPS = 2000  # bootstrap replicates of a band
BAND_SEED = 20190520  # a fixed seed: the same band on every draw (the leaderboard's intervals use it too)


def colour(curriculum: str) -> str | None:
    """The curriculum's colour from the registry (None: matplotlib's next)."""
    return CURRICULA[curriculum].colour if curriculum in CURRICULA else None


def label(curriculum: str) -> str:
    return CURRICULA[curriculum].label if curriculum in CURRICULA else curriculum


def read_run(run_dir: str | Path) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """(config.json, log rows) of a run folder; :class:`EvaluationError` (a ValueError) if it is not one."""
    return read_config(Path(run_dir)), read_log(Path(run_dir), live=True)


def find_runs(paths: Iterable[str | Path]) -> list[Path]:
    """Run folders among ``paths``: a folder with config.json is a run, any other folder is searched
    (``barc-bench sweep`` layout ROOT/<Task>/<curriculum>/seed<k>/). Only runs with a log are kept."""
    found: set[Path] = set()
    for p in map(Path, paths):
        if (p / "config.json").is_file():
            found.add(p)
        elif p.is_dir():
            found.update(c.parent for c in p.rglob("config.json"))
        else:
            raise ValueError(f"{p}: no such run folder")
    return sorted(r for r in found if (r / "log.jsonl").is_file() and (r / "log.jsonl").stat().st_size)


def _metric(spec: TaskSpec) -> tuple[str, str]:
    return (
        ("test_return", "test-start return")
        if spec["protocol"]["metric"] == "return"
        else ("test_success", "test-start success rate")
    )


def _series(rows: list[dict[str, Any]], key: str) -> np.ndarray:
    return np.array([float(r[key]) for r in rows])


PANELS = (  # (x key, x label, y key or None for the task metric)
    ("iteration", "outer iteration", None),
    ("frames", "environment frames", None),
    ("wall_time", "wall-clock time (s)", None),
    ("iteration", "outer iteration", "train_episode_return"),
)


def _x(rows: list[dict[str, Any]], key: str) -> np.ndarray:
    x = _series(rows, key)
    return x + 1 if key == "iteration" else x  # iteration k is the policy after k + 1 outer iterations


def _decorate(ax, spec: TaskSpec, xlabel: str, ykey: str, ylabel: str) -> None:
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if ykey == "test_success":
        ax.axhline(spec["protocol"]["solved_threshold"], color="grey", ls=":", lw=1, label="solved threshold")
        ax.set_ylim(-0.03, 1.03)
    ax.grid(alpha=0.3)


def plot_run(run_dir: str | Path, out_png: str | Path) -> Path:
    """One run's curves (metric vs iteration / frames / wall clock, training return) as a PNG."""
    cfg, rows = read_run(run_dir)
    spec = load_spec(cfg["run"]["task"])
    ykey, ylabel = _metric(spec)
    fig, axes = plt.subplots(1, 4, figsize=(17, 3.8))
    for ax, (xkey, xlabel, panel_y) in zip(axes, PANELS, strict=True):
        key = panel_y or ykey
        ax.plot(_x(rows, xkey), _series(rows, key), "o-", ms=3, color=colour(cfg["run"]["curriculum"]))
        _decorate(ax, spec, xlabel, key, "training-episode return" if panel_y else ylabel)
    solved = next((r for r in rows if r["solved"]), None)
    status = f"solved after {solved['iteration'] + 1} iterations" if solved else "not solved"
    fig.suptitle(f"{spec.name}: {cfg['run']['curriculum']}, seed {cfg['run']['seed']} ({status})")
    fig.tight_layout()
    out = Path(out_png)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out


def _held(x: np.ndarray, y: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Step-wise value of the curve (x, y) on ``grid``: the last point with x <= grid, held after the end."""
    idx = np.searchsorted(x, grid, side="right") - 1
    return y[np.clip(idx, 0, len(y) - 1)]


def bootstrap_curve(
    values: np.ndarray, reps: int = BAND_REPS, confidence: float = 0.95, seed: int = BAND_SEED
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean and percentile-bootstrap CI over seeds of curves ``values`` (n_seeds, n_points), per point.

    Seeds are resampled as whole curves (one index draw per replicate, shared by all points)."""
    v = np.asarray(values, dtype=np.float64)
    n = v.shape[0]
    m = v.mean(axis=0)
    if n == 1:
        return m, m.copy(), m.copy()
    idx = np.random.default_rng(seed).integers(0, n, size=(reps, n))
    reps_mean = v[idx].mean(axis=1)  # (reps, n_points)
    alpha = (1 - confidence) / 2
    lo, hi = np.quantile(reps_mean, [alpha, 1 - alpha], axis=0)
    return m, np.minimum(lo, m), np.maximum(hi, m)


def method_curves(
    runs: Sequence[list[dict[str, Any]]], xkey: str, ykey: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(grid, mean, lo, hi) over seeds of ``ykey`` against ``xkey`` for the runs of one method."""
    xs = [_x(r, xkey) for r in runs]
    ys = [_series(r, ykey) for r in runs]
    if xkey == "iteration":
        grid = np.arange(1, max(len(x) for x in xs) + 1, dtype=float)
    else:
        grid = np.linspace(max(x[0] for x in xs), max(x[-1] for x in xs), GRID_POINTS)
    values = np.stack([_held(x, y, grid) for x, y in zip(xs, ys, strict=True)])
    return (grid, *bootstrap_curve(values))


def plot_task(spec: TaskSpec, by_method: dict[str, list[list[dict[str, Any]]]], out_png: Path) -> Path:
    ykey, ylabel = _metric(spec)
    fig, axes = plt.subplots(1, 4, figsize=(17, 3.8))
    for ax, (xkey, xlabel, panel_y) in zip(axes, PANELS, strict=True):
        key = panel_y or ykey
        for method in sorted(by_method, key=lambda m: (NAMES.index(m) if m in NAMES else len(NAMES), m)):
            runs = by_method[method]
            grid, m, lo, hi = method_curves(runs, xkey, key)
            marker = "o" if np.ptp(grid) == 0 else None  # a one-point curve needs a marker to be seen
            ax.plot(grid, m, color=colour(method), marker=marker, label=f"{label(method)} (n={len(runs)})")
            ax.fill_between(grid, lo, hi, color=ax.lines[-1].get_color(), alpha=0.2, lw=0)
        _decorate(ax, spec, xlabel, key, "training-episode return" if panel_y else ylabel)
    axes[0].legend(fontsize=8, loc="best")
    fig.suptitle(f"{spec.name}: mean and 95% bootstrap CI over seeds")
    fig.tight_layout()
    out_png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out_png, dpi=90)
    plt.close(fig)
    return out_png


def plot_runs(paths: Iterable[str | Path], out_dir: str | Path) -> list[Path]:
    """``<out_dir>/<TaskName>_curves.png`` for every task among the runs found under ``paths``."""
    groups: dict[str, dict[str, list]] = defaultdict(lambda: defaultdict(list))
    runs = find_runs(paths)
    if not runs:
        raise ValueError(f"no run folders with a log under {', '.join(map(str, paths))}")
    for run in runs:
        cfg, rows = read_run(run)
        groups[load_spec(cfg["run"]["task"]).name][cfg["run"]["curriculum"]].append(rows)
    out_dir = Path(out_dir)
    return [plot_task(load_spec(name), groups[name], out_dir / f"{name}_curves.png") for name in sorted(groups)]


def plot_task_brs(
    task: str,
    out_dir: str | Path,
    horizons: Sequence[float] = (0.5, 1.0, 2.0),
    samples: int = 300,
    seed: int | None = None,
) -> Path:
    """The BRS evolution figure of a task: decomposed BRSs of its curriculum model grown backwards from the
    goal state (the first protocol goal for the car) for each horizon (s), with samples of the largest."""
    from barc_bench.envs.core import TaskSimulator
    from barc_bench.models import from_spec
    from barc_bench.spec import goal_for_seed
    from barc_bench.viz.brs import plot_brs

    spec = load_spec(task)
    seed = spec["protocol"]["seeds"][0] if seed is None else seed
    sim = TaskSimulator(spec, 1, goal=goal_for_seed(spec, seed))
    try:
        start = sim.task.goal_state()
    finally:
        sim.physics.close()
    out = Path(out_dir) / f"{spec.name}_brs.png"
    out.parent.mkdir(parents=True, exist_ok=True)
    return plot_brs(from_spec(spec), start[None], horizons, out, samples=samples)
