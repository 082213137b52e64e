"""``barc-bench reproduce car|car-mismatch|quad``: one paper experiment on the full protocol, end to end.

1. **Train** the grid (every (task, method) population with the experiment's seeds and the tasks' protocol
   budgets) with the sweep launchers (:func:`barc_bench.experiment.sweep.launch`); every population resumes from its
   checkpoints, so running the command again continues where it stopped and skips finished runs.
2. **Publish** each run into the leaderboard folder: ``runs/reproduce/<Task>/<method>/seed<k>`` gets the
   config and log of every run (finished or not, for the figures) and the final policy of a finished one,
   which is evaluated on the protocol into ``results/<Task>.jsonl`` (once per policy file).
3. **Verify** every record of the results folder (``barc-bench verify --update``), rebuild the leaderboard
   page, the experiment's figures (``figures/reproduce_*.png``) and the claims table (``claims.md``, also
   copied into the README between the ``claims`` markers).

``--no-train`` does steps 2-3 only (after a session stopped mid-grid: the figures and table show what
exists, marked "in progress").
"""

from __future__ import annotations

import argparse
import hashlib
import json
import re
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from barc_bench.experiment.rundir import first_solving_row, read_config, read_log
from barc_bench.spec import TaskSpec, load_spec

METHODS = ("barc", "random", "none")  # the paper's methods (a new curriculum does not join the paper grid)
SOURCE_ROOT = Path(__file__).resolve().parents[2]
PUBLISHED = Path("runs") / "reproduce"  # inside the leaderboard folder


@dataclass(frozen=True)
class Experiment:
    name: str
    what: str
    jobs: tuple[tuple[str, str], ...]  # (task id, curriculum) populations
    seeds: tuple[int, ...] | None = None  # None: the first task's protocol seeds


EXPERIMENTS = {
    "car": Experiment(
        "car", "paper Fig. 4: the 5D car, BaRC against the baselines", tuple(("barc_bench/Car-v0", m) for m in METHODS)
    ),
    "car-mismatch": Experiment(
        "car-mismatch",
        "paper Fig. 5: the car under velocity noise, control bias and oversteer",
        tuple(
            (t, m)
            for t in ("barc_bench/CarVelocityNoise-v0", "barc_bench/CarControlBias-v0", "barc_bench/CarOversteer-v0")
            for m in METHODS
        ),
    ),
    "quad": Experiment(
        "quad",
        "paper Fig. 6: the planar quadrotor, with the smoothed-reward baseline",
        (
            ("barc_bench/PlanarQuad-v0", "barc"),
            ("barc_bench/PlanarQuad-v0", "random"),
            ("barc_bench/PlanarQuad-v0", "none"),
            ("barc_bench/PlanarQuadDense-v0", "none"),
        ),
    ),
}


def seeds_of(exp: Experiment) -> list[int]:
    return list(exp.seeds) if exp.seeds is not None else list(load_spec(exp.jobs[0][0])["protocol"]["seeds"])


def source_dir(out: Path, task: str, curriculum: str, seed: int) -> Path:
    return Path(out) / load_spec(task).name / curriculum / f"seed{seed}"


# -- reading run folders -----------------------------------------------------------------------------------
def is_finished(run_dir: Path, rows: list[dict[str, Any]] | None = None) -> bool:
    """Whether the run has spent its budget or stopped solved (the runner's own rule)."""
    from barc_bench.experiment.runner import stops  # imports torch: only when a run folder is read

    rows = read_log(run_dir, missing_ok=True, live=True) if rows is None else rows
    if not rows:
        return False
    run = read_config(run_dir)["run"]
    return stops(run, len(rows), rows[-1]["frames"], any(r["solved"] for r in rows))


