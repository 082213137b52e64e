"""Evaluate a run on its task's protocol and append one result record (``barc-bench evaluate``; ``./results`` by
default: records reach ``leaderboard/results`` through ``barc-bench submit``, :mod:`barc_bench.benchmark.agents`).

Protocol (the task spec's ``[protocol]`` table): the deterministic (mean-action) policy of the chosen outer
iteration (default: the last) is rolled out once from every test start of the task, with the run's goal
(car: the goal of its seed; quad: none), for at most the horizon. Runs that trained on a *baseline variant*
(a task tagged ``baseline`` that ``extends`` another task, e.g. PlanarQuadDense = PPO + smoothed reward) are
evaluated on, and ranked with, the task they extend: same dynamics, observation and test starts, the
original reward; their method is ``"<curriculum>@<TrainTaskName>"`` (``none@PlanarQuadDense``).

Policy files are read with ``torch.load(weights_only=True)`` (never executes code from the file); everything
is checked before the record is appended, so a bad file leaves the results folder untouched.
"""

from __future__ import annotations

import datetime as _dt
import os
import platform
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from barc_bench import numerics
from barc_bench.benchmark.protocol import benchmark_task, method_name, protocol_starts
from barc_bench.benchmark.record import Budget, Record
from barc_bench.benchmark.results import append_record, validate_record
from barc_bench.experiment.logrow import LogRow
from barc_bench.experiment.rundir import (
    EvaluationError,
    LoadedPolicy,
    first_solving_row,
    git_commit,
    load_policy,
    read_log,
    resolved_block_problems,
)
from barc_bench.experiment.runner import stops


def default_results_dir() -> Path:
    """``leaderboard/results`` of the project in the working directory (a folder with ``leaderboard/``); a
    default never writes anywhere else: elsewhere, name the results folder."""
    here = Path.cwd() / "leaderboard"
    if not here.is_dir():
        raise EvaluationError(f"no leaderboard/ folder in {Path.cwd()}: pass --results-dir (where to append)")
    return here / "results"


def user_results_dir() -> Path:
    """``./results``: where ``barc-bench evaluate`` appends by default. The leaderboard's own
    ``leaderboard/results`` takes records only through ``barc-bench submit`` (budget and verify checked)."""
    return Path.cwd() / "results"


def refuse_board(results_dir: str | Path) -> Path:
    """``results_dir``, unless it is a leaderboard's results folder (it holds ``verified.json``, or it is this
    project's ``leaderboard/results``): only ``barc-bench submit`` (and ``publish``) write there."""
    from barc_bench.specbase import SOURCE_ROOT

    path = Path(results_dir)
    if (path / "verified.json").exists() or path.resolve() == (SOURCE_ROOT / "leaderboard" / "results").resolve():
        raise ValueError(
            f"{path} is a leaderboard's results folder: evaluate into your own folder (default ./results) and "
            "`barc-bench submit` the file, which checks budget, seeds and verification first"
        )
    return path


# -- provenance --------------------------------------------------------------------------------------------
def versions() -> dict[str, str]:
    import gymnasium
    import mujoco
    import torch
    import torchrl

    import barc_bench

    return {
        "barc_bench": barc_bench.__version__,
        "torch": torch.__version__,
        "torchrl": torchrl.__version__,
        "mujoco": mujoco.__version__,
        "gymnasium": gymnasium.__version__,
        "numpy": np.__version__,
    }


def machine() -> dict[str, Any]:
    model = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "platform": platform.platform(),
        "cpu_count": os.cpu_count() or 1,
        "cpu_model": model or platform.processor() or "unknown",
    }


# -- the record --------------------------------------------------------------------------------------------
def build_record(run_dir: str | Path, iteration: int | None = None) -> Record:
    """Evaluate the policy and return the validated record (nothing is written)."""
    from barc_bench.rl.rollouts import evaluate

    run_dir = Path(run_dir)
    policy = load_policy(run_dir, iteration)
    rows = read_log(run_dir)
    cfg, train = policy.config, policy.spec
    contradictions = resolved_block_problems(cfg)
    if contradictions:
        raise EvaluationError(f"{run_dir / 'config.json'}: " + "; ".join(contradictions))
    bench = benchmark_task(train)
    starts, obs_dim = protocol_starts(bench, policy.goal)
    if policy.agent.obs_dim != obs_dim:
        raise EvaluationError(
            f"{policy.path}: policy takes {policy.agent.obs_dim} observations, {bench.id} has {obs_dim}"
        )
    seed = int(cfg["run"]["seed"])
    ev = evaluate(policy.act, bench, starts, goal=policy.goal, seed=seed)
    threshold = bench["protocol"]["solved_threshold"]
    _check_log(run_dir, rows, policy)
    solved_row = _solving_row(
        run_dir,
        rows,
        policy,
        ev.success_rate,
        lambda act: evaluate(act, bench, starts, goal=policy.goal, seed=seed).success_rate,
        threshold,
    )
    run, proto = cfg["run"], bench["protocol"]
    record: Record = {
        "schema": "barc-bench-result-v1",
        "task": bench.id,
        "train_task": train.id,
        "method": method_name(run["curriculum"], train, bench),
        "curriculum": run["curriculum"],
        "seed": seed,
        "goal": None if policy.goal is None else [float(g) for g in policy.goal],
        "success_rate": ev.success_rate,
        "mean_return": numerics.mean(ev.returns),  # exactly rounded: no summation order to depend on
        "n_test_starts": int(len(starts)),
        "solved": bool(ev.success_rate >= proto["solved_threshold"]),
        "evaluated_iteration": policy.iteration,
        "iterations_to_solve": None if solved_row is None else int(solved_row["iteration"]) + 1,
        "frames_to_solve": None if solved_row is None else int(solved_row["frames"]),
        "total_iterations": len(rows),
        "total_frames": int(rows[-1]["frames"]),
        "wall_time": float(rows[-1]["wall_time"]),
        "budget": _budget(cfg, rows, proto, solved_row is not None),
        "policy_sha256": policy.sha256,
        "run_dir": str(run_dir),
        "versions": versions(),
        "git_commit": git_commit(),
        "machine": machine(),
        "timestamp": _dt.datetime.now(_dt.UTC).replace(microsecond=0).isoformat(),
    }
    try:
        validate_record(record, f"record of {run_dir}")
    except ValueError as exc:
        raise EvaluationError(str(exc)) from None
    return record


