"""``barc-bench verify``: re-derive every leaderboard record from its run folder and policy file.

For every record of the given results files (or folders of them): the file must pass strict validation (the
schema and the cross-field rules of :func:`barc_bench.benchmark.results.validate_record`, with its line number); the
policy ``RUN_DIR/policies/iter_NNNN.pt`` must exist with the recorded SHA-256; and a fresh evaluation
(:func:`barc_bench.benchmark.scoring.build_record`) must give the same value for every field that can be derived:
the task, method, seed and goal, the success rate and number of test starts, the mean return (exactly: the
protocol's evaluation gives the same bits on every x86-64 CPU, :mod:`barc_bench.rl.exact`),
solved, iterations and frames to solve, the run's iterations, frames and budget. Provenance fields
(versions, commit, machine, timestamp, run_dir) and the log's wall time are not re-derived. A record followed
by a later one of the same (task, method, seed) is skipped: the page shows only the latest, and an earlier
record of a run that trained on has a log that grew since. An outside agent's record (``curriculum``
"external") is re-derived from its ``agent.policy_file`` instead (:func:`barc_bench.benchmark.agents.rederive_agent`).

``--update`` writes ``verified.json`` beside each results file: the SHA-256 of every record line that
verified. The leaderboard page marks a (task, method) row *unverified* unless all its records are listed
there; editing a record changes its line and so drops it from the list.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, Literal, get_args

from barc_bench.benchmark.record import AnyRecord, Record, ResultsError, is_agent_record
from barc_bench.benchmark.results import encode, read_results

# the fields a fresh evaluation re-derives (a Literal, so that they index a Record)
DerivedField = Literal[
    "task",
    "train_task",
    "method",
    "curriculum",
    "seed",
    "goal",
    "success_rate",
    "n_test_starts",
    "solved",
    "evaluated_iteration",
    "iterations_to_solve",
    "frames_to_solve",
    "total_iterations",
    "total_frames",
    "budget",
    "policy_sha256",
    "mean_return",
]
DERIVED: tuple[DerivedField, ...] = get_args(DerivedField)
VERIFIED_NAME = "verified.json"


def record_digest(record: Mapping[str, Any]) -> str:
    """SHA-256 of the record's canonical line (what ``verified.json`` lists)."""
    return hashlib.sha256(encode(record)).hexdigest()


def results_files(paths: list[str | Path]) -> list[Path]:
    files: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            files += sorted(p.glob("*.jsonl"))
        elif p.is_file():
            files.append(p)
        else:
            raise FileNotFoundError(f"{p}: no such results file or folder")
    return files


# What a new evaluation of the same policy may change (``--rederive``); every other field is fixed by the run
# folder, the policy file and the protocol, so a difference there is an edit, never a re-derivation.
EVALUATED = ("success_rate", "mean_return", "solved", "iterations_to_solve", "frames_to_solve")


def run_dir_of(record: Record, root: Path) -> Path:
    """The record's run folder; a relative ``run_dir`` starts from ``root``."""
    run_dir = Path(record["run_dir"])
    return run_dir if run_dir.is_absolute() else root / run_dir


def rederive(record: AnyRecord, root: Path) -> tuple[AnyRecord | None, list[str], Sequence[str]]:
    """(fresh record or None, problems, keys that differ) of one record; ``root`` resolves a relative
    ``run_dir``. The fresh record keeps the recorded ``run_dir`` string."""
    from barc_bench.benchmark.scoring import build_record
    from barc_bench.experiment.rundir import EvaluationError, policy_file

    if is_agent_record(record):  # an outside agent: its policy file, no run folder
        from barc_bench.benchmark.agents import rederive_agent

        return rederive_agent(record, root)
    run_dir = run_dir_of(record, root)
    policy = policy_file(run_dir, record["evaluated_iteration"])
    problem = hash_problem(policy, record["policy_sha256"])
    if problem:
        return None, [problem], []
    try:
        fresh = build_record(run_dir, record["evaluated_iteration"])
    except (EvaluationError, ResultsError, ValueError) as exc:
        return None, [f"re-evaluation failed: {exc}"], []
    fresh["run_dir"] = record["run_dir"]
    keys = [key for key in DERIVED if record[key] != fresh[key]]
    return fresh, [f"{key}: recorded {record[key]!r}, re-derived {fresh[key]!r}" for key in keys], keys


def latest_lines(records: Sequence[AnyRecord]) -> set[int]:
    """The indices of the records the page shows: the last of each (task, method, seed); an earlier one is
    superseded."""
    return set({(r["task"], r["method"], r["seed"]): i for i, r in enumerate(records)}.values())


