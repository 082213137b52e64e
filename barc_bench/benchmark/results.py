"""Leaderboard result records: schema, validation and JSONL files (``leaderboard/results/<task name>.jsonl``).

One record is one evaluated run (one line, keys sorted). Files are append-only: :func:`append_record`
validates the record, then appends the whole line with a single ``write`` and ``fsync``; existing lines are
never rewritten. :func:`read_results` rejects a malformed line with the file name, line number and field.
When a file holds several records for the same (task, method, seed), the last line wins (:func:`latest`).

Record fields (schema ``barc-bench-result-v1``)::

    schema               "barc-bench-result-v1"
    task                 id of the task the policy was evaluated on (the leaderboard table it belongs to)
    train_task           id of the task the run trained on (differs for baseline variants: PlanarQuadDense)
    method               curriculum name (barc, random, none); "<curriculum>@<TrainTaskName>" when the run
                         trained on a baseline variant of ``task`` (``none@PlanarQuadDense`` = PPO + smoothed reward)
    curriculum           the run's curriculum (barc, random, none)
    seed                 the run's seed
    goal                 [theta_g, v_g] (car) or null (quad)
    success_rate         fraction of the protocol's test starts that reached the goal (deterministic policy)
    mean_return          mean undiscounted return over the test starts (of ``task``'s reward)
    n_test_starts        number of test starts
    solved               success_rate >= the protocol's solved threshold
    evaluated_iteration  outer iteration (0-based) whose policy was evaluated
    iterations_to_solve  outer iterations done when the run's log first reported solved (null: never)
    frames_to_solve      environment frames at that point (null: never)
    total_iterations     outer iterations in the run's log
    total_frames         environment frames in the run's log
    wall_time            seconds of training (the log's cumulative wall_time)
    budget               {max_iters, max_frames, stop_when_solved, ppo_iters, protocol}; protocol is true when
                         the run's budget is at least the task protocol's (max_outer_iters, max_frames)
    policy_sha256        hash of the evaluated policy file
    run_dir              the run folder as given to the evaluator
    versions             {barc_bench, torch, torchrl, mujoco, gymnasium, numpy}
    git_commit           commit of the source checkout ("-dirty" suffix: uncommitted changes; "unknown")
    machine              {platform, cpu_count, cpu_model}
    timestamp            UTC time of the evaluation, ISO 8601

Records of outside agents (``docs/agents.md``) have ``curriculum`` "external" and their own strict fields
(:data:`EXTERNAL_FIELDS`): the training fields the suite cannot know (train_task, evaluated_iteration,
iterations_to_solve, frames_to_solve, total_iterations, total_frames, wall_time, budget, run_dir) are absent,
``method`` is the agent's name (not a built-in curriculum), and an ``agent`` block says what was evaluated::

    agent                {format: "barc-bench-mlp-v1", policy_file: path (relative: from the repository root),
                          source: commit or URL of the method, declared: {frames: int, cpu_hours: number or null}}
                         (frames and CPU-hours are the submitter's declaration: the suite cannot re-derive them)
"""

from __future__ import annotations

import json
import math
import os
import re
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from barc_bench.curricula import CURRICULA

SCHEMA = "barc-bench-result-v1"
VERSION_KEYS = ("barc_bench", "torch", "torchrl", "mujoco", "gymnasium", "numpy")


class ResultsError(ValueError):
    """A result record or results file is malformed; the message names the file, line and field."""


def _int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _num(v: Any) -> bool:
    return (isinstance(v, int | float) and not isinstance(v, bool)) and math.isfinite(v)


def _nonneg_int(v: Any) -> bool:
    return _int(v) and v >= 0


def _opt(check: Callable[[Any], bool]) -> Callable[[Any], bool]:
    return lambda v: v is None or check(v)


def _str(v: Any) -> bool:
    return isinstance(v, str) and v != ""


def _goal(v: Any) -> bool:
    return v is None or (isinstance(v, list) and len(v) == 2 and all(_num(x) for x in v))


def _keys(required: dict[str, Callable[[Any], bool]]) -> Callable[[Any], bool]:
    return lambda v: isinstance(v, dict) and set(v) == set(required) and all(c(v[k]) for k, c in required.items())


def _task_id(v: Any) -> bool:
    from barc_bench.spec import load_spec

    try:
        return isinstance(v, str) and load_spec(v).id == v
    except KeyError:
        return False


