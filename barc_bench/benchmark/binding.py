"""Binding a record of our curricula to its training before it goes on the board.

Training is bit-identical run after run (and, for ``--portable`` runs, on any x86-64 CPU with AVX2 and FMA), so
every outer iteration of a run follows from the end state of the one before. A run folder fresh from
training keeps the whole chain of those states (``states/``). :func:`bind` retrains, each alone from the state
before it (:func:`~barc_bench.benchmark.retrain.iteration_problems`):

- the **fixed points**: the first iteration (from the config), the first one logged as solving and the final
  one (the record's). A policy relabelled to another seed, a solved policy transplanted into a fresh run, a
  final policy swapped in and a log whose frames were edited all fail at one of them;
- the other iterations: all of them (``submit``'s default: a splice anywhere fails), or ``k`` **drawn** with a
  fresh seed. A run spliced from two trainings (trained on from an edited state at iteration ``j``) fails
  only at ``j``; when ``j`` is none of the fixed points, it escapes the draw with probability
  :func:`escape_odds` ``= 1 - k / m``, ``m`` the number of other iterations. The studies' own ``publish``
  draws :data:`PUBLISH_SAMPLE` (retraining whole reference studies would cost what training them did).

A binding that may be killed (``resume=True``, the studies' ``publish``, which binds for hours) keeps its
progress in ``.binding/`` inside the run folder: the draw, the iterations already matched and the retrain in
progress. Called again on the same folder (same config, log, states and policies), it keeps the draw, skips the
matched iterations and goes on with the retrain from its last checkpoint; :func:`drop_progress` removes the
folder once the record is written.

The folder then keeps only what later re-checks need (:func:`keep_for_rechecks`): the states before the
solving and the final iteration and around one drawn iteration, with the ``old_starts`` buffer stored once
(:func:`barc_bench.experiment.states.thin`), and ``states/binding.json``, what was checked. ``barc-bench verify
--retrain-sample`` and CI's rotating re-check retrain those iterations again on any CPU.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from barc_bench.experiment.logrow import LogRow
from barc_bench.experiment.rundir import published_iterations, read_config, read_log
from barc_bench.experiment.states import STATES, has_chain, thin

PROGRESS = ".binding"  # in the run folder while a resumable binding runs (module docstring)
BINDING = "binding.json"  # states/binding.json: what the binding retrained and what the folder keeps for re-checks
PUBLISH_SAMPLE = 3  # iterations the studies' ``publish`` draws besides the fixed points (``submit``: all of them)


def fixed_points(rows: Sequence[LogRow], threshold: float) -> list[int]:
    """The iterations every binding retrains: the first, the first logged as solving and the final one."""
    return published_iterations(rows, threshold)


def check_plan(n_rows: int, fixed: Sequence[int], k: int | None, seed: int) -> list[int]:
    """``fixed`` and ``k`` more iterations of ``n_rows`` drawn with ``seed`` (all of them when ``k`` is None or
    covers the rest), in order."""
    from barc_bench.benchmark.retrain import sample_iterations

    rest = [i for i in range(n_rows) if i not in set(fixed)]
    drawn = rest if k is None else [rest[j] for j in sample_iterations(len(rest), k, seed)]
    return sorted({*fixed, *drawn})


def escape_odds(n_rows: int, fixed: Sequence[int], k: int | None) -> float:
    """The probability that a single splice at an iteration other than the fixed points escapes ``k`` draws
    (None: every iteration is retrained)."""
    rest = n_rows - len(set(fixed))
    return 0.0 if rest <= 0 or k is None or k >= rest else 1.0 - k / rest


def bind(
    run_dir: str | Path,
    k: int | None = None,
    seed: int | None = None,
    require_portable: bool = True,
    say: Callable[[str], object] = print,
    resume: bool = False,
) -> tuple[list[str], dict[str, Any]]:
    """(problems, summary) of binding ``run_dir`` (module docstring); empty problems: bound. ``seed`` None
    draws a fresh one (printed through ``say``); ``k`` None retrains every iteration. ``resume``: keep the
    progress in ``run_dir/.binding`` and go on from a killed binding's (its draw replaces ``seed``). The
    summary is what :func:`keep_for_rechecks` writes."""
    if k is not None and k < 0:
        raise ValueError(f"the retrain sample must be 0 or more iterations, got {k}")
    run_dir = Path(run_dir)
    rows = read_log(run_dir)
    cfg = read_config(run_dir)
    if require_portable and not cfg["run"].get("portable"):
        return [
            f"{run_dir}: not a portable run (train it with --portable): its training bits hold on its trainer's "
            "CPU type only, so nobody else could check it"
        ], {}
    if not has_chain(run_dir, len(rows)):
        return [
            f"{run_dir}: keeps no full chain of end states ({STATES}/iter_NNNN.pt for each of its {len(rows)} "
            "outer iterations): publish it from its training folder (`barc-bench publish`)"
        ], {}
    from barc_bench.benchmark.protocol import solved_threshold
    from barc_bench.benchmark.retrain import iteration_problems

    progress = _Progress(run_dir, k, say) if resume else None
    if progress is not None and progress.seed is not None:
        seed = progress.seed
    seed = int.from_bytes(os.urandom(4), "little") if seed is None else int(seed)
    if progress is not None:
        progress.save(seed)
    fixed = fixed_points(rows, solved_threshold(cfg["run"]["task"]))
    plan = check_plan(len(rows), fixed, k, seed)
    odds = escape_odds(len(rows), fixed, k)
    done = [] if progress is None else [i for i in plan if i in progress.matched]
    say(
        f"bind {run_dir}: retraining iterations {', '.join(str(i + 1) for i in plan)} of {len(rows)} (sample seed "
        f"{seed}); a splice elsewhere escapes with probability {odds:.2f}"
        + (f"; going on from a killed binding: {', '.join(str(i + 1) for i in done)} matched" if done else "")
    )
    problems = []
    for i in plan:
        if i in done:
            continue
        work = None if progress is None else progress.work(i)
        found = iteration_problems(run_dir, i, work)
        problems += [f"iteration {i + 1}: {p}" for p in found]
        if progress is not None and not found:
            progress.matched.add(i)
            progress.save(seed)
    summary = {"checked": plan, "fixed": fixed, "sample_seed": seed, "escape_odds": odds, "iterations": len(rows)}
    return problems, summary


class _Progress:
    """A resumable binding's ``.binding/progress.json``: the draw and the iterations matched so far, valid for
    the folder's contents it was made from (a fingerprint of its config, log, states and policies)."""

    def __init__(self, run_dir: Path, k: int | None, say: Callable[[str], object]) -> None:
        self.folder = run_dir / PROGRESS
        self.path = self.folder / "progress.json"
        self.key = {"format": "barc-bench-binding-progress-v1", "k": k, "fingerprint": _fingerprint(run_dir)}
        self.seed: int | None = None
        self.matched: set[int] = set()
        if not self.path.is_file():
            shutil.rmtree(self.folder, ignore_errors=True)
            return
        try:
            data = json.loads(self.path.read_text())
            if not isinstance(data, dict):
                raise TypeError("not a JSON object")
            if any(data.get(key) != value for key, value in self.key.items()):
                say(f"{self.path}: made from other contents of the folder or another sample: starting over")
                shutil.rmtree(self.folder, ignore_errors=True)
                return
            seed, matched = data["sample_seed"], data["matched"]
            if not isinstance(seed, int) or not all(isinstance(i, int) for i in matched):
                raise TypeError("sample_seed and matched must be integers")
        except (json.JSONDecodeError, KeyError, TypeError, UnicodeDecodeError) as exc:
            say(f"{self.path}: unreadable ({exc}): starting over")
            shutil.rmtree(self.folder, ignore_errors=True)
            return
        self.seed, self.matched = seed, set(matched)

    def work(self, iteration: int) -> Path:
        """Where iteration ``iteration`` is retrained (a killed retrain goes on there)."""
        return self.folder / f"iter_{iteration:04d}"

    def save(self, seed: int) -> None:
        """Write the draw and the iterations matched so far (before any retrain starts, then after each match)."""
        from barc_bench.experiment.checkpoint import atomic_write_json

        self.seed = seed
        self.folder.mkdir(exist_ok=True)
        atomic_write_json(self.path, {**self.key, "sample_seed": seed, "matched": sorted(self.matched)})


