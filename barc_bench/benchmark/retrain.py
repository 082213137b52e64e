"""``barc-bench verify --retrain``: re-run the first outer iterations of a record's seed from its config and
compare them with the published ones.

Training is bit-identical run after run on one machine (alone or in a population), so a published run folder
whose first iterations do not follow from its own config did not come from that training: a policy relabelled
to another seed, or a solved policy transplanted into a fresh run, fails here although its record verifies.
The published folder keeps the policies of those iterations (:func:`barc_bench.benchmark.publish.publish_run`
keeps the first).

The limit depends on how the run was trained:

- a **portable** run (``barc-bench train --portable``, :mod:`barc_bench.experiment.portable`) is retrained in a
  process with the same pinned kernels, and reproduces bit for bit on any x86-64 CPU with AVX2 and FMA;
- any other run trained float32 torch kernels chosen by its CPU, so its retrain reproduces the rows only on a
  machine with the trainer's CPU type. Elsewhere a mismatch says "another CPU or another run" and proves
  nothing either way; the problems then say so.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import torch

from barc_bench.experiment import checkpoint
from barc_bench.experiment.logrow import LogRow
from barc_bench.experiment.rundir import EvaluationError, policy_file, policy_path, read_config, read_log
from barc_bench.experiment.states import kept_iterations, load_state, same, state_bytes, state_path

_POLICY_IDENTITY = ("task", "iteration", "goal", "curriculum", "seed", "frames", "obs_dim", "act_dim", "ppo")


def _policy_problems(published: Path, fresh: Path) -> list[str]:
    a = checkpoint.load(published, "policy", required=("agent",))
    b = checkpoint.load(fresh, "policy", required=("agent",))
    problems = [
        f"{published.name}: {k} {a.get(k)!r}, retrained {b.get(k)!r}" for k in _POLICY_IDENTITY if a.get(k) != b.get(k)
    ]
    keys = sorted(set(a["agent"]) | set(b["agent"]))
    differ = [
        k for k in keys if k not in a["agent"] or k not in b["agent"] or not torch.equal(a["agent"][k], b["agent"][k])
    ]
    if differ:
        problems.append(f"{published.name}: weights differ from the retrained ones ({', '.join(differ[:3])}...)")
    return problems


def _changed_settings(cfg: dict[str, Any]) -> str:
    """Why a run's config cannot replay it (settings changed during the run), or "" when it can."""
    from barc_bench.experiment.runner import CHANGEABLE

    changed = sorted({k for c in cfg.get("changes", []) for k in c.get("changed", {}) if k not in CHANGEABLE})
    return f"settings changed during the run ({', '.join(changed)}): its config cannot replay it" if changed else ""


def retrain_problems(run_dir: str | Path, iterations: int = 1) -> list[str]:
    """Problems of re-running the first ``iterations`` outer iterations of ``run_dir`` (empty when every log
    row, timing aside, and every policy of those iterations comes out the same)."""
    from barc_bench.experiment.runner import strip_timing

    run_dir = Path(run_dir)
    cfg = read_config(run_dir)
    rows = read_log(run_dir)
    n = min(int(iterations), len(rows))
    if n < 1:
        raise ValueError(f"--retrain needs at least 1 iteration, got {iterations}")
    missing = []
    for it in range(n):
        try:
            policy_path(run_dir, it)
        except EvaluationError:
            missing.append(it)
    if missing:
        return [f"{run_dir}: no policy for iteration(s) {missing}; a published folder keeps its first iteration's"]
    changed = _changed_settings(cfg)
    if changed:
        return [f"{run_dir}: {changed}"]
    portable = bool(cfg["run"].get("portable"))
    with tempfile.TemporaryDirectory(prefix="barc-bench-retrain-") as tmp:
        out = Path(tmp) / "run"
        if portable:
            from barc_bench.experiment import portable as pinning

            cmd = [sys.executable, "-c", _PINNED_RETRAIN, str(run_dir), str(n), str(out)]
            res = subprocess.run(cmd, env=pinning.pinned_env(), capture_output=True, text=True)
            if res.returncode != 0:
                tail = (res.stderr.strip().splitlines() or ["no output"])[-1]
                return [f"{run_dir}: the pinned retrain process failed (exit {res.returncode}): {tail}"]
        else:
            retrain_into(run_dir, n, out)
        fresh = read_log(out)
        problems = []
        for it in range(n):
            want, got = strip_timing(rows[it]), strip_timing(fresh[it])
            keys = sorted(k for k in set(want) | set(got) if want.get(k) != got.get(k))
            if keys:
                problems.append(f"log row {it}: {', '.join(keys)} differ from the retrained row")
            problems += _policy_problems(policy_path(run_dir, it), policy_path(out, it))
    if problems and not portable:
        from barc_bench.benchmark.scoring import machine

        problems.append(
            f"not a portable run: its training bits hold on the trainer's CPU type only (this machine: "
            f"{machine()['cpu_model']}), so on another CPU a mismatch proves nothing"
        )
    return problems