def hash_problem(policy: Path, sha256: str) -> str | None:
    """Why the policy file ``policy`` is not the one a record names by ``sha256`` (None: it is)."""
    if not policy.is_file():
        return f"policy file {policy} is missing"
    digest = hashlib.sha256(policy.read_bytes()).hexdigest()
    if digest != sha256:
        return f"policy file {policy} has SHA-256 {digest[:12]}..., the record says {sha256[:12]}..."
    return None


def file_problems(record: AnyRecord, root: Path) -> list[str]:
    """What a record's files contradict without evaluating anything: its policy file's SHA-256 and, for a run of
    ours, the run's length in iterations and frames as its log has them (``--per-row``'s check of the records
    it does not re-evaluate)."""
    from barc_bench.experiment.rundir import EvaluationError, policy_file, read_log

    if is_agent_record(record):
        from barc_bench.benchmark.agents import policy_file_path

        problem = hash_problem(policy_file_path(record, root), record["policy_sha256"])
        return [problem] if problem else []
    run_dir = run_dir_of(record, root)
    problem = hash_problem(policy_file(run_dir, record["evaluated_iteration"]), record["policy_sha256"])
    if problem:
        return [problem]
    try:
        rows = read_log(run_dir)
    except EvaluationError as exc:
        return [str(exc)]
    problems = []
    if record["total_iterations"] != len(rows):
        problems.append(f"total_iterations: recorded {record['total_iterations']!r}, the log has {len(rows)}")
    if record["total_frames"] != int(rows[-1]["frames"]):
        problems.append(f"total_frames: recorded {record['total_frames']!r}, the log has {int(rows[-1]['frames'])}")
    return problems


def _sample_problems(run_dir: Path, k: int, seed: int | None, record: Record) -> tuple[list[str], bool]:
    """(problems, bound) of retraining ``k`` of the outer iterations a record's run folder can retrain alone
    (:func:`~barc_bench.benchmark.retrain.checkable_iterations`: all of them in a folder fresh from training,
    those its binding kept for re-checks in a board's folder), drawn with ``seed``; not bound when the folder
    keeps no end states and was never bound."""
    from barc_bench.benchmark.binding import is_bound
    from barc_bench.benchmark.retrain import checkable_iterations, iteration_problems, sample_iterations
    from barc_bench.experiment.states import kept_iterations

    if not kept_iterations(run_dir) and not is_bound(run_dir):
        return [], False
    able = checkable_iterations(run_dir, record["total_iterations"])
    draw = [able[i] for i in sample_iterations(len(able), k, (seed or 0) + record["seed"])]
    return [f"iteration {i + 1}: {p}" for i in draw for p in iteration_problems(run_dir, i)], True


def _training_problems(
    record: Record,
    root: Path,
    retrain: int,
    retrain_sample: int,
    sample_seed: int | None,
    name: str,
    out: Callable[[str], object],
) -> list[str]:
    """Problems of retraining a record's first ``retrain`` iterations, then ``retrain_sample`` drawn ones."""
    problems = []
    if retrain:
        from barc_bench.benchmark.retrain import retrain_problems

        problems = [f"retrain: {p}" for p in retrain_problems(run_dir_of(record, root), retrain)]
    if not problems and retrain_sample:
        problems, bound = _sample_problems(run_dir_of(record, root), retrain_sample, sample_seed, record)
        if not bound:
            out(f"eval {name}: checked by evaluation only (its run keeps no per-iteration states)")
    return problems


def _drawn_records(
    paths: list[str | Path], root: Path, n: int, seed: int, out: Callable[[str], object]
) -> set[tuple[Path, int]]:
    """(results file, line number) of ``n`` latest records of ours drawn with ``seed`` among those whose run
    folders were bound to their training."""
    import numpy as np

    from barc_bench.benchmark.binding import is_bound

    if n < 1:
        raise ValueError(f"--records takes a number of records >= 1, got {n}")
    pool = []
    for path in results_files(paths):
        records = read_results(path)
        current = latest_lines(records)
        for i, r in enumerate(records):
            if i in current and not is_agent_record(r) and is_bound(run_dir_of(r, root)):
                pool.append((path, i + 1))
    take = sorted(np.random.default_rng(seed).permutation(len(pool))[:n].tolist())
    out(f"re-checking {len(take)} of the {len(pool)} records bound to their training")
    return {pool[i] for i in take}