def _fingerprint(run_dir: Path) -> str:
    """SHA-256 over the names and contents of a run folder's config, log, states and policies."""
    digest = hashlib.sha256()
    paths = [run_dir / "config.json", run_dir / "log.jsonl"]
    paths += sorted(p for sub in (STATES, "policies") for p in (run_dir / sub).glob("*") if p.is_file())
    for path in paths:
        if path.name == BINDING or not path.is_file():
            continue
        digest.update(str(path.relative_to(run_dir)).encode() + b"\0")
        digest.update(hashlib.sha256(path.read_bytes()).digest())
    return digest.hexdigest()


def drop_progress(run_dir: str | Path) -> None:
    """Remove a resumable binding's progress (``.binding/``) from ``run_dir``, once its record is written."""
    shutil.rmtree(Path(run_dir) / PROGRESS, ignore_errors=True)


def keep_for_rechecks(run_dir: str | Path, summary: dict[str, Any]) -> list[int]:
    """Thin a bound folder to what later re-checks retrain (module docstring) and write ``binding.json``;
    returns the kept iterations. The one other iteration kept for re-checks is drawn, with the binding's seed,
    among the checked ones that are not fixed points (none when there are none)."""
    from barc_bench.benchmark.retrain import sample_iterations

    run_dir = Path(run_dir)
    fixed, checked = summary["fixed"], summary["checked"]
    others = [i for i in checked if i not in fixed]
    drawn = [others[j] for j in sample_iterations(len(others), 1, summary["sample_seed"])]
    rechecks = sorted({*fixed, *drawn})
    keep = {i - 1 for i in rechecks if i > 0} | set(drawn)  # the drawn one keeps its end state (no policy)
    kept = thin(run_dir, keep)
    record = {**summary, "rechecks": rechecks, "kept_states": kept}
    from barc_bench.experiment.checkpoint import atomic_write_json

    atomic_write_json(run_dir / STATES / BINDING, record)
    return kept


