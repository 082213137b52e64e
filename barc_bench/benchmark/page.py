"""The leaderboard page (``leaderboard/README.md``), rebuilt from the result records by ``barc-bench leaderboard``.

Per task and method: mean and IQM of the per-seed success rate (and, for tasks whose protocol metric is the
return, of the mean return) with 95 % stratified percentile-bootstrap intervals (:mod:`barc_bench.benchmark.stats`, a
fixed seed), how many seeds solved the task, and the median over seeds of frames and outer iterations to
solve (a seed that never solved counts as infinity, so the median is "not reached" when half or more never
did). Only the latest record per (task, method, seed) counts: the last line of the results file. The page
is a pure function of the records (no timestamps, sorted rows), so rebuilding it is byte-identical.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from barc_bench.benchmark import stats
from barc_bench.benchmark.results import latest, read_all
from barc_bench.curricula import CURRICULA, NAMES
from barc_bench.experiment.checkpoint import atomic_write_bytes
from barc_bench.spec import TaskSpec, load_spec

CONFIDENCE = 0.95


def method_key(method: str) -> tuple:
    base = method.split("@")[0]
    return (NAMES.index(base) if base in NAMES else len(NAMES), method)


def describe_method(method: str) -> str:
    base, _, variant = method.partition("@")
    text = CURRICULA[base].description if base in CURRICULA else base
    if variant:
        spec = load_spec(variant)
        text += (
            f", trained on {spec.name} ({spec['task']['description']}) and evaluated with the original "
            "reward of the task that variant extends"
        )
    return text


def _ci(scores: Sequence[float], statistic: str, fmt: str) -> str:
    point, lo, hi = stats.bootstrap_ci(scores, stats.STATISTICS[statistic], confidence=CONFIDENCE)
    return f"{point:{fmt}} [{lo:{fmt}}, {hi:{fmt}}]"


def _median(values: list, fmt: str) -> str:
    med = stats.median_with_unsolved(values)
    return "not reached" if med is None else f"{med:{fmt}}"


def summarize(
    spec: TaskSpec, method: str, records: list[dict[str, Any]], verified: set[str] | None = None
) -> dict[str, str]:
    """The table cells of one (task, method) from its latest records (one per seed); ``verified``: digests of
    the records ``barc-bench verify`` re-derived (others mark the row unverified)."""
    from barc_bench.benchmark.verify import record_digest

    records = sorted(records, key=lambda r: r["seed"])
    seeds = [r["seed"] for r in records]
    proto = spec["protocol"]
    success = [r["success_rate"] for r in records]
    notes = []
    unverified = sum(record_digest(r) not in (verified or set()) for r in records)
    if unverified:
        notes.append(f"**unverified** ({unverified} of {len(records)} records)")
    if len(seeds) < len(proto["seeds"]):
        notes.append(f"(n={len(seeds)} < {len(proto['seeds'])} seeds)")
    extra = sorted(set(seeds) - set(proto["seeds"]))
    if extra:
        notes.append(f"seeds outside the protocol: {', '.join(map(str, extra))}")
    short = sum(not r["budget"]["protocol"] for r in records)
    if short:
        notes.append(f"{short} run(s) with a budget below the protocol's")
    row = {
        "Method": f"`{method}`",
        "Seeds": str(len(seeds)),
        "Success mean [95% CI]": _ci(success, "mean", ".3f"),
        "Success IQM [95% CI]": _ci(success, "iqm", ".3f"),
    }
    if proto["metric"] == "return":
        returns = [r["mean_return"] for r in records]
        row["Return mean [95% CI]"] = _ci(returns, "mean", ".1f")
        row["Return IQM [95% CI]"] = _ci(returns, "iqm", ".1f")
    row["Solved"] = f"{sum(r['iterations_to_solve'] is not None for r in records)}/{len(records)}"
    row["Frames to solve (median)"] = _median([r["frames_to_solve"] for r in records], ",.0f")
    row["Iterations to solve (median)"] = _median([r["iterations_to_solve"] for r in records], "g")
    row["Notes"] = "; ".join(notes)
    return row


def _table(rows: list[dict[str, str]]) -> list[str]:
    cols = list(rows[0])
    lines = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    lines += ["| " + " | ".join(r[c] for c in cols) + " |" for r in rows]
    return lines


def _protocol_line(spec: TaskSpec, n_starts: int) -> str:
    p = spec["protocol"]
    seeds = ", ".join(map(str, p["seeds"]))
    goals = " (one goal per seed, from the spec)" if p.get("goals") else ""
    return (
        f"Protocol: deterministic policy from {n_starts} test start(s){goals}; solved at success rate >= "
        f"{p['solved_threshold']:g}; budget {p['max_outer_iters']} outer iterations or {p['max_frames']:,} "
        f"frames; seeds {seeds}; primary metric: {p['metric']}."
    )


def aggregate(by_task: dict[str, dict[str, list[dict[str, Any]]]]) -> list[dict[str, str]]:
    """Across tasks, per method present on two or more tasks: success mean and IQM over all its runs, with
    intervals from the bootstrap stratified by task (runs are resampled within each task)."""
    per_method: dict[str, dict[str, list[float]]] = defaultdict(dict)
    for task, methods in by_task.items():
        for method, records in methods.items():
            per_method[method][task] = [r["success_rate"] for r in records]
    rows = []
    for method in sorted(per_method, key=method_key):
        strata = [per_method[method][t] for t in sorted(per_method[method])]
        if len(strata) < 2:
            continue
        cells = {"Method": f"`{method}`", "Tasks": str(len(strata)), "Runs": str(sum(map(len, strata)))}
        for name in ("mean", "iqm"):
            point, lo, hi = stats.stratified_bootstrap(strata, stats.STATISTICS[name], confidence=CONFIDENCE)
            cells[f"Success {name.upper() if name == 'iqm' else name} [95% CI]"] = f"{point:.3f} [{lo:.3f}, {hi:.3f}]"
        cells["Task list"] = ", ".join(sorted(per_method[method]))
        rows.append(cells)
    return rows


def build_page(records_by_file: dict[str, list[dict[str, Any]]], verified: set[str] | None = None) -> str:
    """The Markdown page from the records of every results file (see the module docstring)."""
    lines = [
        "# barc-bench leaderboard",
        "",
        "Generated by `barc-bench leaderboard` from `leaderboard/results/*.jsonl` (one line per evaluated run,",
        "written by `barc-bench evaluate RUN_DIR`); do not edit by hand.",
        "",
        "Per task and method: mean and interquartile mean (IQM) over seeds of the test-start success rate",
        f"(return tasks: also of the mean return) with {CONFIDENCE:.0%} percentile-bootstrap intervals over seeds",
        f"({stats.DEFAULT_REPS} resamples, seed {stats.DEFAULT_SEED}); *Solved* counts the seeds whose training log",
        "reached the solved threshold; frames / iterations to solve are medians over seeds, a seed that never solved",
        "counting as infinity. Only the latest record (last line) per (task, method, seed) counts.",
        "A row is **unverified** unless `barc-bench verify --update` re-derived each of its records from the run",
        "folder and policy file (listed in `results/verified.json`).",
        "",
    ]
    by_task: dict[str, dict[str, list[dict[str, Any]]]] = {}
    for records in records_by_file.values():
        for r in latest(records):
            by_task.setdefault(load_spec(r["task"]).name, {}).setdefault(r["method"], []).append(r)
    if not by_task:
        lines += [
            "No results yet. Evaluate a finished run with `barc-bench evaluate RUN_DIR`, then rebuild this",
            "page with `barc-bench leaderboard`.",
            "",
        ]
        return "\n".join(lines)
    methods = sorted({m for ms in by_task.values() for m in ms}, key=method_key)
    lines += ["Methods:", ""] + [f"- `{m}`: {describe_method(m)}" for m in methods] + [""]
    for name in sorted(by_task):
        spec = load_spec(name)
        methods = by_task[name]
        n_starts = {r["n_test_starts"] for ms in methods.values() for r in ms}
        lines += [
            f"## {spec.name} (`{spec.id}`)",
            "",
            spec["task"]["description"] + ".",
            "",
            _protocol_line(spec, max(n_starts)),
            "",
        ]
        lines += _table([summarize(spec, m, methods[m], verified) for m in sorted(methods, key=method_key)])
        lines.append("")
    agg = aggregate(by_task)
    if agg:
        lines += [
            "## All tasks (bootstrap stratified by task)",
            "",
            "Success rate over every run of a method on every task it has results for; the bootstrap",
            "resamples runs within each task separately (stratified, as rliable).",
            "",
        ]
        lines += _table(agg)
        lines.append("")
    return "\n".join(lines)


def write_leaderboard(results_dir: str | Path, out: str | Path) -> Path:
    """Read ``results_dir`` (raises ResultsError on a malformed line) and write the page to ``out``."""
    from barc_bench.benchmark.verify import read_verified

    if not Path(results_dir).is_dir():
        raise FileNotFoundError(f"{results_dir}: no such results folder")
    out = Path(out)
    if out.is_dir():
        raise ValueError(f"{out} is a folder; the page needs a file name, e.g. {out / 'README.md'}")
    verified = {d for digests in read_verified(Path(results_dir)).values() for d in digests}
    page = build_page(read_all(results_dir), verified)
    atomic_write_bytes(out, page.encode())
    return out
