"""The leaderboard's Markdown pages, rebuilt from the result records by ``barc-bench leaderboard``:
``leaderboard/README.md`` (the ranking: the columns that rank and the notes on each row) and, beside it,
``leaderboard/details.md`` (per row: the paper's statement, the times to solve and the provenance). The HTML
page (:mod:`barc_bench.benchmark.html`) is built from the same rows.

Conventions (the pages state each of them too):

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
  interval below theirs. Only a method with a record for every protocol seed is ranked; the others follow,
  marked unranked.
- **To solve.** Frames and outer iterations to solve (details page) are medians over the seeds whose training
  log reached the solved threshold only, beside the *Solved* count (k of n); a table where no seed solved has
  no such columns.
- **Provenance** (details page). Per row: the evaluating checkouts' commits (short ``git_commit``), the
  evaluation dates (date part of ``timestamp``), the median of ``total_frames``, the CPU-hours (sum over seeds
  of the training ``wall_time`` / 3600: a population's shared work is split between its seeds, threads are
  not multiplied in; with the machines' ``cpu_model``), and relative links to the run folders (``run_dir``,
  relative to the repository root; the links assume the pages are in ``leaderboard/``).
- **Paper** (details page). The paper's statement for the method (``[paper]`` of the task's spec,
  :func:`barc_bench.spec.paper_claims`) beside ours, with the section and figure once per task.
- **All tasks.** Methods are compared on the same tasks only, the tasks where every one of them has records:
  from the methods with records on two or more tasks, the method with the fewest tasks leaves, one at a time,
  and of the sets met on the way with two or more common tasks the one with the most (method, task) cells is
  compared (ties: more tasks; :func:`~barc_bench.benchmark.alltasks.compared_tasks`); the page lists the
  tasks and the methods left out.
- **Outside agents.** Records with ``curriculum`` "external" (or an ``agent`` block) come from agents trained
  elsewhere: their frames and CPU-hours are the ``agent.declared`` ones, marked "(declared)", their run
  folder is the agent's ``source`` (a link when it is a URL), and their training fields may be absent.

The pages are a pure function of the records (no clock, sorted rows), so rebuilding them is byte-identical.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, cast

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
from barc_bench.experiment.checkpoint import atomic_write_bytes, temporaries_of
from barc_bench.spec import TaskSpec, load_spec, paper_claims

UNRANKED = "unranked"  # the rank cell of a method short of the protocol's seeds
DETAILS_NAME = "details.md"  # the details page, beside the ranking page
HTML_NAME = "index.html"  # the HTML page, beside the ranking page (written by barc_bench.benchmark.html)
PROVENANCE_COLUMNS = ("Frames (median)", "CPU-hours", "Commit", "Date", "Runs")

Row = dict[str, str]
Board = dict[str, dict[str, list[dict[str, Any]]]]  # task name -> method -> its latest records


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


def primary_scores(spec: TaskSpec, records: Sequence[Mapping[str, Any]]) -> list[float]:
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
            f"training checked by evaluation only ({unbound} of {len(records)} runs not bound to their training)"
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


def protocol_line(spec: TaskSpec, n_starts: int) -> str:
    """The task's protocol in one line: test starts, solved threshold, budget, seeds, primary metric."""
    p = spec["protocol"]
    seeds = ", ".join(map(str, p["seeds"]))
    goals = " (one goal per seed, from the spec)" if p.get("goals") else ""
    metric = "success rate" if p["metric"] == "success" else "return"
    return (
        f"Protocol: deterministic policy from {n_starts} test start(s){goals}; solved at success rate >= "
        f"{p['solved_threshold']:g}; budget {p['max_outer_iters']} outer iterations or {p['max_frames']:,} "
        f"frames; seeds {seeds}; primary metric: {p['metric']} (rows ranked by the mean {metric})."
    )


def paper_lines(spec: TaskSpec) -> list[str]:
    """The paper's reference for the task and what its *Paper* column holds (none when the spec has no paper)."""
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


def plain(records: Iterable[Any]) -> list[dict[str, Any]]:
    """Records as plain dictionaries (the schema's typed records are read as such)."""
    return [cast(dict[str, Any], r) for r in records]


def group_by_task(records_by_file: Mapping[str, Sequence[Any]]) -> Board:
    """The latest records of every results file by task name, then method."""
    by_task: Board = {}
    for records in records_by_file.values():
        for r in plain(latest(records)):
            by_task.setdefault(load_spec(r["task"]).name, {}).setdefault(r["method"], []).append(r)
    return by_task


def method_agents(by_task: Board) -> dict[str, dict[str, Any]]:
    """Outside methods' ``agent`` blocks (of their first record by task and seed), by method."""
    agents: dict[str, dict[str, Any]] = {}
    for methods in by_task.values():
        for m, rs in methods.items():
            for r in sorted(rs, key=lambda r: (r["task"], r["seed"])):
                if is_external(r) and m not in agents:
                    agents[m] = r.get("agent") or {}
    return agents


def all_methods(by_task: Board) -> list[str]:
    """Every method with records, in method order."""
    return sorted({m for ms in by_task.values() for m in ms}, key=method_key)