def _budget(cfg: dict[str, Any], rows: Sequence[LogRow], proto: dict[str, Any], solved: bool) -> Budget:
    """The record's ``budget``: the run's own, and whether it is the protocol's."""
    run = cfg["run"]
    return {
        "max_iters": int(run["max_iters"]),
        "max_frames": int(run["max_frames"]),
        "stop_when_solved": bool(run.get("stop_when_solved", True)),
        "ppo_iters": (cfg.get("curriculum") or {}).get("ppo_iters"),
        # a protocol budget, and spent (or stopped solved) under it: a run that stopped short of the budget
        # config.json states was not trained under that budget (or is unfinished)
        "protocol": bool(
            run["max_iters"] >= proto["max_outer_iters"]
            and run["max_frames"] >= proto["max_frames"]
            and stops(run, len(rows), rows[-1]["frames"], solved)
        ),
    }


def _check_log(run_dir: Path, rows: Sequence[LogRow], policy: LoadedPolicy) -> None:
    """The log's rows are iterations 0, 1, 2, ..., the evaluated policy's among them, with matching frames."""
    if [r["iteration"] for r in rows] != list(range(len(rows))):
        raise EvaluationError(
            f"{run_dir / 'log.jsonl'}: iterations {[r['iteration'] for r in rows][:10]} are not "
            "0, 1, 2, ... (two writers, or an edited log)"
        )
    if policy.iteration >= len(rows):
        raise EvaluationError(f"{policy.path}: iteration {policy.iteration} is past the log's {len(rows)} rows")
    _check_frames(run_dir, rows, policy)


def _solving_row(
    run_dir: Path,
    rows: Sequence[LogRow],
    policy: LoadedPolicy,
    success: float,
    score: Callable[[Any], float],
    threshold: float,
) -> LogRow | None:
    """The first log row whose policy solves (``success``: the evaluated policy's; ``score(act)``: another
    policy's protocol success), checked by evaluating that row's policy; None: the run never solved."""
    # Solved and frames-to-solve: the first iteration whose *policy* meets the threshold. The log names the
    # candidate; its policy is evaluated here (a log edited to claim a solve does not survive this), so a
    # published folder must keep the solving iteration's policy: a claim that cannot be checked is refused.
    solved_row = first_solving_row(rows, threshold)
    if solved_row is not None:
        if solved_row["iteration"] == policy.iteration:
            solve_success = success
        else:
            try:
                solver = load_policy(run_dir, solved_row["iteration"])
            except EvaluationError as exc:
                raise EvaluationError(
                    f"{run_dir / 'log.jsonl'}: iteration {solved_row['iteration']} is logged as solving, but its "
                    f"policy cannot be re-checked ({exc}); publish the solving iteration's policy with the run"
                ) from None
            _check_frames(run_dir, rows, solver)
            solve_success = score(solver.act)
        if solve_success < threshold:
            raise EvaluationError(
                f"{run_dir / 'log.jsonl'}: iteration {solved_row['iteration']} is logged as "
                f"solving (test success {solved_row['test_success']}), but its policy scores "
                f"{solve_success:.3f} < {threshold}"
            )
    if success >= threshold and (solved_row is None or solved_row["iteration"] > policy.iteration):
        solved_row = rows[policy.iteration]  # the evaluated policy solves although the log never said so
    return solved_row


def _check_frames(run_dir: Path, rows: Sequence[LogRow], policy: LoadedPolicy) -> None:
    """The log's frame count at the policy's iteration must be the one the policy file was saved with."""
    logged = rows[policy.iteration]["frames"]
    if policy.frames is not None and logged != policy.frames:
        raise EvaluationError(
            f"{run_dir / 'log.jsonl'}: iteration {policy.iteration} logs {logged} frames, but {policy.path.name} "
            f"was saved after {policy.frames}"
        )


def evaluate_run(run_dir: str | Path, iteration: int | None = None, results_dir: str | Path | None = None) -> Record:
    """Evaluate ``run_dir`` on the protocol and append the record to ``results_dir/<task name>.jsonl``
    (default: ``./results``, never the leaderboard: see :func:`user_results_dir`); returns the record."""
    record = build_record(run_dir, iteration)
    append_record(user_results_dir() if results_dir is None else results_dir, record)
    return record
