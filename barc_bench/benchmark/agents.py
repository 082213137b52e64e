"""Score any agent on the protocol (:func:`evaluate_agent`), record outside agents, and submit records to the
leaderboard (``barc-bench evaluate-agent``, ``barc-bench submit``); see ``docs/agents.md``.

:func:`evaluate_agent` runs exactly what ``barc-bench evaluate`` runs for our own runs: the task's test starts for
the seed's protocol goal (:func:`barc_bench.spec.goal_for_seed`), one deterministic rollout per start seeded
``seed + i`` (:func:`barc_bench.rl.rollouts.evaluate`), success = reached the goal before the episode ended,
return = the undiscounted sum of the task's reward, the mean exactly rounded (:func:`barc_bench.numerics.mean`).

An outside agent's record (:func:`build_agent_record`; schema in :mod:`barc_bench.benchmark.results`) needs a
``barc-bench-mlp-v1`` policy file (:mod:`barc_bench.rl.mlp_file`), so that ``barc-bench verify`` re-derives its
success and return bit for bit on any x86-64 CPU.
"""

from __future__ import annotations

import datetime as _dt
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, Literal, TypedDict, get_args

import numpy as np

from barc_bench.benchmark.record import EXTERNAL, EXTERNAL_FIELDS, AgentRecord, ResultsError, is_agent_method
from barc_bench.benchmark.results import validate_record

Policy = Callable[[np.ndarray], np.ndarray]
# the fields of a record that evaluate_agent derives (the rest are provenance or the submitter's declaration)
EvaluationField = Literal["task", "seed", "goal", "success_rate", "mean_return", "n_test_starts", "solved"]
EVALUATION_FIELDS: tuple[EvaluationField, ...] = get_args(EvaluationField)
# what rederive_agent compares: the name, the curriculum, the evaluation fields and the policy file's hash
_REDERIVED: tuple[Literal["method", "curriculum", EvaluationField, "policy_sha256"], ...] = (
    "method",
    "curriculum",
    *EVALUATION_FIELDS,
    "policy_sha256",
)


class Evaluation(TypedDict):
    """What :func:`evaluate_agent` returns: the record fields of :data:`EVALUATION_FIELDS` (their meaning:
    :class:`~barc_bench.benchmark.record.Record`)."""

    task: str
    seed: int
    goal: list[float] | None
    success_rate: float
    mean_return: float
    n_test_starts: int
    solved: bool


def _agent_task(task_id: str) -> Any:
    from barc_bench.benchmark.protocol import benchmark_task
    from barc_bench.spec import load_spec

    spec = load_spec(task_id)
    bench = benchmark_task(spec)
    if bench.id != spec.id:
        raise ValueError(f"{spec.id} is a training variant; agents are scored on the task it extends, {bench.id}")
    return spec


def evaluate_agent(policy: Policy | str | Path, task_id: str, seed: int) -> Evaluation:
    """Score ``policy`` on the protocol of ``task_id`` for protocol seed ``seed``.

    ``policy`` maps a batch of observations (N, obs_dim) to actions (N, act_dim), numpy, deterministically; or it
    is the path of a ``barc-bench-mlp-v1`` file. Returns the record's evaluation fields (:data:`EVALUATION_FIELDS`):
    ``task``, ``seed``, ``goal`` (the seed's protocol goal; None for the quad), ``success_rate``,
    ``mean_return``, ``n_test_starts`` and ``solved``. Numbers are CPU-independent when the policy is (as
    :class:`~barc_bench.rl.mlp_file.MlpPolicy` is)."""
    from barc_bench import numerics
    from barc_bench.benchmark.protocol import protocol_starts
    from barc_bench.envs.core import task_class
    from barc_bench.rl.mlp_file import MlpPolicy, load_mlp
    from barc_bench.rl.rollouts import evaluate
    from barc_bench.spec import goal_for_seed, is_solved

    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer (a protocol seed), got {seed!r}")
    spec = _agent_task(task_id)
    policy = load_mlp(policy) if isinstance(policy, str | Path) else policy
    if not callable(policy):
        raise TypeError(f"policy must be a callable obs -> action or a policy file path, got {type(policy).__name__}")
    goal = goal_for_seed(spec, seed)
    starts, obs_dim = protocol_starts(spec, goal)
    act_dim = int(task_class(spec)(spec, goal=goal).action_space.shape[0])
    if isinstance(policy, MlpPolicy) and (policy.obs_dim, policy.act_dim) != (obs_dim, act_dim):
        raise ValueError(
            f"policy maps {policy.obs_dim} observations to {policy.act_dim} actions, {spec.id} has "
            f"{obs_dim} observations and {act_dim} actions"
        )

    def act(obs: np.ndarray) -> np.ndarray:
        raw = np.asarray(policy(obs))
        if raw.dtype.kind not in "fiu":  # strings, complex numbers, objects: not actions
            raise ValueError(f"policy returned actions of dtype {raw.dtype}; they must be real numbers")
        out = raw.astype(np.float64)
        if out.shape != (len(obs), act_dim):
            raise ValueError(
                f"policy returned actions of shape {out.shape} for {len(obs)} observations; it must map "
                f"(N, {obs_dim}) observations to (N, {act_dim}) actions"
            )
        if not np.isfinite(out).all():
            raise ValueError("policy returned NaN or infinite actions")
        return out

    ev = evaluate(act, spec, starts, goal=goal, seed=seed)
    return {
        "task": spec.id,
        "seed": seed,
        "goal": None if goal is None else [float(g) for g in goal],
        "success_rate": ev.success_rate,
        "mean_return": numerics.mean(ev.returns),
        "n_test_starts": int(len(starts)),
        "solved": bool(is_solved(spec, ev.success_rate)),
    }