def split_ranked(
    spec: TaskSpec, methods: Mapping[str, list[dict[str, Any]]]
) -> tuple[list[tuple[str, str]], list[str]]:
    """((method, rank cell) best first, unranked methods): only a method with a record for every protocol seed
    is ranked, on those seeds' records (the rank rule: the module docstring); the others are unranked."""
    seeds = set(spec["protocol"]["seeds"])
    full = {m: [r for r in rs if r["seed"] in seeds] for m, rs in methods.items()}
    full = {m: rs for m, rs in full.items() if {r["seed"] for r in rs} == seeds}
    intervals = {m: _interval(primary_scores(spec, rs), "mean") for m, rs in full.items()}
    return ranked(intervals), sorted(set(methods) - set(full), key=method_key)


def task_rows(
    spec: TaskSpec,
    methods: Mapping[str, list[dict[str, Any]]],
    verified: set[str] | None = None,
    page_dir: str = PAGE_DIR,
    bound: set[str] | None = None,
) -> list[Row]:
    """Every cell of every row of one task, Rank first: the ranked methods best first, then the unranked."""
    top, rest = split_ranked(spec, methods)
    rows = [{"Rank": rank, **summarize(spec, m, methods[m], verified, page_dir, bound)} for m, rank in top]
    return rows + [{"Rank": UNRANKED, **summarize(spec, m, methods[m], verified, page_dir, bound)} for m in rest]


def ranking_columns(spec: TaskSpec) -> list[str]:
    """The ranking page's columns: rank, method, seeds, the primary metric's mean and IQM (return tasks: and the
    success mean), the solved count and the notes."""
    primary = "Return" if spec["protocol"]["metric"] == "return" else "Success"
    cols = ["Rank", "Method", "Seeds", f"{primary} mean [95% CI]", f"{primary} IQM [95% CI]"]
    if primary == "Return":
        cols.append("Success mean [95% CI]")
    return [*cols, "Solved", "Notes"]


def detail_columns(spec: TaskSpec, rows: Sequence[Row]) -> list[str]:
    """The details page's columns: rank, method and seeds again, the solved count, and every cell the ranking
    page leaves out (the paper's statement, the times to solve, the provenance) but the notes."""
    shown = set(ranking_columns(spec)) - {"Solved"}
    cols = ["Rank", "Method", "Seeds"]
    for row in rows:
        cols += [c for c in row if c not in shown and c not in cols]
    return cols


def select(rows: Sequence[Row], cols: Sequence[str]) -> list[Row]:
    """The rows with only ``cols`` (in that order; a cell a row lacks stays absent)."""
    return [{c: row[c] for c in cols if c in row} for row in rows]


def task_table(
    spec: TaskSpec,
    methods: dict[str, list[dict[str, Any]]],
    verified: set[str] | None = None,
    page_dir: str = PAGE_DIR,
    bound: set[str] | None = None,
) -> list[str]:
    """The ranked table of one task, the ranking page's columns (see the module docstring for the rank rule).
    Only a method with a record for every protocol seed is ranked, on those seeds' records; the others follow,
    unranked."""
    return _table(select(task_rows(spec, methods, verified, page_dir, bound), ranking_columns(spec)))


def anchor(task: str) -> str:
    """The details page's anchor of a task's section (GitHub's: the heading ``## <task>`` lower-cased)."""
    return task.lower()


def _header() -> list[str]:
    """The ranking page's title, its companions and how to read a table."""
    return [
        "# barc-bench leaderboard",
        "",
        "Generated by `barc-bench leaderboard` from `leaderboard/results/*.jsonl` (one line per evaluated run,",
        "written by `barc-bench evaluate RUN_DIR`); do not edit by hand. Where each row comes from (commits,",
        "dates, compute, run folders), the paper's statements and the times to solve:",
        f"[{DETAILS_NAME}]({DETAILS_NAME}). The same tables with sortable columns and per-task figures:",
        f"[{HTML_NAME}]({HTML_NAME}) (open it from a checkout: a forge shows an HTML file as its source).",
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
        "- **Solved** counts the seeds whose training log reached the solved threshold (k of n); the frames and",
        f"  iterations to solve, medians over those seeds only, are in [{DETAILS_NAME}]({DETAILS_NAME}).",
        "- A row is **unverified** unless `barc-bench verify --update` re-derived each of its records from the run",
        "  folder and policy file (listed in `results/verified.json`).",
        "- *Training checked by evaluation only*: the row's runs were not bound to their training (their first,",
        "  solving, final and drawn iterations retrained from kept states when they went on the board) and keep no",
        "  states for `barc-bench verify --retrain-sample`; their scores still re-derive bit for bit.",
        "",
    ]


def _details_header() -> list[str]:
    """The details page's title and how to read its tables."""
    return [
        "# barc-bench leaderboard: details",
        "",
        "The rows of the ranking, [README.md](README.md), in its order, with what it leaves out: the paper's",
        "statements, the times to solve and the provenance. Generated by `barc-bench leaderboard`; do not edit by",
        "hand.",
        "",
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
        "",
    ]