# field -> (check, what a valid value looks like)
FIELDS: dict[str, tuple[Callable[[Any], bool], str]] = {
    "schema": (lambda v: v == SCHEMA, f"the string {SCHEMA!r}"),
    "task": (_task_id, "a registered task id such as 'barc_bench/Car-v0'"),
    "train_task": (_task_id, "a registered task id"),
    "method": (_str, "a non-empty string"),
    "curriculum": (lambda v: v in CURRICULA, f"one of {list(CURRICULA)}"),  # the curricula registry
    "seed": (_int, "an integer"),
    "goal": (_goal, "null or [theta_g, v_g] (finite numbers)"),
    "success_rate": (lambda v: _num(v) and 0 <= v <= 1, "a number in [0, 1]"),
    "mean_return": (_num, "a finite number"),
    "n_test_starts": (lambda v: _int(v) and v > 0, "a positive integer"),
    "solved": (lambda v: isinstance(v, bool), "true or false"),
    "evaluated_iteration": (_nonneg_int, "a non-negative integer"),
    "iterations_to_solve": (_opt(lambda v: _int(v) and v > 0), "null or a positive integer"),
    "frames_to_solve": (_opt(_nonneg_int), "null or a non-negative integer"),
    "total_iterations": (lambda v: _int(v) and v > 0, "a positive integer"),
    "total_frames": (_nonneg_int, "a non-negative integer"),
    "wall_time": (lambda v: _num(v) and v >= 0, "a non-negative number of seconds"),
    "budget": (
        _keys(
            {
                "max_iters": _nonneg_int,
                "max_frames": _nonneg_int,
                "stop_when_solved": lambda v: isinstance(v, bool),
                "ppo_iters": _opt(_nonneg_int),
                "protocol": lambda v: isinstance(v, bool),
            }
        ),
        "an object {max_iters, max_frames, stop_when_solved, ppo_iters, protocol}",
    ),
    "policy_sha256": (
        lambda v: isinstance(v, str) and len(v) == 64 and all(c in "0123456789abcdef" for c in v),
        "64 lowercase hex digits",
    ),
    "run_dir": (_str, "a non-empty string"),
    "versions": (_keys({k: _str for k in VERSION_KEYS}), f"an object of version strings {list(VERSION_KEYS)}"),
    "git_commit": (_str, "a commit hash, optionally with '-dirty', or 'unknown'"),
    "machine": (
        _keys({"platform": _str, "cpu_count": lambda v: _int(v) and v > 0, "cpu_model": _str}),
        "an object {platform, cpu_count, cpu_model}",
    ),
    "timestamp": (_str, "an ISO 8601 time string"),
}


EXTERNAL = "external"  # ``curriculum`` of an outside agent's record
_METHOD_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.+-]{0,63}")


def is_agent_method(v: Any) -> bool:
    """Whether ``v`` may name an outside agent: a short plain name, not a built-in curriculum."""
    return isinstance(v, str) and bool(_METHOD_NAME.fullmatch(v)) and v not in (*CURRICULA, EXTERNAL)


def _benchmark_task_id(v: Any) -> bool:
    from barc_bench.benchmark.protocol import benchmark_task
    from barc_bench.spec import load_spec

    return _task_id(v) and benchmark_task(load_spec(v)).id == v


def _agent_block(v: Any) -> bool:
    from barc_bench.rl.mlp_file import FORMAT

    declared = _keys({"frames": _nonneg_int, "cpu_hours": _opt(lambda h: _num(h) and h >= 0)})
    return _keys({"format": lambda f: f == FORMAT, "policy_file": _str, "source": _str, "declared": declared})(v)


_EXTERNAL_KEYS = (
    "schema",
    "task",
    "seed",
    "goal",
    "success_rate",
    "mean_return",
    "n_test_starts",
    "solved",
    "policy_sha256",
    "versions",
    "git_commit",
    "machine",
    "timestamp",
)
# an outside agent's record: the evaluation and provenance fields of FIELDS, its name and the agent block
EXTERNAL_FIELDS: dict[str, tuple[Callable[[Any], bool], str]] = {
    **{k: FIELDS[k] for k in _EXTERNAL_KEYS},
    "task": (_benchmark_task_id, "a registered task id that records are ranked on (not a baseline variant)"),
    "seed": (_nonneg_int, "a non-negative integer"),
    "method": (
        is_agent_method,
        f"the agent's name: letters, digits, '_.+-', at most 64, not a built-in curriculum ({', '.join(CURRICULA)})",
    ),
    "curriculum": (lambda v: v == EXTERNAL, repr(EXTERNAL)),
    "agent": (
        _agent_block,
        "an object {format: 'barc-bench-mlp-v1', policy_file, source, declared: {frames, cpu_hours}} "
        "(frames a non-negative integer, cpu_hours null or a non-negative number)",
    ),
}


def _check_fields(record: dict[str, Any], fields: dict[str, tuple[Callable[[Any], bool], str]], where: str) -> None:
    missing = [k for k in fields if k not in record]
    if missing:
        raise ResultsError(f"{where}: missing field {missing[0]!r}")
    unknown = sorted(set(record) - set(fields))
    if unknown:
        kind = "outside-agent records" if fields is EXTERNAL_FIELDS else f"schema {SCHEMA}"
        raise ResultsError(f"{where}: unknown field {unknown[0]!r} ({kind})")
    for key, (check, expected) in fields.items():
        if not check(record[key]):
            raise ResultsError(f"{where}: field {key!r} must be {expected}, got {record[key]!r}")


