"""Publishing the runs of experiment jobs into a leaderboard folder: the one way records of a grid reach it
(``barc-bench reproduce``, ``studies/car/experiments.py publish``).

1. **Copy.** Every seed's run folder ``OUT/<job folder>/seed<k>`` is copied to ``BOARD/<dest>/<job
   folder>/seed<k>``: ``config.json`` and the log of a run in progress (for figures and tables); for a
   finished run also its first, solving and final policies and its chain of end states (:func:`publish_run`;
   never a checkpoint).
2. **Bind and evaluate once.** A finished run whose final policy has no record yet (same ``run_dir`` and
   policy hash) is bound to its training (:func:`barc_bench.benchmark.binding.bind`: its first, solving, final
   and some drawn iterations retrained from the states; a publish killed mid-binding goes on where it stopped),
   thinned to what re-checks need, and evaluated on the
   protocol into ``BOARD/results/<Task>.jsonl``. A run that fails the binding gets no record; one that keeps
   no states is evaluated, and the page marks it "checked by evaluation only". Publishing again adds nothing.
3. **Verify and page.** Every record of the results files the jobs' runs are in is verified (``barc-bench verify
   --update`` on those files; the other files' records and listings are left as they are, and the test suite
   re-derives a record of every row) and the leaderboard page ``BOARD/README.md`` is rebuilt.
"""

from __future__ import annotations

import hashlib
import json
import shutil
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

from barc_bench.benchmark.binding import PUBLISH_SAMPLE, bind, drop_progress, keep_for_rechecks
from barc_bench.benchmark.protocol import solved_threshold
from barc_bench.benchmark.record import Record, is_agent_record, run_record
from barc_bench.experiment.job import Job
from barc_bench.experiment.logrow import LogRow
from barc_bench.experiment.rundir import policy_path, published_iterations, read_config, read_log
from barc_bench.experiment.states import STATES, has_chain, state_path


def is_finished(run_dir: Path, rows: Sequence[LogRow] | None = None) -> bool:
    """Whether the run has spent its budget or stopped solved (the runner's own rule)."""
    from barc_bench.experiment.runconfig import stops  # imports torch: only when a run folder is read

    rows = read_log(run_dir, missing_ok=True, live=True) if rows is None else rows
    if not rows:
        return False
    run = read_config(run_dir)["run"]
    return stops(run, len(rows), rows[-1]["frames"], any(r["solved"] for r in rows))


