"""The leaderboard page (``leaderboard/README.md``), rebuilt from the result records by ``barc-bench leaderboard``.

Conventions (the page states each of them too):

- **Records.** Only the latest record per (task, method, seed) counts: the last line of the results file.
- **Statistics.** Per task and method: mean and IQM over seeds of the test-start success rate (and, for tasks
  whose protocol metric is the return, of the mean return) with 95 % percentile-bootstrap intervals
  (:mod:`barc_bench.benchmark.stats`, a fixed seed).
- **Ranking.** Rows are ranked by the mean of the task's primary metric (``protocol.metric``: the success
  rate, or the return), best first. A method's rank is 1 + the number of methods whose 95 % interval of that
  mean lies entirely above its own (their low end above its high end), so methods whose intervals overlap
  can share a rank; a shared rank is a tie, shown as ``=N``. Rows of one rank are ordered by the mean, then by
  the curricula registry's order. Ranks count the methods clearly ahead, so they can skip (=1, =1, 3), and a
  method with a wide interval can share the leaders' rank above a method with a higher mean but a narrow
  interval below theirs.
- **To solve.** Frames and outer iterations to solve are medians over the seeds whose training log reached
  the solved threshold only, beside the *Solved* count (k of n); a table where no seed solved has no such
  columns.
- **Provenance.** Per row: the evaluating checkouts' commits (short ``git_commit``), the evaluation dates
  (date part of ``timestamp``), the median of ``total_frames``, the CPU-hours (sum over seeds of the training
  ``wall_time`` / 3600: a population's shared work is split between its seeds, threads are not multiplied in;
  with the machines' ``cpu_model``), and relative links to the run folders
  (``run_dir``, relative to the repository root; the links assume the page is ``leaderboard/README.md``).
- **Paper.** The paper's statement for the method (``[paper]`` of the task's spec,
  :func:`barc_bench.spec.paper_claims`) beside ours, with the section and figure once per task.
- **All tasks.** Methods are compared on the same tasks only: the methods with records on two or more tasks,
  over the tasks where every one of them has records (when fewer than two tasks remain, the method with the
  fewest tasks leaves the comparison, repeatedly); the page lists the tasks and the methods left out.
- **Outside agents.** Records with ``curriculum`` "external" (or an ``agent`` block) come from agents trained
  elsewhere: their frames and CPU-hours are the ``agent.declared`` ones, marked "(declared)", their run
  folder is the agent's ``source`` (a link when it is a URL), and their training fields may be absent.

The page is a pure function of the records (no clock, sorted rows), so rebuilding it is byte-identical.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from barc_bench.benchmark import stats
from barc_bench.benchmark.alltasks import aggregate_section
from barc_bench.benchmark.provenance import (  # noqa: F401 (EXTERNAL re-exported)
    DASH,
    EXTERNAL,
    PAGE_DIR,
    declared,
    is_external,
    md_link,
    provenance,
)
from barc_bench.benchmark.ranking import CONFIDENCE, _fmt, _interval, _table, method_key, ranked
from barc_bench.benchmark.results import latest, read_all
from barc_bench.curricula import CURRICULA
from barc_bench.experiment.checkpoint import atomic_write_bytes
from barc_bench.spec import TaskSpec, load_spec, paper_claims

UNRANKED = "unranked"  # the rank cell of a method short of the protocol's seeds


def describe_method(method: str, agent: dict[str, Any] | None = None) -> str:
    """One line about a method: the registry's description, the training variant of ``curriculum@Variant``
    names, or an outside agent's format and source; any other name is described as itself."""
    if agent is not None:
        text = "outside agent"
        if agent.get("format"):
            text += f", policy format `{agent['format']}`"
        if agent.get("source"):
            text += f", source {md_link(str(agent['source']))}"
        return text
    base, _, variant = method.partition("@")
    text = CURRICULA[base].description if base in CURRICULA else f"`{method}` (not a built-in curriculum)"
    if variant and base in CURRICULA:
        try:
            spec = load_spec(variant)
        except KeyError:
            return text + f", trained on {variant} (not a registered task)"
        text += (
            f", trained on {spec.name} ({spec['task']['description']}) and evaluated with the original "
            "reward of the task that variant extends"
        )
    return text


def primary_scores(spec: TaskSpec, records: list[dict[str, Any]]) -> list[float]:
    """Per-seed scores of the task's primary metric: the success rate, or the mean return (``protocol.metric``)."""
    key = "mean_return" if spec["protocol"]["metric"] == "return" else "success_rate"
    return [float(r[key]) for r in records]