# -- publish -----------------------------------------------------------------------------------------------
def publish(
    exp: Experiment, out: Path, board: Path, root: Path, say: Callable[[str], object] = print
) -> list[dict[str, Any]]:
    """Copy every run of ``exp`` under ``out`` into ``board/runs/reproduce`` and evaluate the finished ones
    that have no record for their final policy yet; returns the new records."""
    from barc_bench.benchmark.results import read_all
    from barc_bench.benchmark.scoring import evaluate_run
    from barc_bench.experiment.rundir import publish_run

    known = {(r["run_dir"], r["policy_sha256"]) for recs in read_all(board / "results").values() for r in recs}
    new = []
    for task, curriculum in exp.jobs:
        for seed in seeds_of(exp):
            src = source_dir(out, task, curriculum, seed)
            rows = read_log(src, missing_ok=True, live=True)
            if not rows:
                continue
            dst = board / PUBLISHED / src.relative_to(out)
            dst.mkdir(parents=True, exist_ok=True)
            if not is_finished(src, rows):
                shutil.copy2(src / "config.json", dst / "config.json")  # in progress: config and log only
                (dst / "log.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
                continue
            last = publish_run(src, dst, rows)[-1]
            run_dir = dst.relative_to(root) if dst.is_relative_to(root) else dst
            sha = hashlib.sha256(last.read_bytes()).hexdigest()
            if (str(run_dir), sha) in known:
                continue
            rec = evaluate_run(run_dir, results_dir=board / "results")
            say(f"evaluated {run_dir}: success {rec['success_rate']:.3f}, return {rec['mean_return']:.1f}")
            new.append(rec)
    return new


def runs_of(exp: Experiment, board: Path) -> dict[tuple[str, str], list[tuple[int, list[dict[str, Any]], bool]]]:
    """Published runs of ``exp`` by (task name, method): (seed, log rows, finished)."""
    found: dict[tuple[str, str], list] = {}
    for task, curriculum in exp.jobs:
        name = load_spec(task).name
        for seed in seeds_of(exp):
            d = board / PUBLISHED / name / curriculum / f"seed{seed}"
            rows = read_log(d, missing_ok=True, live=True)
            if rows:
                found.setdefault((name, curriculum), []).append((seed, rows, is_finished(d, rows)))
    return found


# -- figures -----------------------------------------------------------------------------------------------
def figures(exp: Experiment, board: Path) -> list[Path]:
    """The experiment's figures from its published logs (mean and 95 % bootstrap band over seeds)."""
    import matplotlib.pyplot as plt

    from barc_bench.viz.curves import colour, label, method_curves

    runs = runs_of(exp, board)
    if not runs:
        return []
    out_dir = board / "figures"
    out_dir.mkdir(parents=True, exist_ok=True)
    tasks = list(dict.fromkeys(load_spec(t).name for t, _ in exp.jobs))

    def band(ax, rows_list, xkey, ykey, label, colour, scale=1.0):
        grid, m, lo, hi = method_curves(rows_list, xkey, ykey)
        (line,) = ax.plot(grid * scale, m, color=colour, label=label, marker="o" if np.ptp(grid) == 0 else None)
        ax.fill_between(grid * scale, lo, hi, color=line.get_color(), alpha=0.2, lw=0)

    def legend(method, task_name, entries):
        done = sum(f for _, _, f in entries)
        suffix = "" if done == len(entries) else f", {len(entries) - done} in progress"
        base = label(method) + (" (smoothed reward)" if task_name.endswith("Dense") else "")
        return f"{base} (n={len(entries)}{suffix})"

    written = []
    if exp.name == "quad":
        fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
        for (name, method), entries in runs.items():
            c = "tab:red" if name.endswith("Dense") else colour(method)
            rows = [r for _, r, _ in entries]
            band(axes[0], rows, "iteration", "test_return", legend(method, name, entries), c)
            band(axes[1], rows, "iteration", "test_success", legend(method, name, entries), c)
        axes[0].set_ylabel("return from the start (deterministic policy)")
        axes[1].set_ylabel("goal reached (0/1)")
        for ax in axes:
            ax.set_xlabel("outer iteration")
            ax.grid(alpha=0.3)
        axes[0].legend(fontsize=8)
        fig.suptitle(
            "PlanarQuad: mean and 95% bootstrap band over seeds (smoothed reward: evaluated on the original reward)",
            fontsize=10,
        )
    else:
        panels = (
            [(t, xk) for t in tasks for xk in ("iteration", "wall_time")]
            if exp.name == "car"
            else [(t, "iteration") for t in tasks]
        )
        fig, axes = plt.subplots(1, len(panels), figsize=(5.5 * len(panels), 3.8), squeeze=False)
        for ax, (task_name, xkey) in zip(axes[0], panels, strict=True):
            for method in METHODS:
                entries = runs.get((task_name, method))
                if entries:
                    band(
                        ax,
                        [r for _, r, _ in entries],
                        xkey,
                        "test_success",
                        legend(method, task_name, entries),
                        colour(method),
                        scale=1 / 60 if xkey == "wall_time" else 1.0,
                    )
            spec = load_spec(task_name)
            ax.axhline(spec["protocol"]["solved_threshold"], color="grey", ls=":", lw=1)
            ax.set_ylim(-0.03, 1.03)
            ax.set_xlabel("outer iteration" if xkey == "iteration" else "wall-clock minutes (one CPU thread)")
            ax.set_ylabel("test-start success rate")
            ax.set_title(task_name, fontsize=10)
            ax.grid(alpha=0.3)
            if any(runs.get((task_name, m)) for m in METHODS):
                ax.legend(fontsize=7)
            else:
                ax.text(0.5, 0.5, "not run yet", ha="center", va="center", transform=ax.transAxes, color="grey")
        fig.suptitle(f"{exp.what}: mean and 95% bootstrap band over seeds", fontsize=10)
    fig.tight_layout()
    path = out_dir / f"reproduce_{exp.name.replace('-', '_')}.png"
    fig.savefig(path, dpi=80)
    plt.close(fig)
    written.append(path)
    return written


def brs_figures(exp: Experiment, board: Path) -> list[Path]:
    """The BRS evolution figure of the experiment's first task (the car's or the quad's curriculum model)."""
    from barc_bench.viz.curves import plot_task_brs

    task = exp.jobs[0][0]
    horizons = (0.1, 0.2, 0.4) if load_spec(task).kind == "planar_quad" else (0.5, 1.0, 2.0)
    return [plot_task_brs(task, board / "figures", horizons)]


# -- claims ------------------------------------------------------------------------------------------------
def _records(board: Path) -> dict[tuple[str, str], list[dict[str, Any]]]:
    """Latest records of published grid runs by (training task name, curriculum)."""
    from barc_bench.benchmark.results import latest, read_all

    out: dict[tuple[str, str], list] = {}
    for recs in read_all(board / "results").values():
        for r in latest(recs):
            if f"{PUBLISHED}/" in r["run_dir"].replace("\\", "/"):
                out.setdefault((load_spec(r["train_task"]).name, r["curriculum"]), []).append(r)
    return out


def _bounds(values: list[float]) -> tuple[float, float, float]:
    """The mean of ``values`` and its 95 % percentile-bootstrap interval."""
    from barc_bench.benchmark import stats

    point, lo, hi = stats.bootstrap_ci(values, stats.STATISTICS["mean"], confidence=0.95)
    return float(point), float(lo), float(hi)


def _ci(values: list[float]) -> str:
    if not values:
        return "-"
    point, lo, hi = _bounds(values)
    return f"{point:.2f} [{lo:.2f}, {hi:.2f}]"


def _state(entries, n_expected: int) -> str:
    done = sum(f for _, _, f in entries)
    return "" if done == n_expected else f" (in progress: {done} of {n_expected} seeds finished)"


def _by_iteration_30(logs: list[list[dict[str, Any]]]) -> tuple[list[float], int, str]:
    """The car claim's numbers: each seed's best logged test success within its first 30 outer iterations, how
    many reach 0.95, and the verdict (reproduced only when every seed does)."""
    by30 = [max(r["test_success"] for r in rs[:30]) for rs in logs]
    k, n = sum(b >= 0.95 for b in by30), len(logs)
    verdict = ("reproduced" if k == n else "partly: " if k else "not reproduced: ") + (
        "" if k == n else f"{n - k} of {n} seeds stay below 0.95"
    )
    return by30, k, verdict


def claims(board: Path, root: Path) -> tuple[list[list[str]], list[list[str]]]:
    """(claim rows, cost rows) from every published grid run under ``board``."""
    recs = _records(board)
    runs: dict[tuple[str, str], list] = {}
    expected: dict[tuple[str, str], int] = {}
    for exp in EXPERIMENTS.values():
        runs.update(runs_of(exp, board))
        for task, curriculum in exp.jobs:
            expected[(load_spec(task).name, curriculum)] = len(seeds_of(exp))
    rows = []

    def finished(key):
        return [e for e in runs.get(key, []) if e[2]]

    def not_run(claim, paper):
        rows.append([claim, paper, "not run yet", "-"])

    # 1. BaRC > 95 % within 30 iterations (car)
    key = ("Car", "barc")
    entries = runs.get(key, [])
    if entries:
        by30, k, all_pass = _by_iteration_30([rs for _, rs, _ in entries])
        long_enough = [e for e in entries if e[2] or len(e[1]) >= 30]
        measured = (
            f"{k}/{len(entries)} seeds reach 0.95 by iteration 30; best success by then "
            f"{_ci(by30)}{_state(entries, expected[key])}"
        )
        verdict = "open: seeds still below 30 iterations" if len(long_enough) < len(entries) else all_pass
        rows.append(["Car: BaRC reaches > 95 % test success within 30 outer iterations", "> 0.95", measured, verdict])
    else:
        not_run("Car: BaRC reaches > 95 % test success within 30 outer iterations", "> 0.95")

    # 1b. the same claim for BaRC as the authors released it (issue 24: studies/released/, published under
    # runs/released/CarReleased/barc/); the verdict rule is claim 1's
    released = sorted((board / "runs" / "released" / "CarReleased" / "barc").glob("seed*"))
    logs = [read_log(d) for d in released if (d / "log.jsonl").is_file()]
    if logs:
        by30, k, verdict = _by_iteration_30(logs)
        solved_at = [(row["iteration"] + 1) if (row := first_solving_row(rs, 0.95)) else None for rs in logs]
        measured = (
            f"{k}/{len(logs)} seeds reach 0.95 by iteration 30 (solved at iterations "
            + ", ".join("never" if it is None else str(it) for it in solved_at)
            + f"); best success by then {_ci(by30)}"
        )
        verdict += " by iteration 30" if k < len(logs) else ""
        claim = "Car as released (`CarReleased-v0`, the released code's profile): BaRC > 95 % within 30 iterations"
        rows.append([claim, "> 0.95", measured, verdict])

    # 2, 3. random 20-40 %, PPO ~0 (car, final success of finished runs)
    for curriculum, claim, paper, ok in (
        ("random", "Car: the random curriculum reaches 20-40 %", "0.2-0.4", lambda m: 0.2 <= m <= 0.4),
        ("none", "Car: PPO alone stays near 0", "~0", lambda m: m < 0.05),
    ):
        key = ("Car", curriculum)
        got = [r["success_rate"] for r in recs.get(key, [])]
        if not got:
            not_run(claim, paper)
            continue
        mean = float(np.mean(got))
        rows.append(
            [
                claim,
                paper,
                f"final success {_ci(got)}, {len(got)} seeds{_state(runs[key], expected[key])}",
                ("reproduced" if ok(mean) else "not reproduced") + f": mean {mean:.2f}",
            ]
        )

    # 4. BaRC best under each mismatch
    for variant in ("CarVelocityNoise", "CarControlBias", "CarOversteer"):
        claim = f"{variant}: BaRC has the highest success"
        means = {c: [r["success_rate"] for r in recs.get((variant, c), [])] for c in METHODS}
        if not any(runs.get((variant, c)) for c in METHODS):
            not_run(claim, "BaRC best")
            continue
        bounds = {c: _bounds(v) for c, v in means.items() if v}  # (mean, lo, hi) of each method with records
        cells = ", ".join(f"{c} {point:.2f} [{lo:.2f}, {hi:.2f}]" for c, (point, lo, hi) in bounds.items())
        cells = cells or "no seed evaluated yet"
        others = {c: b for c, b in bounds.items() if c != "barc"}
        done = {c: len(finished((variant, c))) for c in METHODS}
        parts = [f"{c} {done[c]} of {expected[(variant, c)]}" for c in METHODS if done[c] < expected[(variant, c)]]
        state = f" (in progress: {', '.join(parts)} seeds finished)" if parts else ""
        if "barc" not in bounds:
            verdict = "open: no BaRC seed finished"
        elif not others:
            verdict = "open: no baseline finished"
        elif bounds["barc"][0] <= max(b[0] for b in others.values()):
            best = max(others, key=lambda c: others[c][0])
            verdict = f"not reproduced: {best} has the higher mean"
        elif bounds["barc"][1] > max(b[2] for b in others.values()):
            verdict = "reproduced: BaRC's interval lies above every baseline's"
        else:
            verdict = "partly: BaRC has the highest mean, but the intervals overlap"
        rows.append([claim, "BaRC best", cells + state, verdict])

    # 5. quad solved every time in 4-8 iterations
    key = ("PlanarQuad", "barc")
    entries = runs.get(key, [])
    if entries:
        its = [next((r["iteration"] + 1 for r in rs if r["solved"]), None) for _, rs, _ in entries]
        solved = [i for i in its if i is not None]
        in_range = sum(4 <= i <= 8 for i in solved)
        measured = (
            f"solved {len(solved)}/{len(entries)} seeds; iterations to solve "
            f"{', '.join(str(i) if i else 'never' for i in its)}{_state(entries, expected[key])}"
        )
        verdict = (
            "reproduced"
            if len(solved) == len(entries) and in_range == len(solved)
            else "partly"
            if solved
            else "not reproduced"
        ) + f": {in_range} of {len(entries)} seeds solve within 4-8 iterations"
        rows.append(
            ["PlanarQuad: BaRC solves the task every time, in 4-8 outer iterations", "10/10, 4-8", measured, verdict]
        )
    else:
        not_run("PlanarQuad: BaRC solves the task every time, in 4-8 outer iterations", "every time, 4-8")

    # 6, 7. PPO hovers; the smoothed reward hovers near the obstacle (behaviour of the final policies)
    for name, claim, paper in (
        ("PlanarQuad", "PlanarQuad: PPO alone learns to hover (never reaches the goal)", "hovers"),
        (
            "PlanarQuadDense",
            "PlanarQuad: PPO with the smoothed reward hovers near an obstacle",
            "hovers near the obstacle",
        ),
    ):
        key = (name, "none")
        got = recs.get(key, [])
        if not got:
            not_run(claim, paper)
            continue
        b = [behaviour(r, root) for r in got]
        hover = sum(x["outcome"] == "timeout" for x in b)
        goal = sum(x["outcome"] == "goal" for x in b)
        near = sum(x["outcome"] == "timeout" and x["obstacle_gap"] <= NEAR_OBSTACLE for x in b)
        gaps = ", ".join(f"{x['obstacle_gap']:.2f}" for x in b)
        spec = load_spec(got[0]["task"])
        start_gap, start_to_goal = quad_place(spec, *_start_xy(spec))
        airborne = [x["goal_distance"] for x in b if x["outcome"] == "timeout"]
        measured = (
            f"{len(b)} seeds: {goal} reach the goal, {hover} stay airborne to the horizon, "
            f"{len(b) - goal - hover} crash; final gap to the nearest obstacle (m): {gaps}; "
            + (f"the airborne end a median {np.median(airborne):.2f} m from the goal region " if airborne else "")
            + f"(the start: {start_to_goal:.2f} m, {start_gap:.2f} m from an obstacle)"
            + _state(runs[key], expected[key])
        )
        if name == "PlanarQuad":
            verdict = ("not reproduced" if goal else majority(hover, len(b))) + f": {hover}/{len(b)} hover"
        else:
            verdict = majority(near, len(b)) + f": {near}/{len(b)} end airborne within {NEAR_OBSTACLE} m of an obstacle"
        rows.append([claim, paper, measured, verdict])

    # 7b. the random curriculum never learns to avoid collisions (quad; the paper's Fig. 6 caption)
    claim = "PlanarQuad: the random curriculum never learns a non-colliding behaviour"
    got = recs.get(("PlanarQuad", "random"), [])
    if got:
        b = [behaviour(r, root) for r in got]
        crash = sum(x["outcome"] == "crash" for x in b)
        goal = sum(x["outcome"] == "goal" for x in b)
        verdict = ("reproduced" if crash == len(b) else "partly" if crash else "not reproduced") + (
            f": {crash}/{len(b)} crash"
        )
        rows.append(
            [
                claim,
                "every seed crashes",
                f"{len(b)} seeds: {crash} crash, {goal} reach the goal, {len(b) - crash - goal} stay airborne"
                + _state(runs[("PlanarQuad", "random")], expected[("PlanarQuad", "random")]),
                verdict,
            ]
        )
    else:
        not_run(claim, "every seed crashes")

    # 8. BaRC iteration 2-3x a PPO iteration (car, wall clock per outer iteration). The paper's main text says
    # "each iteration" (the verdict: medians), its appendix "the longest iterations" (shown beside it).
    b_it, b_rounds = _iteration_seconds(runs.get(("Car", "barc"), []))
    p_it, _ = _iteration_seconds(runs.get(("Car", "none"), []))
    if b_it and p_it:
        p_med = float(np.median(p_it))
        ratio = float(np.median(b_it)) / p_med
        per_round = float(np.median(np.divide(b_it, b_rounds)))
        longest = int(np.argmax(b_it))
        rows.append(
            [
                "Car: a BaRC outer iteration costs 2-3x a PPO iteration",
                "2-3x",
                f"median {np.median(b_it):.0f} s vs {p_med:.0f} s per outer iteration: {ratio:.1f}x; "
                f"per TrainPolicy round {per_round:.0f} s ({per_round / p_med:.1f}x); longest "
                f"{b_it[longest]:.0f} s ({b_it[longest] / p_med:.0f}x, {b_rounds[longest]} rounds)"
                + _state(runs[("Car", "barc")], expected[("Car", "barc")])
                + _state(runs[("Car", "none")], expected[("Car", "none")]).replace(
                    "(in progress: ", "(in progress: PPO "
                ),
                ("reproduced" if 2 <= ratio <= 3 else "not reproduced") + f": {ratio:.1f}x",
            ]
        )
    else:
        not_run("Car: a BaRC outer iteration costs 2-3x a PPO iteration", "2-3x")
    # a verdict on seeds still training can change: say so (the 30-iteration claim is final once every seed
    # has its first 30 iterations, which its own verdict handles)
    for row in rows[1:]:
        if "(in progress:" in row[2] and not row[3].startswith("open"):
            row[3] = "open, so far " + row[3]
    budgets = {(load_spec(t).name, c): seed_budget(t, c) for e in EXPERIMENTS.values() for t, c in e.jobs}
    return rows, cost_rows(runs, expected, budgets)


def seed_budget(task: str, curriculum: str) -> int:
    """The most frames one grid seed of ``curriculum`` on ``task`` trains (default settings): the protocol's
    frame budget, or its outer iterations times the most frames one outer iteration takes (``ppo_iters`` PPO
    iterations per round; BaRC repeats a round up to ``max_rounds`` times, the other curricula run one)."""
    from barc_bench.curricula import build_curriculum_config
    from barc_bench.rl.config import PPOConfig

    protocol = load_spec(task)["protocol"]
    cfg = build_curriculum_config(curriculum)
    rounds = getattr(cfg, "max_rounds", 1)
    if not rounds:  # no cap on the rounds: only the frame budget bounds the run
        return int(protocol["max_frames"])
    per_iteration = rounds * cfg.ppo_iters * PPOConfig().frames_per_iter
    return int(min(protocol["max_frames"], protocol["max_outer_iters"] * per_iteration))


def majority(k: int, n: int) -> str:
    """The verdict on a behaviour the paper reports that ``k`` of ``n`` seeds show: reproduced for most
    seeds, partly for some, not reproduced for none."""
    return "reproduced" if k > n / 2 else "partly" if k else "not reproduced"


def _iteration_seconds(entries) -> tuple[list[float], list[int]]:
    """Wall seconds and TrainPolicy rounds of every outer iteration of the seeds in ``entries``."""
    seconds, rounds = [], []
    for _, rs, _ in entries:
        t = [0.0] + [r["wall_time"] for r in rs]
        seconds += list(np.diff(t))
        rounds += [int(r.get("rounds", 1)) for r in rs]
    return seconds, rounds


NEAR_OBSTACLE = 1.0  # m: "near the obstacle", the gap from the body disc to an obstacle's edge


def behaviour(record: dict[str, Any], root: Path) -> dict[str, Any]:
    """How the evaluated quad policy's episode from the start ends: outcome (goal / timeout / crash) and the
    final gap between the body disc and the nearest obstacle."""
    from barc_bench.benchmark.protocol import benchmark_task, protocol_starts
    from barc_bench.experiment.rundir import load_policy
    from barc_bench.rl.rollouts import evaluate
    from barc_bench.sim.quad import STATE_NAMES

    policy = load_policy(root / record["run_dir"])  # an absolute run_dir stays as it is
    bench = benchmark_task(policy.spec)
    starts, _ = protocol_starts(bench, policy.goal)
    ev = evaluate(policy.act, bench, starts, goal=policy.goal, seed=int(policy.config["run"]["seed"]))
    horizon = bench["time"]["horizon"]
    x, y = ev.final_states[0, STATE_NAMES.index("x")], ev.final_states[0, STATE_NAMES.index("y")]
    gap, to_goal = quad_place(bench, float(x), float(y))
    outcome = "goal" if ev.success[0] else "timeout" if ev.lengths[0] >= horizon else "crash"
    return {"outcome": outcome, "obstacle_gap": gap, "goal_distance": to_goal, "final_xy": (float(x), float(y))}


def _start_xy(spec: TaskSpec) -> tuple[float, float]:
    from barc_bench.sim.quad import STATE_NAMES

    state = spec["start"]["state"]
    return float(state[STATE_NAMES.index("x")]), float(state[STATE_NAMES.index("y")])


def quad_place(spec: TaskSpec, x: float, y: float) -> tuple[float, float]:
    """Where a quad at (x, y) is: the gap between its body disc and the nearest obstacle, and its distance to
    the goal region (m)."""
    arena = spec["arena"]
    gap = min(float(np.hypot(x - ox, y - oy) - r - arena["body_radius"]) for ox, oy, r in arena["obstacles"])
    x_min, x_max, y_min, y_max = spec["goal"]["region"]
    return gap, float(np.hypot(max(x_min - x, 0.0, x - x_max), max(y_min - y, 0.0, y - y_max)))


def cost_rows(
    runs: dict[tuple[str, str], list[tuple[int, list[dict[str, Any]], bool]]],
    expected: dict[tuple[str, str], int] | None = None,
    budgets: dict[tuple[str, str], int] | None = None,
) -> list[list[str]]:
    """Per population of the grid (``expected``: seeds by (task name, method); populations not started get a
    row too): seeds finished, frames, wall time (one thread), per seed, CPU hours, and the frames still
    allowed by the budget (``budgets``: frames per seed; unfinished seeds may stop sooner, solved)."""
    expected = expected or {key: len(entries) for key, entries in runs.items()}
    budgets = budgets or {}
    out = []
    tot_frames = tot_wall = tot_left = 0.0
    for key in sorted(set(expected) | set(runs)):
        name, method = key
        entries = runs.get(key, [])
        n = max(expected.get(key, 0), len(entries))
        frames = sum(rs[-1]["frames"] for _, rs, _ in entries)
        wall = sum(rs[-1]["wall_time"] for _, rs, _ in entries)  # shared work is split evenly between seeds
        done = sum(f for _, _, f in entries)
        budget = budgets.get(key)
        left = (
            None
            if budget is None
            else budget * (n - len(entries)) + sum(max(budget - rs[-1]["frames"], 0) for _, rs, f in entries if not f)
        )
        tot_frames += frames
        tot_wall += wall
        tot_left += left or 0
        out.append(
            [
                name,
                method,
                f"{done}/{n}",
                f"{frames / 1e6:.1f} M",
                f"{wall / 3600:.2f} h" if entries else "not started",
                f"{wall / len(entries) / 60:.0f} min" if entries else "",
                f"{wall / 3600:.2f}",
                "" if left is None else f"{left / 1e6:.1f} M",
            ]
        )
    out.append(
        [
            "all",
            "",
            "",
            f"{tot_frames / 1e6:.1f} M",
            f"{tot_wall / 3600:.2f} h",
            "",
            f"{tot_wall / 3600:.2f}",
            f"{tot_left / 1e6:.1f} M" if budgets else "",
        ]
    )
    return out


def _md(header: list[str], rows: list[list[str]]) -> list[str]:
    return ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"] + [
        "| " + " | ".join(c.replace("|", "/") for c in r) + " |" for r in rows
    ]