def _per_row_records(
    paths: list[str | Path], k: int, seed: int, out: Callable[[str], object], n_rows: int | None = None
) -> set[tuple[Path, int]]:
    """(results file, line number) of ``k`` latest records per (task, method) row of each results file, drawn
    with ``seed``: every row of the page is re-evaluated in a time that grows with the rows, not the seeds.
    With ``n_rows``, only that many rows, drawn with ``seed`` too, are re-evaluated at all: a fixed time
    whatever the board's size, every row re-evaluated in turn as the seed changes (the test suite's, by date)."""
    import numpy as np

    if k < 1:
        raise ValueError(f"--per-row takes a number of records >= 1, got {k}")
    if n_rows is not None and n_rows < 1:
        raise ValueError(f"--rows takes a number of rows >= 1, got {n_rows}")
    rng = np.random.default_rng(seed)
    rows: list[list[tuple[Path, int]]] = []  # each file's rows in (task, method) order, the files in turn
    n_latest = 0
    for path in results_files(paths):
        try:
            records = read_results(path)
        except ResultsError:
            continue  # the main loop reports it
        of_file: dict[tuple[str, str], list[tuple[Path, int]]] = {}
        for i in sorted(latest_lines(records)):
            of_file.setdefault((records[i]["task"], records[i]["method"]), []).append((path, i + 1))
            n_latest += 1
        rows += [of_file[key] for key in sorted(of_file)]
    drawn = rows  # the row draw first, so that K does not change which rows a seed picks
    if n_rows is not None:
        drawn = [rows[j] for j in sorted(rng.permutation(len(rows))[:n_rows].tolist())]
    chosen: set[tuple[Path, int]] = set()
    for lines in drawn:
        chosen.update(lines[j] for j in sorted(rng.permutation(len(lines))[:k].tolist()))
    which = (
        f"{k} per row of {len(rows)} rows" if n_rows is None else f"{k} per row of {len(drawn)} of the {len(rows)} rows"
    )
    out(
        f"re-evaluating {len(chosen)} of the {n_latest} latest records ({which}, drawn with seed {seed}); the "
        "others' policy files and logs are checked against them"
    )
    return chosen


def verify(
    paths: list[str | Path],
    root: Path | None = None,
    update: bool = False,
    out: Callable[[str], object] = print,
    rederive_records: bool = False,
    retrain: int = 0,
    retrain_sample: int = 0,
    sample_seed: int | None = None,
    records_sample: int | None = None,
    per_row: int | None = None,
    rows_sample: int | None = None,
) -> int:
    """Verify every record of ``paths``; prints one line per record; returns the number that failed (a file
    that does not parse counts as one failure).

    With ``rederive_records``, a record whose only differences are in :data:`EVALUATED` (an evaluation made by
    an earlier version of the protocol's numerics) gets its fresh record appended to the same file, which
    supersedes it; the old line stays as history. Anything else that differs still fails.

    With ``retrain`` > 0, every record that verifies also has the first ``retrain`` outer iterations of its run
    re-trained from its config and compared (:mod:`barc_bench.benchmark.retrain`).

    With ``retrain_sample`` > 0, every record of ours that verifies has that many of its outer iterations,
    drawn with ``sample_seed`` (None: a fresh one, printed), each retrained alone from the kept state before it
    (:func:`~barc_bench.benchmark.retrain.iteration_problems`). One spliced iteration among n escapes k draws
    with probability 1 - k / n. A run without kept states cannot be bound this way: it is reported as
    checked by evaluation only, not as a failure.

    With ``records_sample`` N, only N records are verified at all, drawn with ``sample_seed`` among the latest
    records of ours bound to their training (a rotating re-check of the board within a fixed time:
    CI's, with a seed from the date).

    With ``per_row`` K, K latest records of each (task, method) row of each results file, drawn with
    ``sample_seed``, are re-derived in full; every other latest record has only its files checked
    (:func:`file_problems`: the policy file's hash, the log's iterations and frames): a check of a whole board
    whose cost follows its rows, not its seeds. With ``rows_sample`` N as well, only N rows drawn with
    ``sample_seed`` are re-derived, so the cost is fixed (the test suite's check of the committed board, drawn
    by date, so that every row comes round)."""
    from barc_bench.benchmark.results import recover

    if records_sample is not None and per_row is not None:
        raise ValueError("--records and --per-row are two ways to draw; give one")
    if rows_sample is not None and per_row is None:
        raise ValueError("--rows draws the rows of --per-row; give --per-row too")
    if update and (records_sample is not None or per_row is not None):
        raise ValueError("--update lists what a whole verification found; it does not go with --records or --per-row")
    root = Path.cwd() if root is None else root
    failed = 0
    if (retrain_sample or per_row) and sample_seed is None:
        sample_seed = int.from_bytes(__import__("os").urandom(4), "little")
        out(f"sample seed {sample_seed} (pass --sample-seed {sample_seed} to draw the same ones again)")
    for folder in {Path(p).parent for p in results_files(paths)}:
        for done in recover(folder):  # a submission a kill interrupted: finished first
            out(f"recovered {done} (an interrupted submission)")
    chosen = None if records_sample is None else _drawn_records(paths, root, records_sample, sample_seed or 0, out)
    re_evaluated = None if per_row is None else _per_row_records(paths, per_row, sample_seed or 0, out, rows_sample)
    check = _RecordCheck(root, retrain, retrain_sample, sample_seed, rederive_records, out)
    for path in results_files(paths):
        try:
            records = read_results(path)
        except ResultsError as exc:
            out(f"FAIL {exc}")
            failed += 1
            continue
        good = []
        current = latest_lines(records)
        for lineno, record in enumerate(records, start=1):
            name = f"{path.name} record {lineno} ({record['method']}, seed {record['seed']})"
            if chosen is not None and (path, lineno) not in chosen:
                continue
            if lineno - 1 not in current:
                out(f"skip {name}: superseded by a later record of the same task, method and seed")
                continue
            files_only = re_evaluated is not None and (path, lineno) not in re_evaluated
            digest = check.files(record, name) if files_only else check.record(record, name, path)
            if digest is None:
                failed += 1
            else:
                good.append(digest)
        if update:
            listing = path.parent / VERIFIED_NAME
            known = read_verified(path.parent)
            known[path.name] = sorted(set(good))
            from barc_bench.experiment.checkpoint import atomic_write_json

            atomic_write_json(listing, {"records": known})
    return failed