def summarize(
    spec: TaskSpec,
    method: str,
    records: list[dict[str, Any]],
    verified: set[str] | None = None,
    page_dir: str = PAGE_DIR,
    bound: set[str] | None = None,
) -> dict[str, str]:
    """The table cells of one (task, method) from its latest records (one per seed), without the rank;
    ``verified``: digests of the records ``barc-bench verify`` re-derived (others mark the row unverified);
    ``bound``: digests of our records whose runs keep their per-iteration states, so that their training can
    be retrained iteration by iteration (None: not known; the others are marked checked by evaluation only)."""
    from barc_bench.benchmark.verify import record_digest

    records = sorted(records, key=lambda r: r["seed"])
    seeds = [r["seed"] for r in records]
    proto = spec["protocol"]
    external = [r for r in records if is_external(r)]
    notes = []
    unverified = sum(record_digest(r) not in (verified or set()) for r in records)
    if unverified:
        notes.append(f"**unverified** ({unverified} of {len(records)} records)")
    unbound = 0 if bound is None else sum(record_digest(r) not in bound for r in records if not is_external(r))
    if unbound:
        notes.append(
            f"training checked by evaluation only ({unbound} of {len(records)} runs keep no per-iteration states)"
        )
    if len(seeds) < len(proto["seeds"]):
        notes.append(f"(n={len(seeds)} < {len(proto['seeds'])} seeds)")
    extra = sorted(set(seeds) - set(proto["seeds"]))
    if extra:
        notes.append(f"seeds outside the protocol: {', '.join(map(str, extra))}")
    short = sum(not (r.get("budget") or {}).get("protocol", True) for r in records if not is_external(r))
    if short:
        notes.append(f"{short} run(s) with a budget below the protocol's")
    over = sum((declared(r).get("frames") or 0) > proto["max_frames"] for r in external)
    if over:
        notes.append(f"{over} outside agent(s) declare more frames than the protocol's {proto['max_frames']:,}")
    row = {"Method": f"`{method}`", "Seeds": str(len(seeds))}
    success = [r["success_rate"] for r in records]
    metrics = {
        "Success mean [95% CI]": _fmt(_interval(success, "mean"), ".3f"),
        "Success IQM [95% CI]": _fmt(_interval(success, "iqm"), ".3f"),
    }
    if proto["metric"] == "return":
        returns = [r["mean_return"] for r in records]
        metrics = {
            "Return mean [95% CI]": _fmt(_interval(returns, "mean"), ".1f"),
            "Return IQM [95% CI]": _fmt(_interval(returns, "iqm"), ".1f"),
            **metrics,
        }
    row.update(metrics)
    paper = paper_claims(spec)
    if paper is not None:
        row[f"Paper ({paper['metric']})"] = paper["methods"].get(method, DASH)
    iters, k = stats.median_of_solved([r.get("iterations_to_solve") for r in records])
    row["Solved"] = f"{k} of {len(records)}" if not external else DASH
    if iters is not None:
        frames, _ = stats.median_of_solved([r.get("frames_to_solve") for r in records])
        row["Frames to solve (median of solved)"] = DASH if frames is None else f"{frames:,.0f}"
        row["Iterations to solve (median of solved)"] = f"{iters:g}"
    row.update(provenance(records, page_dir))
    row["Notes"] = "; ".join(notes)
    return row


def _protocol_line(spec: TaskSpec, n_starts: int) -> str:
    p = spec["protocol"]
    seeds = ", ".join(map(str, p["seeds"]))
    goals = " (one goal per seed, from the spec)" if p.get("goals") else ""
    metric = "success rate" if p["metric"] == "success" else "return"
    return (
        f"Protocol: deterministic policy from {n_starts} test start(s){goals}; solved at success rate >= "
        f"{p['solved_threshold']:g}; budget {p['max_outer_iters']} outer iterations or {p['max_frames']:,} "
        f"frames; seeds {seeds}; primary metric: {p['metric']} (rows ranked by the mean {metric})."
    )


def _paper_line(spec: TaskSpec) -> list[str]:
    paper = paper_claims(spec)
    if paper is None:
        return []
    note = f"; {paper['note']}" if paper.get("note") else ""
    metric = "success rate" if paper["metric"] == "success" else "return"
    return [
        f"Paper: {paper['reference']}{note}. The *Paper* column quotes or summarises what the paper's text states",
        f"about each method's {metric} (never a number read off a plot).",
        "",
    ]


def task_table(
    spec: TaskSpec,
    methods: dict[str, list[dict[str, Any]]],
    verified: set[str] | None = None,
    page_dir: str = PAGE_DIR,
    bound: set[str] | None = None,
) -> list[str]:
    """The ranked table of one task (see the module docstring for the rank rule). Only a method with a record
    for every protocol seed is ranked, on those seeds' records; the others follow, unranked."""
    seeds = set(spec["protocol"]["seeds"])
    full = {m: [r for r in rs if r["seed"] in seeds] for m, rs in methods.items()}
    full = {m: rs for m, rs in full.items() if {r["seed"] for r in rs} == seeds}
    intervals = {m: _interval(primary_scores(spec, rs), "mean") for m, rs in full.items()}
    rows = []
    for method, rank in ranked(intervals):
        row = summarize(spec, method, methods[method], verified, page_dir, bound)
        rows.append({"Rank": rank, **row})
    for method in sorted(set(methods) - set(full), key=method_key):
        rows.append({"Rank": UNRANKED, **summarize(spec, method, methods[method], verified, page_dir, bound)})
    return _table(rows)


