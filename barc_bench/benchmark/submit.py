"""``barc-bench submit``: the one way records go onto the leaderboard (``docs/agents.md``).

Every record is checked first (:func:`submission_problems`): the protocol's seeds and budget, the board's
own rules (:func:`board_conflicts`: an outside method belongs to the source of its first record, a policy
file counts for one seed), a run folder published inside the board, and a record that verifies. Then all the
files it changes are replaced at once, all or nothing under kills
(:func:`barc_bench.benchmark.results.commit_files`).
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

from barc_bench.benchmark.agents import policy_file_path
from barc_bench.benchmark.binding import bind, keep_for_rechecks
from barc_bench.benchmark.record import AgentRecord, AnyRecord, is_agent_record, run_record
from barc_bench.benchmark.results import latest, read_results, validate_record

SUBMISSIONS = "submissions"  # board/submissions/<Task name>/<method>/seed<k>.npz: outside agents' policy files


def _inside(path: Path, folder: Path) -> bool:
    return path.resolve().is_relative_to(folder.resolve())


def submission_problems(record: AnyRecord, board: Path, root: Path) -> list[str]:
    """Why ``record`` may not go onto ``board`` (empty: it may): the protocol's budget (our runs: trained under at
    least the protocol's budget; outside agents: declared frames within its ``max_frames``), a run folder
    published inside the board (``barc-bench publish``), and a record that verifies."""
    from barc_bench.benchmark.verify import rederive, run_dir_of
    from barc_bench.spec import load_spec

    proto = load_spec(record["task"])["protocol"]
    problems = []
    if record["seed"] not in proto["seeds"]:
        problems.append(f"seed {record['seed']} is not one of {record['task']}'s protocol seeds {proto['seeds']}")
    problems += board_conflicts(record, board)
    if is_agent_record(record):
        from barc_bench.rl.mlp_file import file_sha256

        frames = record["agent"]["declared"]["frames"]
        if frames > proto["max_frames"]:
            problems.append(f"declares {frames:,} frames, more than the protocol's {proto['max_frames']:,}")
        dst = submission_path(record, board)
        steps = dst.relative_to(board / SUBMISSIONS).parts
        chain = [board / SUBMISSIONS / Path(*steps[:i]) for i in range(len(steps) + 1)]
        linked = [q for q in chain if q.is_symlink()]
        if linked:  # the copy would land wherever the link points
            problems.append(f"{linked[0]} is a symbolic link: a submission's copy stays inside {board / SUBMISSIONS}")
        elif dst.exists() and file_sha256(dst) != record["policy_sha256"]:
            problems.append(f"{dst} already holds another policy; submissions never overwrite (rename the method)")
    else:
        if not record["budget"]["protocol"]:
            problems.append(
                f"trained under a budget below the protocol's ({proto['max_outer_iters']} outer iterations, "
                f"{proto['max_frames']:,} frames) or stopped before spending it"
            )
        run_dir = run_dir_of(record, root)
        if not _inside(run_dir, board):
            problems.append(
                f"run folder {record['run_dir']} is outside {board}: `barc-bench publish` it into {board / 'runs'} "
                "and evaluate the published folder"
            )
    if not problems:
        problems += [f"does not verify: {p}" for p in rederive(record, root)[1]]
    return problems


def _policy_owner(record: AnyRecord) -> tuple[str, str, int | None]:
    """What one policy file may stand for: one (task, method, seed); on a goal-conditioned task (CarGoal) one
    agent serves every seed of its (task, method), so the seed is None there."""
    from barc_bench.spec import is_goal_conditioned, load_spec

    seed = None if is_goal_conditioned(load_spec(record["task"])) else record["seed"]
    return record["task"], record["method"], seed


def board_conflicts(record: AnyRecord, board: Path) -> list[str]:
    """Why the board's own records forbid ``record``: an outside method belongs to the source of its first
    record (only that source adds or supersedes its records), and a policy file counts once (the same bytes
    under another task, method or seed are refused)."""
    from barc_bench.benchmark.results import read_all

    problems = []
    mine = _policy_owner(record)
    for records in read_all(board / "results").values():
        for r in records:
            if r["policy_sha256"] == record["policy_sha256"] and _policy_owner(r) != mine:
                problems.append(
                    f"its policy file is already on the board as {r['task']} {r['method']} seed {r['seed']}: "
                    "a policy counts for one seed"
                )
            if is_agent_record(record) and is_agent_record(r) and r["method"] == record["method"]:
                owner = r["agent"]["source"]
                if owner != record["agent"]["source"]:
                    problems.append(
                        f"method {record['method']!r} belongs to the submitter of {owner} (its first record); "
                        "submit under another name"
                    )
    return list(dict.fromkeys(problems))


def submit(
    results: list[str | Path],
    board: str | Path = "leaderboard",
    root: Path | None = None,
    out: Callable[[str], object] = print,
    retrain_sample: int | None = None,
    sample_seed: int | None = None,
) -> int:
    """Append the latest record per (task, method, seed) of ``results`` (files or folders) to
    ``board/results``, each checked by :func:`submission_problems` first; an outside agent's policy file is
    copied to ``board/submissions/<Task>/<method>/seed<k>.npz`` and its record points there. All or nothing:
    one refused record appends none. A run folder or policy file inside ``root`` is recorded relative to it,
    so that any checkout verifies the record. The appended records are listed in ``verified.json``.

    A record of our curricula is bound to its training first (:func:`barc_bench.benchmark.binding.bind`: its
    first, solving and final iterations and then every other one (``retrain_sample`` None) or that many drawn
    with ``sample_seed`` (None: a fresh one), each retrained from its kept states); once it is on the board,
    its folder keeps only what re-checks need (:func:`~barc_bench.benchmark.binding.keep_for_rechecks`).
    Returns the number refused."""
    from barc_bench.benchmark.results import commit_files, encode, recover, results_path
    from barc_bench.benchmark.verify import VERIFIED_NAME, read_verified, record_digest, results_files

    board, root = Path(board), Path.cwd() if root is None else Path(root)
    if not (board / "results").is_dir():
        raise FileNotFoundError(f"{board / 'results'}: no such leaderboard results folder (pass --board)")
    recover(board / "results")
    records = [r for path in results_files(list(results)) for r in latest(read_results(path))]
    if not records:
        raise ValueError(f"no records in {', '.join(map(str, results))}")
    refused, todo = _refusals(records, board, root, out)
    bound: list[tuple[Path, dict[str, Any]]] = []
    if not refused:
        refused, bound = _bind_all(todo, board, root, retrain_sample, sample_seed, out)
    if refused:
        out(f"submit: nothing appended ({refused} record(s) refused)")
        return refused
    plan: dict[Path, bytes] = {}  # the new content of every file the submission changes
    known = read_verified(board / "results")
    for name, r in todo:
        if is_agent_record(r):
            r = _copy_policy(r, board, root)  # content-addressed: a copy left by a kill is the same bytes
        else:
            r = _relative(r, root)
        path = results_path(board / "results", r["task"])
        if path not in plan and path.is_file():
            read_results(path)  # never add to a file that is already broken
        current = plan.get(path, path.read_bytes() if path.is_file() else b"")
        if encode(r) in current.splitlines(keepends=True):
            out(f"same    {name}: already on the board")
            continue
        validate_record(r, f"record of {name}")
        plan[path] = current + (b"" if not current or current.endswith(b"\n") else b"\n") + encode(r)
        known[path.name] = sorted({*known.get(path.name, []), record_digest(r)})
        out(f"added   {name}: success {r['success_rate']:.3f} -> {path}")
    if plan:
        plan[board / "results" / VERIFIED_NAME] = (
            json.dumps({"records": known}, indent=2, sort_keys=True) + "\n"
        ).encode()
        commit_files(board / "results", plan)
    for run_dir, summary in bound:  # on the board now: keep what re-checks retrain (a kill here leaves more)
        kept = keep_for_rechecks(run_dir, summary)
        out(f"kept    {run_dir}: the end states of iterations {', '.join(str(i + 1) for i in kept)} for re-checks")
    return 0


def _refusals(
    records: list[AnyRecord], board: Path, root: Path, out: Callable[[str], object]
) -> tuple[int, list[tuple[str, AnyRecord]]]:
    """(refused, [(name, record) that may go on]) of :func:`submission_problems` and one policy file per seed
    within the submission."""
    from barc_bench.spec import load_spec

    refused, todo = 0, []
    seen: dict[str, AnyRecord] = {}
    for r in records:
        first = seen.setdefault(r["policy_sha256"], r)
        if _policy_owner(first) != _policy_owner(r):
            refused += 1
            out(
                f"refused {r['task']} {r['method']} {r['seed']}: the same policy file as "
                f"{first['task']} {first['method']} {first['seed']}"
            )
    for r in records:
        name = f"{load_spec(r['task']).name} {r['method']} seed {r['seed']}"
        problems = submission_problems(r, board, root)
        if problems:
            refused += 1
            out(f"refused {name}: " + "; ".join(problems))
        else:
            todo.append((name, r))
    return refused, todo


def _relative(record: AnyRecord, root: Path) -> AnyRecord:
    """A record of ours whose run folder lies inside ``root``, with ``run_dir`` relative to it (as the board
    keeps it, so that any checkout verifies it)."""
    if is_agent_record(record):
        return record
    ours = run_record(record)
    run_dir = Path(ours["run_dir"])
    if not (run_dir.is_absolute() and _inside(run_dir, root)):
        return ours
    return {**ours, "run_dir": str(run_dir.resolve().relative_to(root.resolve()))}


def _bind_all(
    todo: list[tuple[str, AnyRecord]],
    board: Path,
    root: Path,
    k: int | None,
    seed: int | None,
    out: Callable[[str], object],
) -> tuple[int, list[tuple[Path, dict[str, Any]]]]:
    """(refused, [(run folder, binding summary)]) of binding every record of ours in ``todo`` that is not on the
    board yet (:func:`~barc_bench.benchmark.binding.bind`)."""
    from barc_bench.benchmark.binding import is_bound
    from barc_bench.benchmark.results import encode, results_path
    from barc_bench.benchmark.verify import run_dir_of
    from barc_bench.experiment.states import has_chain

    refused, bound = 0, []
    for name, r in todo:
        if is_agent_record(r):
            continue  # an outside agent: nothing to retrain
        run_dir = run_dir_of(run_record(r), root)
        path = results_path(board / "results", r["task"])
        on_board = path.is_file() and encode(_relative(r, root)) in path.read_bytes().splitlines(True)
        if on_board and (is_bound(run_dir) or not has_chain(run_dir, r["total_iterations"])):
            continue  # bound when it went on, or on the board from before binding existed
        # new, or on the board with its chain still whole (a kill came before the thinning): bind it now
        problems, summary = bind(run_dir, k, seed, say=out)
        if problems:
            refused += 1
            out(f"refused {name}: not bound to its training: " + "; ".join(problems))
        else:
            bound.append((run_dir, summary))
    return refused, bound


def submission_path(record: AgentRecord, board: Path) -> Path:
    """Where an outside agent's policy file goes on the board: ``submissions/<Task>/<method>/seed<k>.npz``."""
    from barc_bench.spec import load_spec

    return board / SUBMISSIONS / load_spec(record["task"]).name / record["method"] / f"seed{record['seed']}.npz"


def _copy_policy(record: AgentRecord, board: Path, root: Path) -> AgentRecord:
    from barc_bench.rl.mlp_file import file_sha256

    src, dst = policy_file_path(record, root), submission_path(record, board)
    if not dst.exists():
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(src, dst)
    if file_sha256(dst) != record["policy_sha256"]:
        raise ValueError(f"{dst}: the copy's SHA-256 differs from the record's")
    field = dst.resolve().relative_to(root.resolve()) if _inside(dst, root) else dst.resolve()
    copied: AgentRecord = {**record, "agent": {**record["agent"], "policy_file": str(field)}}
    validate_record(copied, f"record of {dst}")
    return copied