def claims_markdown(board: Path, root: Path) -> str:
    rows, costs = claims(board, root)
    lines = [
        "Generated by `barc-bench reproduce` from the published grid runs (`leaderboard/runs/reproduce`) and",
        "their verified records; intervals are 95 % percentile-bootstrap intervals of the mean over seeds.",
        "",
        *_md(["Claim", "Paper", "Measured here", "Verdict"], rows),
        "",
        "What the grid cost (one CPU thread per population, wall time as logged; work shared by a population's",
        "seeds is split evenly between them), and the frames its protocol budget still allows (at most: a seed",
        "that solves stops sooner):",
        "",
        *_md(
            ["Task", "Method", "Finished seeds", "Frames", "Wall time", "Per seed", "CPU hours", "Frames left"], costs
        ),
        "",
    ]
    return "\n".join(lines)


CLAIMS_BEGIN, CLAIMS_END = "<!-- claims:begin -->", "<!-- claims:end -->"


def write_claims(board: Path, root: Path, readme: Path | None) -> Path:
    text = claims_markdown(board, root)
    path = board / "claims.md"
    path.write_text("# The paper's claims, measured\n\n" + text)
    if readme is not None and readme.is_file():
        page = readme.read_text()
        if CLAIMS_BEGIN in page and CLAIMS_END in page:
            page = re.sub(
                re.escape(CLAIMS_BEGIN) + ".*?" + re.escape(CLAIMS_END),
                lambda _: f"{CLAIMS_BEGIN}\n{text}{CLAIMS_END}",
                page,
                flags=re.S,
            )
            readme.write_text(page)
    return path