NO_RESULTS = [
    "No results yet. Evaluate a finished run with `barc-bench evaluate RUN_DIR`, then rebuild this",
    "page with `barc-bench leaderboard`.",
    "",
]


def n_test_starts(methods: Mapping[str, list[dict[str, Any]]]) -> int:
    """The most test starts any of a task's records was evaluated from."""
    return max(int(r["n_test_starts"]) for rs in methods.values() for r in rs)


def build_page(
    records_by_file: Mapping[str, Sequence[Any]],
    verified: set[str] | None = None,
    page_dir: str = PAGE_DIR,
    bound: set[str] | None = None,
) -> str:
    """The ranking page from the records of every results file (see the module docstring); ``page_dir`` is the
    page's folder relative to the repository root, the base of the run-folder links."""
    lines = _header()
    by_task = group_by_task(records_by_file)
    if not by_task:
        return "\n".join(lines + NO_RESULTS)
    agents = method_agents(by_task)
    lines += ["Methods:", ""] + [f"- `{m}`: {describe_method(m, agents.get(m))}" for m in all_methods(by_task)] + [""]
    for name in sorted(by_task):
        spec = load_spec(name)
        methods = by_task[name]
        lines += [
            f"## {spec.name} (`{spec.id}`)",
            "",
            spec["task"]["description"] + ".",
            "",
            protocol_line(spec, n_test_starts(methods)),
            "",
            *task_table(spec, methods, verified, page_dir, bound),
            "",
            f"[Details of these rows]({DETAILS_NAME}#{anchor(spec.name)}): the paper's statements, the times to solve"
            " and the provenance.",
            "",
        ]
    lines += aggregate_section(by_task)
    return "\n".join(lines)


def build_details(
    records_by_file: Mapping[str, Sequence[Any]],
    verified: set[str] | None = None,
    page_dir: str = PAGE_DIR,
    bound: set[str] | None = None,
) -> str:
    """The details page: per task, the ranking page's rows (same order) with the paper's statement, the times
    to solve and the provenance (see the module docstring)."""
    lines = _details_header()
    by_task = group_by_task(records_by_file)
    if not by_task:
        return "\n".join(lines + NO_RESULTS)
    for name in sorted(by_task):
        spec = load_spec(name)
        rows = task_rows(spec, by_task[name], verified, page_dir, bound)
        lines += [f"## {spec.name}", "", f"`{spec.id}`: {spec['task']['description']}.", "", *paper_lines(spec)]
        lines += [*_table(select(rows, detail_columns(spec, rows))), ""]
    return "\n".join(lines)


def bound_digests(records_by_file: Mapping[str, Sequence[Any]], root: Path) -> set[str]:
    """Digests of our records whose run folder (``run_dir`` from ``root``) was bound to its training
    (``states/binding.json``, :mod:`barc_bench.benchmark.binding`); it keeps the end states its re-checks
    retrain from (``verify --retrain-sample``)."""
    from barc_bench.benchmark.binding import is_bound
    from barc_bench.benchmark.verify import record_digest

    return {
        record_digest(r)
        for records in records_by_file.values()
        for r in plain(records)
        if not is_external(r) and is_bound(Path(root) / r["run_dir"])
    }


def load_board(results_dir: str | Path) -> tuple[dict[str, list[dict[str, Any]]], set[str], set[str]]:
    """(records by results file, digests of the verified records, digests of the bound records) of a results
    folder (:class:`ResultsError` on a malformed line, FileNotFoundError when it is missing)."""
    from barc_bench.benchmark.verify import read_verified

    if not Path(results_dir).is_dir():
        raise FileNotFoundError(f"{results_dir}: no such results folder")
    verified = {d for digests in read_verified(Path(results_dir)).values() for d in digests}
    records = {name: plain(rs) for name, rs in read_all(results_dir).items()}
    return records, verified, bound_digests(records, Path(results_dir).resolve().parent.parent)


def write_leaderboard(results_dir: str | Path, out: str | Path) -> Path:
    """Read ``results_dir`` (raises ResultsError on a malformed line) and write the ranking page to ``out`` and
    the details page beside it (:data:`DETAILS_NAME`); returns ``out``."""
    out = Path(out)
    if out.is_dir():
        raise ValueError(f"{out} is a folder; the page needs a file name, e.g. {out / 'README.md'}")
    records, verified, bound = load_board(results_dir)
    remove_stale_temps(out.parent / DETAILS_NAME, out)
    atomic_write_bytes(out.parent / DETAILS_NAME, build_details(records, verified, bound=bound).encode())
    atomic_write_bytes(out, build_page(records, verified, bound=bound).encode())
    return out


def remove_stale_temps(*pages: Path) -> list[Path]:
    """Delete the temporary files a killed write of ``pages`` left beside them (``atomic_write_bytes``'s
    ``.<name>.barc-bench-*.tmp``, never a file of anyone else); returns them."""
    stale = [p for page in pages for p in temporaries_of(page)]
    for p in stale:
        p.unlink(missing_ok=True)
    return stale