def validate_record(record: Any, where: str = "record") -> dict[str, Any]:
    """Return ``record`` if it follows the schema; else :class:`ResultsError` naming ``where`` and the field.
    Records with ``curriculum`` "external" are checked against :data:`EXTERNAL_FIELDS` instead of FIELDS."""
    if not isinstance(record, dict):
        raise ResultsError(f"{where}: a result record must be a JSON object, got {type(record).__name__}")
    if record.get("curriculum") == EXTERNAL:
        from barc_bench.spec import load_spec

        _check_fields(record, EXTERNAL_FIELDS, where)
        task = load_spec(record["task"])
        _check_evaluation(record, task, task, where)
        return record
    _check_fields(record, FIELDS, where)
    if record["curriculum"] != record["method"].split("@")[0]:
        raise ResultsError(
            f"{where}: field 'method' {record['method']!r} does not start with the curriculum {record['curriculum']!r}"
        )
    _check_consistent(record, where)
    return record


def _check_consistent(r: dict[str, Any], where: str) -> None:
    """What one field says must agree with the others and with the task's protocol."""
    from barc_bench.benchmark.protocol import benchmark_task, method_name
    from barc_bench.spec import load_spec

    def bad(field: str, why: str) -> ResultsError:
        return ResultsError(f"{where}: field {field!r} {why}")

    task, train = load_spec(r["task"]), load_spec(r["train_task"])
    if benchmark_task(train).id != task.id:
        raise bad(
            "task", f"is {r['task']!r}, but runs on {r['train_task']!r} are ranked on {benchmark_task(train).id!r}"
        )
    if r["method"] != method_name(r["curriculum"], train, task):
        raise bad(
            "method",
            f"is {r['method']!r}; a {r['curriculum']} run on {train.name} is "
            f"{method_name(r['curriculum'], train, task)!r}",
        )
    _check_evaluation(r, task, train, where)
    _check_training(r, task, where)


def _check_evaluation(r: dict[str, Any], task: Any, train: Any, where: str) -> None:
    """The goal of the seed (``train``'s protocol), the test-start count, the success fraction and solved."""
    from barc_bench.benchmark.protocol import protocol_count
    from barc_bench.spec import goal_for_seed

    def bad(field: str, why: str) -> ResultsError:
        return ResultsError(f"{where}: field {field!r} {why}")

    want_goal = goal_for_seed(train, r["seed"])
    if (want_goal is None) != (r["goal"] is None) or (
        want_goal is not None and [round(float(g), 12) for g in want_goal] != [round(g, 12) for g in r["goal"]]
    ):
        raise bad(
            "goal",
            f"is {r['goal']}, the protocol goal of seed {r['seed']} is "
            f"{None if want_goal is None else list(want_goal)}",
        )
    proto = task["protocol"]
    count = protocol_count(task, r["goal"])
    if r["n_test_starts"] != count:
        raise bad("n_test_starts", f"is {r['n_test_starts']}, the protocol of {task.name} has {count} test starts")
    if abs(r["success_rate"] * count - round(r["success_rate"] * count)) > 1e-9:
        raise bad("success_rate", f"{r['success_rate']} is not a fraction of {count} test starts")
    if r["solved"] != (r["success_rate"] >= proto["solved_threshold"]):
        raise bad(
            "solved", f"is {r['solved']} with success_rate {r['success_rate']} (threshold {proto['solved_threshold']})"
        )


def _check_training(r: dict[str, Any], task: Any, where: str) -> None:
    """The training fields of a built-in run's record: solve point, iterations, frames and budget."""

    def bad(field: str, why: str) -> ResultsError:
        return ResultsError(f"{where}: field {field!r} {why}")

    proto = task["protocol"]
    if (r["iterations_to_solve"] is None) != (r["frames_to_solve"] is None):
        raise bad("frames_to_solve", "and 'iterations_to_solve' must both be null or both be set")
    if r["iterations_to_solve"] is not None and r["iterations_to_solve"] > r["total_iterations"]:
        raise bad("iterations_to_solve", f"{r['iterations_to_solve']} exceeds total_iterations {r['total_iterations']}")
    if r["frames_to_solve"] is not None and r["frames_to_solve"] > r["total_frames"]:
        raise bad("frames_to_solve", f"{r['frames_to_solve']} exceeds total_frames {r['total_frames']}")
    if r["evaluated_iteration"] >= r["total_iterations"]:
        raise bad(
            "evaluated_iteration", f"{r['evaluated_iteration']} is not below total_iterations {r['total_iterations']}"
        )
    b = r["budget"]
    protocol = b["max_iters"] >= proto["max_outer_iters"] and b["max_frames"] >= proto["max_frames"]
    spent = (
        r["total_iterations"] >= b["max_iters"]
        or r["total_frames"] >= b["max_frames"]
        or (b["stop_when_solved"] and r["iterations_to_solve"] is not None)
    )
    # True needs a protocol budget; a protocol budget that the run spent must say True. An unfinished run at
    # a protocol budget may say either: earlier versions marked it True, evaluation now derives False.
    if (b["protocol"] and not protocol) or (not b["protocol"] and protocol and spent):
        raise bad(
            "budget",
            f"says protocol={b['protocol']}, but max_iters {b['max_iters']} / max_frames "
            f"{b['max_frames']} against the protocol's {proto['max_outer_iters']} / "
            f"{proto['max_frames']}, and the run "
            + ("spent its budget or stopped solved" if spent else "stopped before spending its budget"),
        )
    if r["total_iterations"] > b["max_iters"]:
        raise bad("total_iterations", f"{r['total_iterations']} exceeds the budget's max_iters {b['max_iters']}")