def build_agent_record(
    policy_file: str | Path,
    task_id: str,
    seed: int,
    method: str,
    source: str,
    frames: int,
    cpu_hours: float | None = None,
) -> AgentRecord:
    """Evaluate a ``barc-bench-mlp-v1`` file and return its validated outside-agent record (nothing written).

    ``frames`` (environment frames of training) and ``cpu_hours`` are the submitter's declaration, recorded as
    such under ``agent.declared``; ``source`` is a commit or URL of the method."""
    from barc_bench.benchmark.scoring import machine, versions
    from barc_bench.experiment.rundir import git_commit
    from barc_bench.rl.mlp_file import FORMAT, file_sha256, load_mlp

    if not is_agent_method(method):
        raise ValueError(f"method {method!r}: {EXTERNAL_FIELDS['method'][1]}")
    if not isinstance(frames, int) or isinstance(frames, bool) or not 0 <= frames <= 10**12:
        raise ValueError(f"declared frames must be an integer in [0, 10^12], got {frames!r}")
    if cpu_hours is not None and not (isinstance(cpu_hours, int | float) and 0 <= cpu_hours <= 10**6):
        raise ValueError(f"declared CPU-hours must be in [0, 10^6], got {cpu_hours!r}")
    if cpu_hours is not None and not (np.isfinite(cpu_hours) and cpu_hours >= 0):
        raise ValueError(f"declared CPU-hours must be a non-negative number, got {cpu_hours!r}")
    policy = load_mlp(policy_file)
    record: AgentRecord = {
        "schema": "barc-bench-result-v1",
        "curriculum": EXTERNAL,
        "method": method,
        **evaluate_agent(policy, task_id, seed),
        "policy_sha256": file_sha256(policy_file),
        "agent": {
            "format": FORMAT,
            "policy_file": str(policy_file),
            "source": source,
            "declared": {"frames": frames, "cpu_hours": None if cpu_hours is None else float(cpu_hours)},
        },
        "versions": versions(),
        "git_commit": git_commit(),
        "machine": machine(),
        "timestamp": _dt.datetime.now(_dt.UTC).replace(microsecond=0).isoformat(),
    }
    validate_record(record, f"record of {policy_file}")
    return record


def evaluate_agent_file(
    policy_file: str | Path,
    task_id: str,
    seed: int,
    method: str,
    source: str,
    frames: int,
    cpu_hours: float | None = None,
    results_dir: str | Path | None = None,
) -> tuple[AgentRecord, Path]:
    """:func:`build_agent_record` appended to ``results_dir`` (default ``./results``); (record, results file)."""
    from barc_bench.benchmark.results import append_record
    from barc_bench.benchmark.scoring import refuse_board, user_results_dir

    folder = refuse_board(user_results_dir() if results_dir is None else results_dir)
    record = build_agent_record(policy_file, task_id, seed, method, source, frames, cpu_hours)
    return record, append_record(folder, record)


def policy_file_path(record: AgentRecord, root: Path) -> Path:
    """The record's policy file; a relative ``agent.policy_file`` starts from ``root``."""
    path = Path(record["agent"]["policy_file"])
    return path if path.is_absolute() else root / path


def rederive_agent(record: AgentRecord, root: Path) -> tuple[AgentRecord | None, list[str], Sequence[str]]:
    """(fresh record or None, problems, keys that differ) of an outside agent's record, as
    :func:`barc_bench.benchmark.verify.rederive` for ours: the file's hash, then a fresh evaluation compared
    field by field (success and return exactly)."""
    from barc_bench.rl.mlp_file import file_sha256

    path = policy_file_path(record, root)
    if not path.is_file():
        return None, [f"policy file {path} is missing"], []
    digest = file_sha256(path)
    if digest != record["policy_sha256"]:
        why = f"policy file {path} has SHA-256 {digest[:12]}..., the record says {record['policy_sha256'][:12]}..."
        return None, [why], []
    agent = record["agent"]
    try:
        fresh = build_agent_record(
            path, record["task"], record["seed"], record["method"], agent["source"], **agent["declared"]
        )
    except (ResultsError, ValueError) as exc:
        return None, [f"re-evaluation failed: {exc}"], []
    fresh["agent"] = dict(agent)
    keys = [k for k in _REDERIVED if record[k] != fresh[k]]
    return fresh, [f"{key}: recorded {record[key]!r}, re-derived {fresh[key]!r}" for key in keys], keys