def retrain_into(run_dir: str | Path, iterations: int, out: str | Path) -> None:
    """Train the first ``iterations`` outer iterations of ``run_dir``'s config into the new folder ``out``."""
    from barc_bench.experiment.runner import Run, RunConfig

    run: dict[str, Any] = {**read_config(Path(run_dir))["run"], "max_iters": int(iterations)}
    trainer = Run(out, RunConfig(**run))
    try:
        trainer.run(progress=False, verbose=False)
    finally:
        trainer.close()


# run by a process started with the portable settings: argv = run_dir, iterations, out
_PINNED_RETRAIN = (
    "import sys; from barc_bench.benchmark.retrain import retrain_into; "
    "retrain_into(sys.argv[1], int(sys.argv[2]), sys.argv[3])"
)


# -- one outer iteration from the state before it ---------------------------------------------------------------
def checkable_iterations(run_dir: str | Path, n_rows: int) -> list[int]:
    """The outer iterations of ``run_dir`` that :func:`iteration_problems` can retrain alone: the first (from
    the config), and every one whose previous end state is kept and whose own policy or end state is kept to
    compare with."""
    kept = set(kept_iterations(run_dir))
    return [
        i for i in range(n_rows) if (i == 0 or i - 1 in kept) and (i in kept or policy_file(Path(run_dir), i).is_file())
    ]


def iteration_problems(run_dir: str | Path, iteration: int, work: str | Path | None = None) -> list[str]:
    """Problems of re-running outer iteration ``iteration`` of ``run_dir`` alone: from the kept end state of
    the iteration before (from the config for the first), in a fresh folder, then its log row (timing aside),
    its policy and its own end state (each where the folder keeps it) compared bit for bit with the published
    ones. A splice (a policy, row or state put in from elsewhere) fails at the iteration where it went in.

    ``work``: a folder to retrain in that outlives a kill (default: a temporary one). Called again with the
    same ``work`` after a kill, the retrain goes on from its last checkpoint (training resumes bit for bit, so
    the comparison is the same); the folder is removed once the comparison is done."""
    run_dir = Path(run_dir)
    cfg, rows = read_config(run_dir), read_log(run_dir)
    if not 0 <= iteration < len(rows):
        return [f"{run_dir}: no outer iteration {iteration + 1} (the log has {len(rows)})"]
    changed = _changed_settings(cfg)
    if changed:
        return [f"{run_dir}: {changed}"]
    if iteration and not state_path(run_dir, iteration - 1).is_file():
        name = state_path(run_dir, iteration - 1).name
        return [f"{run_dir}: no kept state {name}: iteration {iteration + 1} cannot be checked alone"]
    own_state = state_path(run_dir, iteration).is_file()
    try:
        own_policy: Path | None = policy_path(run_dir, iteration)
    except EvaluationError:
        own_policy = None
    if not own_state and own_policy is None:
        return [f"{run_dir}: keeps neither the policy nor the end state of iteration {iteration + 1} to compare"]
    if work is None:
        with tempfile.TemporaryDirectory(prefix="barc-bench-iteration-") as tmp:
            return _retrained_problems(run_dir, cfg, rows, iteration, Path(tmp), own_state, own_policy)
    work = Path(work)
    problems = _retrained_problems(run_dir, cfg, rows, iteration, work, own_state, own_policy)
    shutil.rmtree(work, ignore_errors=True)  # not on a kill: the next call goes on from its checkpoint
    return problems