class _RecordCheck:
    """One record's check within :func:`verify`; each method prints its line and returns the digest of the
    record that verified (None: it failed)."""

    def __init__(
        self,
        root: Path,
        retrain: int,
        retrain_sample: int,
        sample_seed: int | None,
        rederive_records: bool,
        out: Callable[[str], object],
    ) -> None:
        self.root, self.retrain, self.retrain_sample = root, retrain, retrain_sample
        self.sample_seed, self.rederive_records, self.out = sample_seed, rederive_records, out

    def files(self, record: AnyRecord, name: str) -> str | None:
        """Its files only (``per_row``'s records not drawn)."""
        problems = file_problems(record, self.root)
        if problems:
            self.out(f"FAIL {name}: " + "; ".join(problems))
            return None
        self.out(f"file {name}: its policy file and log match (not re-evaluated)")
        return record_digest(record)

    def record(self, record: AnyRecord, name: str, path: Path) -> str | None:
        """Re-derived in full (then retrained as asked); with ``rederive_records`` a record that differs only in
        its evaluated fields gets its fresh record appended to ``path``'s folder."""
        from barc_bench.benchmark.results import append_record

        fresh, problems, keys = rederive(record, self.root)
        if not problems and (self.retrain or self.retrain_sample) and not is_agent_record(record):
            problems = _training_problems(
                record, self.root, self.retrain, self.retrain_sample, self.sample_seed, name, self.out
            )
            keys = ["retrain"] if problems else []
        if problems and self.rederive_records and fresh is not None and set(keys) <= set(EVALUATED):
            append_record(path.parent, fresh)
            self.out(f"new  {name}: re-derived and appended: " + "; ".join(problems))
            return record_digest(fresh)
        if problems:
            self.out(f"FAIL {name}: " + "; ".join(problems))
            return None
        self.out(f"ok   {name}: success {record['success_rate']:.3f}")
        return record_digest(record)


def read_verified(results_dir: Path) -> dict[str, list[str]]:
    """``verified.json`` of a results folder: results file name -> digests of verified records."""
    path = Path(results_dir) / VERIFIED_NAME
    if not path.is_file():
        return {}
    try:
        data = json.loads(path.read_text())["records"]
        if not isinstance(data, dict) or not all(isinstance(v, list) for v in data.values()):
            raise TypeError("records must map file names to lists")
    except (json.JSONDecodeError, KeyError, TypeError) as exc:
        raise ResultsError(f"{path}: malformed verification list ({exc})") from None
    return data