def results_path(results_dir: str | Path, task: str) -> Path:
    """``results_dir/<task name>.jsonl`` for a task id or name."""
    from barc_bench.spec import load_spec

    return Path(results_dir) / f"{load_spec(task).name}.jsonl"


def encode(record: dict[str, Any]) -> bytes:
    """One JSON line, keys sorted, no NaN."""
    return (json.dumps(record, sort_keys=True, allow_nan=False, separators=(", ", ": ")) + "\n").encode()


def read_results(path: str | Path) -> list[dict[str, Any]]:
    """Every record of one results file, validated; blank lines are skipped. A record whose task is not the
    file's task (``<task name>.jsonl``) is rejected too."""
    from barc_bench.spec import load_spec

    path = Path(path)
    records = []
    with open(path, "rb") as f:
        data = f.read()
    if data and not data.endswith(b"\n"):
        last = data.count(b"\n") + 1
        raise ResultsError(f"{path.name}:{last}: incomplete last line (no newline)")
    for lineno, raw in enumerate(data.split(b"\n")[:-1] if data else [], start=1):
        where = f"{path.name}:{lineno}"
        if not raw.strip():
            continue
        try:
            record = json.loads(raw.decode("utf-8"), parse_constant=_reject_constant, object_pairs_hook=_no_duplicates)
        except (UnicodeDecodeError, json.JSONDecodeError, ValueError) as exc:
            raise ResultsError(f"{where}: not a JSON object line ({exc})") from None
        validate_record(record, where)
        if load_spec(record["task"]).name != path.stem:
            raise ResultsError(f"{where}: field 'task' is {record['task']!r}, but this file holds {path.stem}")
        records.append(record)
    return records


def _reject_constant(name: str):
    raise ValueError(f"{name} is not allowed")


def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    keys = [k for k, _ in pairs]
    dup = sorted({k for k in keys if keys.count(k) > 1})
    if dup:
        raise ValueError(f"duplicate key {dup[0]!r}")
    return dict(pairs)


def read_all(results_dir: str | Path) -> dict[str, list[dict[str, Any]]]:
    """Records of every ``*.jsonl`` file in ``results_dir``, by task name (file stem), sorted by name."""
    results_dir = Path(results_dir)
    if not results_dir.is_dir():
        return {}
    return {p.stem: read_results(p) for p in sorted(results_dir.glob("*.jsonl"))}


def latest(records: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    """One record per (task, method, seed): the last one in file order (the most recently appended)."""
    keep: dict[tuple, dict[str, Any]] = {}
    for r in records:
        keep[(r["task"], r["method"], r["seed"])] = r
    return [keep[k] for k in sorted(keep)]


def append_record(results_dir: str | Path, record: dict[str, Any]) -> Path:
    """Validate ``record`` and the existing file, then append one line atomically; returns the file.

    Nothing is written when anything is invalid. The line goes out in one ``os.write`` on an ``O_APPEND``
    descriptor followed by ``fsync``, so a reader never sees part of a record next to other writers' lines.
    """
    validate_record(record)
    if Path(results_dir).exists() and not Path(results_dir).is_dir():
        raise ValueError(f"{results_dir} is a file; the results folder must be a folder of <task>.jsonl files")
    path = results_path(results_dir, record["task"])
    line = encode(record)
    if path.exists():
        read_results(path)  # refuse to append to a file that is already broken
    path.parent.mkdir(parents=True, exist_ok=True)
    created = not path.exists()
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        written = os.write(fd, line)
        if written != len(line):
            raise OSError(f"{path}: short write ({written} of {len(line)} bytes)")
        os.fsync(fd)
    finally:
        os.close(fd)
    if created:
        dfd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)
    return path