def is_bound(run_dir: str | Path) -> bool:
    """Whether ``run_dir`` was bound to its training (``states/binding.json``, written once the binding passed)
    and still keeps what its re-checks retrain from: every iteration the summary lists for re-checks (its
    first, solving and final ones among them) can be retrained alone. A summary without those states binds
    nothing anyone could check, so it does not count (a malformed one neither)."""
    from barc_bench.benchmark.retrain import checkable_iterations

    try:
        summary = read_binding(run_dir)
    except ValueError:
        return False
    if summary is None or not isinstance(summary.get("iterations"), int):
        return False
    return set(summary.get("rechecks", [])) <= set(checkable_iterations(run_dir, summary["iterations"]))


def read_binding(run_dir: str | Path) -> dict[str, Any] | None:
    """``states/binding.json`` of a bound folder (None when the folder was never bound)."""
    path = Path(run_dir) / STATES / BINDING
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text())
        if not isinstance(data, dict) or not isinstance(data.get("rechecks"), list):
            raise TypeError("rechecks must be a list of iterations")
        if not all(isinstance(i, int) and not isinstance(i, bool) for i in data["rechecks"]):
            raise TypeError("rechecks must be a list of iterations")
    except (json.JSONDecodeError, TypeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: malformed binding summary ({exc})") from None
    return data
