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

import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import torch

from barc_bench.experiment import checkpoint
from barc_bench.experiment.rundir import EvaluationError, policy_path, read_config, read_log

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


def retrain_problems(run_dir: str | Path, iterations: int = 1) -> list[str]:
    """Problems of re-running the first ``iterations`` outer iterations of ``run_dir`` (empty when every log
    row, timing aside, and every policy of those iterations comes out the same)."""
    from barc_bench.experiment.runner import CHANGEABLE, strip_timing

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
    changed = sorted({k for c in cfg.get("changes", []) for k in c.get("changed", {}) if k not in CHANGEABLE})
    if changed:
        return [f"{run_dir}: settings changed during the run ({', '.join(changed)}): its config cannot replay it"]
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