def _header() -> list[str]:
    """The page's title and how to read a table."""
    return [
        "# barc-bench leaderboard",
        "",
        "Generated by `barc-bench leaderboard` from `leaderboard/results/*.jsonl` (one line per evaluated run,",
        "written by `barc-bench evaluate RUN_DIR`); do not edit by hand.",
        "",
        "How to read a table:",
        "",
        "- **Rank.** Rows are ranked by the mean over seeds of the task's primary metric (the protocol's: success",
        "  rate, or return), best first. A method's rank is 1 + the number of methods whose 95% interval of that",
        "  mean lies entirely above its own; methods whose intervals overlap can share a rank, shown as `=N` (a",
        "  tie: the seeds do not separate them). Ties are ordered by the mean. Ranks count the methods clearly",
        "  ahead, so they can skip (=1, =1, 3). Only a method with a record for every protocol seed is ranked",
        "  (on those seeds); the others follow, marked unranked.",
        "- **Statistics.** Mean and interquartile mean (IQM) over seeds of the test-start success rate (return",
        f"  tasks: also of the mean return) with {CONFIDENCE:.0%} percentile-bootstrap intervals over seeds",
        f"  ({stats.DEFAULT_REPS} resamples, seed {stats.DEFAULT_SEED}). Only the latest record (last line) per"
        " (task, method, seed) counts.",
        "- **Paper.** What the paper states for the method on that task (from the task's spec file), quoted or",
        "  summarised from its text; the paper gives most results as curves only.",
        "- **To solve.** *Solved* counts the seeds whose training log reached the solved threshold (k of n); frames",
        "  and iterations to solve are medians over those seeds only (few solved seeds: a median of few runs). A",
        "  table where no seed solved has no to-solve columns.",
        "- **Provenance.** *Frames* is the median of the runs' total training frames; *CPU-hours* the training",
        "  wall time summed over seeds, in hours (a population's shared work is split between its seeds; threads",
        "  are not multiplied in), with the machines' CPU models; *Commit* the checkout(s) that evaluated the runs",
        "  (`-dirty`: uncommitted changes); *Date* the evaluation date(s); *Runs* links the run folders (config,",
        "  log, policies). Outside agents' frames and CPU-hours are their own declarations, marked (declared), and",
        "  *Runs* links their source.",
        "- A row is **unverified** unless `barc-bench verify --update` re-derived each of its records from the run",
        "  folder and policy file (listed in `results/verified.json`).",
        "- *Training checked by evaluation only*: the row's runs keep no per-iteration states, so `barc-bench verify",
        "  --retrain-sample` cannot retrain their iterations one by one; their scores still re-derive bit for bit.",
        "",
    ]


def build_page(
    records_by_file: dict[str, list[dict[str, Any]]],
    verified: set[str] | None = None,
    page_dir: str = PAGE_DIR,
    bound: set[str] | None = None,
) -> str:
    """The Markdown page from the records of every results file (see the module docstring); ``page_dir`` is the
    page's folder relative to the repository root, the base of the run-folder links."""
    lines = _header()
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
    agents: dict[str, dict[str, Any]] = {}
    for methods in by_task.values():
        for m, rs in methods.items():
            for r in sorted(rs, key=lambda r: (r["task"], r["seed"])):
                if is_external(r) and m not in agents:
                    agents[m] = r.get("agent") or {}
    methods = sorted({m for ms in by_task.values() for m in ms}, key=method_key)
    lines += ["Methods:", ""] + [f"- `{m}`: {describe_method(m, agents.get(m))}" for m in methods] + [""]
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
            *_paper_line(spec),
        ]
        lines += task_table(spec, methods, verified, page_dir, bound)
        lines.append("")
    lines += aggregate_section(by_task)
    return "\n".join(lines)


def bound_digests(records_by_file: Mapping[str, Sequence[Any]], root: Path) -> set[str]:
    """Digests of our records whose run folder (``run_dir`` from ``root``) keeps its per-iteration states:
    ``verify --retrain-sample`` can retrain any of their iterations."""
    from barc_bench.benchmark.verify import record_digest

    out = set()
    for records in records_by_file.values():
        for r in records:
            if not is_external(r) and (Path(root) / r["run_dir"] / "states" / "iter_0000.pt").is_file():
                out.add(record_digest(r))
    return out


def write_leaderboard(results_dir: str | Path, out: str | Path) -> Path:
    """Read ``results_dir`` (raises ResultsError on a malformed line) and write the page to ``out``."""
    from barc_bench.benchmark.verify import read_verified

    if not Path(results_dir).is_dir():
        raise FileNotFoundError(f"{results_dir}: no such results folder")
    out = Path(out)
    if out.is_dir():
        raise ValueError(f"{out} is a folder; the page needs a file name, e.g. {out / 'README.md'}")
    verified = {d for digests in read_verified(Path(results_dir)).values() for d in digests}
    records = read_all(results_dir)
    page = build_page(records, verified, bound=bound_digests(records, Path(results_dir).resolve().parent.parent))
    atomic_write_bytes(out, page.encode())
    return out