def _retrained_problems(
    run_dir: Path,
    cfg: dict[str, Any],
    rows: list[LogRow],
    iteration: int,
    work: Path,
    own_state: bool,
    own_policy: Path | None,
) -> list[str]:
    """:func:`iteration_problems` once its inputs are checked: retrain in ``work/run`` (going on from the
    folder a killed call left there) and compare."""
    from barc_bench.experiment.runner import strip_timing

    out = work / "run"
    run = {**cfg["run"], "max_iters": iteration + 1}
    if not out.is_dir():  # built beside it and renamed, so a kill never leaves half a folder to go on from
        new = work / "run.new"
        shutil.rmtree(new, ignore_errors=True)
        new.mkdir(parents=True)
        (new / "config.json").write_text(json.dumps({**cfg, "run": run}))
        if iteration:
            (new / "log.jsonl").write_text("".join(json.dumps(r, sort_keys=True) + "\n" for r in rows[:iteration]))
            try:
                (new / "checkpoint.pt").write_bytes(state_bytes(run_dir, iteration - 1))
            except checkpoint.CheckpointError as exc:
                return [f"{run_dir}: {exc}"]
        new.rename(out)
    problems = _replay(out, bool(run.get("portable")))
    if problems:
        return [f"{run_dir}: {p}" for p in problems]
    fresh = read_log(out)[iteration]
    want, got = strip_timing(dict(rows[iteration])), strip_timing(dict(fresh))
    keys = sorted(k for k in set(want) | set(got) if want.get(k) != got.get(k))
    problems = [f"log row {iteration}: {', '.join(keys)} differ from the retrained row"] if keys else []
    if own_policy is not None:
        problems += _policy_problems(own_policy, policy_path(out, iteration))
    if own_state and not _same_state(run_dir, out, iteration):
        problems.append(f"{state_path(run_dir, iteration).name}: differs from the retrained end state")
    return problems


def _replay(out: Path, portable: bool) -> list[str]:
    """Resume the run folder ``out`` to its ``max_iters`` (in a pinned process for a portable run)."""
    if portable:
        from barc_bench.experiment import portable as pinning

        cmd = [sys.executable, "-c", _PINNED_RESUME, str(out)]
        res = subprocess.run(cmd, env=pinning.pinned_env(), capture_output=True, text=True)
        if res.returncode != 0:
            tail = (res.stderr.strip().splitlines() or ["no output"])[-1]
            return [f"the pinned retrain process failed (exit {res.returncode}): {tail}"]
        return []
    try:
        resume_into(out)
    except (checkpoint.CheckpointError, ValueError) as exc:  # a kept state of another run, or damaged
        return [f"the kept state before it does not resume this run: {exc}"]
    return []


def resume_into(out: str | Path) -> None:
    """Continue the run folder ``out`` (a config, rows and a checkpoint) to its stored budget."""
    from barc_bench.experiment.runner import Run

    trainer = Run(out, None, resume=True)
    try:
        trainer.run(progress=False, verbose=False)
    finally:
        trainer.close()


def _same_state(published: Path, fresh: Path, iteration: int) -> bool:
    """Whether the end states of ``iteration`` in two run folders hold the same values (clock readings aside)."""
    try:
        return same(load_state(published, iteration), load_state(fresh, iteration), ignore=_TIMING)
    except checkpoint.CheckpointError:
        return False


_TIMING = ("wall_time", "timings", "last_row")  # a state's clock readings (last_row: the log row, checked apart)


def sample_iterations(n_rows: int, k: int, seed: int) -> list[int]:
    """``k`` distinct outer iterations of ``n_rows`` drawn with ``seed`` (all of them when ``k >= n_rows``).
    One spliced iteration among ``n_rows`` escapes ``k`` draws with probability ``1 - k / n_rows``."""
    import numpy as np

    if k >= n_rows:
        return list(range(n_rows))
    return sorted(int(i) for i in np.random.default_rng(seed).choice(n_rows, size=k, replace=False))


# run by a process started with the portable settings: argv = the run folder to continue
_PINNED_RESUME = "import sys; from barc_bench.benchmark.retrain import resume_into; resume_into(sys.argv[1])"