def publish_runs(
    jobs: Iterable[Job],
    out: Path,
    board: Path,
    dest: str | Path,
    root: Path,
    say: Callable[[str], object] = print,
) -> list[Record]:
    """Steps 1 and 2 of the module docstring for the seeds of ``jobs`` trained under ``out``; records name their
    run folder relative to ``root`` (absolute outside it). Returns the new records."""
    from barc_bench.benchmark.results import read_all
    from barc_bench.benchmark.scoring import evaluate_run

    known = {
        (run_record(r)["run_dir"], r["policy_sha256"])
        for recs in read_all(board / "results").values()
        for r in recs
        if not is_agent_record(r)  # an outside agent's record has no run folder
    }
    new = []
    for job in jobs:
        for seed in job.seed_list():
            src = job.run_dir(out, seed)
            rows = read_log(src, missing_ok=True, live=True)
            if not rows:
                continue
            dst = job.run_dir(board / dest, seed)
            dst.mkdir(parents=True, exist_ok=True)
            if not is_finished(src, rows):
                shutil.copy2(src / "config.json", dst / "config.json")  # in progress: config and log only
                (dst / "log.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
                continue
            run_dir = dst.relative_to(root) if dst.is_relative_to(root) else dst
            final = policy_path(src, rows[-1]["iteration"])
            if (str(run_dir), hashlib.sha256(final.read_bytes()).hexdigest()) in known:
                continue  # on the board already (and its folder thinned)
            publish_run(src, dst, rows)
            if has_chain(dst, len(rows)):
                # resumable: a kill (publishing binds for hours) loses at most a retrain's last round
                problems, summary = bind(dst, PUBLISH_SAMPLE, require_portable=False, say=say, resume=True)
                if problems:
                    drop_progress(dst)
                    say(f"FAIL {run_dir}: not bound to its training, not evaluated: " + "; ".join(problems))
                    continue
                keep_for_rechecks(dst, summary)
            else:  # trained before runs kept their states, or carried without them: the page says so
                say(f"note {run_dir}: keeps no chain of end states to bind; its training is checked by evaluation only")
            rec = evaluate_run(run_dir, results_dir=board / "results")
            drop_progress(dst)
            say(f"evaluated {run_dir}: success {rec['success_rate']:.3f}, return {rec['mean_return']:.1f}")
            new.append(rec)
    return new


def publish(
    jobs: Iterable[Job],
    out: Path,
    board: Path,
    dest: str | Path,
    root: Path,
    verify: bool = True,
    say: Callable[[str], object] = print,
) -> int:
    """All three steps of the module docstring (``verify=False`` skips the verification); returns how many
    records do not verify (the page marks them unverified)."""
    from barc_bench.benchmark.page import write_leaderboard
    from barc_bench.benchmark.verify import verify as verify_records

    jobs = list(jobs)
    publish_runs(jobs, out, board, dest, root, say)
    files: list[str | Path] = list(results_files_of(jobs, board, dest, root))
    failed = verify_records(files, root=root, update=True, out=say) if verify and files else 0
    write_leaderboard(board / "results", board / "README.md")
    return failed


def results_files_of(jobs: Iterable[Job], board: Path, dest: str | Path, root: Path) -> list[Path]:
    """The results files of ``board`` holding a record of a run of ``jobs`` (published under ``board/dest``),
    whether this publish or an earlier, interrupted one wrote it (and any that does not parse)."""
    from barc_bench.benchmark.record import ResultsError
    from barc_bench.benchmark.results import read_results

    folders = {job.run_dir(board / dest, seed).parent.resolve() for job in jobs for seed in job.seed_list()}

    def ours(record: Record) -> bool:
        run_dir = Path(record["run_dir"])
        return (run_dir if run_dir.is_absolute() else root / run_dir).resolve().parent in folders

    files = []
    for path in sorted((board / "results").glob("*.jsonl")):
        try:
            records = read_results(path)
        except ResultsError:
            files.append(path)  # verify names what is wrong with it
            continue
        if any(not is_agent_record(r) and ours(run_record(r)) for r in records):
            files.append(path)
    return files


def publish_run(src: Path, dst: Path, rows: Sequence[LogRow] | None = None, states: bool = True) -> list[Path]:
    """Copy a finished run folder for publishing: ``config.json``, the log (``rows``, default the folder's own),
    the policies of :func:`published_iterations` and the chain of end states (``states/``, what binding the
    record to its training retrains from; :mod:`barc_bench.benchmark.binding` thins it once the record is on
    the board; ``states=False`` leaves them out); never the checkpoint. Returns the copied policy files."""
    src, dst = Path(src), Path(dst)
    rows = read_log(src) if rows is None else rows
    threshold = solved_threshold(read_config(src)["run"]["task"])
    (dst / "policies").mkdir(parents=True, exist_ok=True)
    shutil.copy2(src / "config.json", dst / "config.json")
    (dst / "log.jsonl").write_text("".join(json.dumps(r, sort_keys=True) + "\n" for r in rows))
    copied = []
    for it in published_iterations(rows, threshold):
        path = policy_path(src, it)
        shutil.copy2(path, dst / "policies" / path.name)
        copied.append(dst / "policies" / path.name)
    shutil.rmtree(dst / STATES, ignore_errors=True)  # a folder published before keeps no stale states
    if states and has_chain(src, len(rows)):
        (dst / STATES).mkdir()
        for it in range(len(rows)):
            shutil.copy2(state_path(src, it), state_path(dst, it))
    return copied