# -- the command -------------------------------------------------------------------------------------------
def reproduce(args: argparse.Namespace, say: Callable[[str], object] = print) -> int:
    exp = EXPERIMENTS[args.experiment]
    seeds = seeds_of(exp) if args.seeds is None else args.seeds
    jobs = exp.jobs
    if args.methods:
        unknown = sorted(set(args.methods) - {c for _, c in exp.jobs})
        if unknown:
            raise ValueError(
                f"--methods: {args.experiment} has no method {unknown[0]!r}; it has {sorted({c for _, c in exp.jobs})}"
            )
        jobs = tuple((t, c) for t, c in exp.jobs if c in args.methods)
    exp = Experiment(exp.name, exp.what, jobs, tuple(seeds))
    out = Path(args.out).resolve()
    board = Path(args.board).resolve()
    root = (Path(args.root) if args.root else SOURCE_ROOT).resolve()
    rc = 0
    if args.train:
        from barc_bench.experiment.sweep import launch

        sweep_args = argparse.Namespace(
            seeds=seeds,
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
        rc = launch(sweep_args, list(exp.jobs))
    publish(exp, out, board, root, say)
    from barc_bench.benchmark.page import write_leaderboard
    from barc_bench.benchmark.verify import verify

    if args.verify and verify([board / "results"], root=root, update=True, out=say) != 0:
        say("reproduce: some records do not verify (see above); the page marks them unverified")
        rc = rc or 1
    write_leaderboard(board / "results", board / "README.md")
    for path in figures(exp, board) + (brs_figures(exp, board) if args.brs else []):
        say(f"figure: {path}")
    readme = root / "README.md" if board.resolve() == (root / "leaderboard").resolve() else None
    say(f"claims: {write_claims(board, root, readme)}")
    return rc
