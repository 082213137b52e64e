"""Leaderboard result records: schema, validation and JSONL files (``leaderboard/results/<task name>.jsonl``).

One record is one evaluated run (one line, keys sorted). Files are append-only: :func:`append_record`
validates the record, then appends the whole line with a single ``write`` and ``fsync``; existing lines are
never rewritten. :func:`read_results` rejects a malformed line with the file name, line number and field.
When a file holds several records for the same (task, method, seed), the last line wins (:func:`latest`).

The record's fields and their checks are one schema, in :mod:`barc_bench.benchmark.record` (:class:`Record`,
:class:`AgentRecord`).
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any, NoReturn, cast

from barc_bench.benchmark.record import (
    EXTERNAL,
    EXTERNAL_FIELDS,
    FIELDS,
    SCHEMA,
    VERSION_KEYS,
    AgentRecord,
    AnyRecord,
    Record,
    ResultsError,
    is_agent_method,
)

__all__ = [
    # the schema (barc_bench.benchmark.record), re-exported
    "EXTERNAL",
    "EXTERNAL_FIELDS",
    "FIELDS",
    "SCHEMA",
    "VERSION_KEYS",
    "AgentRecord",
    "AnyRecord",
    "Record",
    "ResultsError",
    "is_agent_method",
    # validation and the results files
    "validate_record",
    "results_path",
    "encode",
    "read_results",
    "read_all",
    "latest",
    "append_record",
    "JOURNAL",
    "commit_files",
    "recover",
]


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


def validate_record(record: Any, where: str = "record") -> AnyRecord:
    """Return ``record`` if it follows the schema; else :class:`ResultsError` naming ``where`` and the field.
    Records with ``curriculum`` "external" are checked against :data:`EXTERNAL_FIELDS` instead of FIELDS."""
    if not isinstance(record, dict):
        raise ResultsError(f"{where}: a result record must be a JSON object, got {type(record).__name__}")
    if record.get("curriculum") == EXTERNAL:
        from barc_bench.spec import load_spec

        _check_fields(record, EXTERNAL_FIELDS, where)
        task = load_spec(record["task"])
        _check_evaluation(record, task, task, where)
        return cast(AgentRecord, record)  # checked field by field above
    _check_fields(record, FIELDS, where)
    if record["curriculum"] != record["method"].split("@")[0]:
        raise ResultsError(
            f"{where}: field 'method' {record['method']!r} does not start with the curriculum {record['curriculum']!r}"
        )
    _check_consistent(record, where)
    return cast(Record, record)  # checked field by field above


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


def encode(record: Mapping[str, Any]) -> bytes:
    """One JSON line, keys sorted, no NaN."""
    return (json.dumps(record, sort_keys=True, allow_nan=False, separators=(", ", ": ")) + "\n").encode()


def read_results(path: str | Path) -> list[AnyRecord]:
    """Every record of one results file, validated; blank lines are skipped. A record whose task is not the
    file's task (``<task name>.jsonl``) is rejected too."""
    from barc_bench.spec import load_spec

    path = Path(path)
    records: list[AnyRecord] = []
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
        valid = validate_record(record, where)
        if load_spec(valid["task"]).name != path.stem:
            raise ResultsError(f"{where}: field 'task' is {valid['task']!r}, but this file holds {path.stem}")
        records.append(valid)
    return records


def _reject_constant(name: str) -> NoReturn:
    raise ValueError(f"{name} is not allowed")


def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    keys = [k for k, _ in pairs]
    dup = sorted({k for k in keys if keys.count(k) > 1})
    if dup:
        raise ValueError(f"duplicate key {dup[0]!r}")
    return dict(pairs)


def read_all(results_dir: str | Path) -> dict[str, list[AnyRecord]]:
    """Records of every ``*.jsonl`` file in ``results_dir``, by task name (file stem), sorted by name."""
    results_dir = Path(results_dir)
    if not results_dir.is_dir():
        return {}
    return {p.stem: read_results(p) for p in sorted(results_dir.glob("*.jsonl"))}


def latest(records: Iterable[AnyRecord]) -> list[AnyRecord]:
    """One record per (task, method, seed): the last one in file order (the most recently appended)."""
    keep: dict[tuple[str, str, int], AnyRecord] = {}
    for r in records:
        keep[(r["task"], r["method"], r["seed"])] = r
    return [keep[k] for k in sorted(keep)]


def append_record(results_dir: str | Path, record: AnyRecord) -> Path:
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


# -- all-or-nothing replacement of a board's files (barc-bench submit) --------------------------------------
JOURNAL = ".submit-journal.json"  # in board/results: the files a submission is replacing, while it does
_STAGED = ".barc-bench-submit.tmp"


def commit_files(folder: Path, plan: dict[Path, bytes]) -> None:
    """Replace every file of ``plan`` with its new content, all or nothing under kills: each content is
    staged beside its file, then a journal naming them is written, then the staged files are renamed over
    theirs and the journal removed. :func:`recover` (run first by every submit and verify) finishes a
    journal a kill left, or drops staged files that never got one."""
    from barc_bench.experiment.checkpoint import atomic_write_bytes, atomic_write_json

    staged = {}
    for path, data in plan.items():
        tmp = path.with_name(f".{path.name}{_STAGED}")
        atomic_write_bytes(tmp, data)
        staged[str(path)] = str(tmp)
    atomic_write_json(folder / JOURNAL, {"replace": staged})
    recover(folder)


def recover(folder: Path) -> list[str]:
    """Finish the submission a kill interrupted in ``folder`` (a board's results folder): rename the staged
    files its journal names; without a journal, remove staged files (that submission wrote nothing).
    Returns the files it replaced."""
    journal = Path(folder) / JOURNAL
    done = []
    if journal.is_file():
        for target, tmp in json.loads(journal.read_text())["replace"].items():
            if Path(tmp).is_file():
                os.replace(tmp, target)
                done.append(target)
        journal.unlink()
    for stray in Path(folder).glob(f".*{_STAGED}"):
        stray.unlink()
    return done
