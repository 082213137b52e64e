"""The leaderboard's HTML page (``leaderboard/index.html``), written by ``barc-bench leaderboard`` beside the
Markdown pages (:mod:`barc_bench.benchmark.page`) from the same rows: one section per task with its ranked
table, the unranked methods apart, the provenance behind a disclosure and the task's figure
(``figures/board_<task>.png``, :mod:`barc_bench.benchmark.taskplots`), then the all-tasks table.

- **Offline.** One file: the style and a small sorter are inline, nothing is fetched from elsewhere; the
  figures are relative links. Clicking a column's header sorts its table (again: the other way); numbers sort
  as numbers (an interval by its point estimate, a rank ``=N`` as N), a dash last. ``#sort=<table id>:<column
  index>:asc|desc`` in the address sorts a table when the page opens.
- **Escaped.** Every string is escaped (:func:`html.escape`): a cell's Markdown is read by :func:`md_inline`,
  which emits only text, ``<code>``, ``<strong>``, ``<em>`` and links whose target is an http(s) URL or a
  relative path, so an outside agent's ``source`` such as ``<img onerror=...>`` prints as text. The page's
  Content-Security-Policy runs the page's own script only (by its hash) and no inline handler, as a second
  wall.
- **Deterministic.** The page is a pure function of the records, like the Markdown pages.

A screenshot of the committed page (``leaderboard/index.png``) is taken with headless Chromium::

    chromium-headless-shell --no-sandbox --disable-gpu --hide-scrollbars --run-all-compositor-stages-before-draw \\
        --virtual-time-budget=5000 --window-size=1280,2000 --screenshot=leaderboard/index.png \\
        file://$PWD/leaderboard/index.html
"""

from __future__ import annotations

import base64
import hashlib
import re
from collections.abc import Mapping, Sequence
from html import escape
from pathlib import Path
from typing import Any

from barc_bench.benchmark import stats
from barc_bench.benchmark.alltasks import aggregate, compared_tasks
from barc_bench.benchmark.page import (
    DETAILS_NAME,
    PROVENANCE_COLUMNS,
    UNRANKED,
    Row,
    all_methods,
    anchor,
    describe_method,
    group_by_task,
    load_board,
    method_agents,
    n_test_starts,
    paper_lines,
    protocol_line,
    remove_stale_temps,
    task_rows,
)
from barc_bench.benchmark.provenance import DASH, PAGE_DIR
from barc_bench.benchmark.ranking import CONFIDENCE, method_key
from barc_bench.benchmark.taskplots import figure_file
from barc_bench.experiment.checkpoint import atomic_write_bytes
from barc_bench.spec import TaskSpec, load_spec

# -- a cell's Markdown, read strictly ------------------------------------------------------------------
_TOKEN = re.compile(
    r"\\(?P<esc>.)"
    r"|`(?P<code>[^`]*)`"
    r"|\*\*(?P<strong>.+?)\*\*"
    r"|\*(?P<em>[^*\s][^*]*)\*"
    r"|\[(?P<label>(?:\\.|[^\]\\])*)\]\((?P<href>[^()\s]*)\)",
    re.DOTALL,
)
_URL = re.compile(r"https?://[^\s\"'<>()\[\]`\\]+")
_RELATIVE = re.compile(r"(?![A-Za-z][A-Za-z0-9+.-]*:)[A-Za-z0-9_@+./-]+(#[A-Za-z0-9_-]+)?")


def safe_href(target: str) -> bool:
    """Whether a link target may be a link on the page: an http(s) URL, or a relative path (no scheme, such as
    ``javascript:``; letters, digits and ``_@+./-`` only, with an optional ``#anchor``)."""
    return bool(_URL.fullmatch(target) or _RELATIVE.fullmatch(target))


def _text(s: str) -> str:
    return s.replace("&amp;", "&")  # Markdown's entity for "&" (md_text writes it); the rest is literal


def _render(text: str, markup: bool) -> str:
    out = []
    pos = 0
    for m in _TOKEN.finditer(text):
        plain = _text(text[pos : m.start()])
        out.append(escape(plain) if markup else plain)
        pos = m.end()
        if m["esc"] is not None:
            out.append(escape(m["esc"]) if markup else m["esc"])
        elif m["code"] is not None:
            out.append(f"<code>{escape(m['code'])}</code>" if markup else m["code"])
        elif m["strong"] is not None:
            inner = _render(m["strong"], markup)
            out.append(f"<strong>{inner}</strong>" if markup else inner)
        elif m["em"] is not None:
            inner = _render(m["em"], markup)
            out.append(f"<em>{inner}</em>" if markup else inner)
        else:
            label, href = _render(m["label"], markup), m["href"]
            out.append(f'<a href="{escape(href)}">{label}</a>' if markup and safe_href(href) else label)
    plain = _text(text[pos:])
    out.append(escape(plain) if markup else plain)
    return "".join(out)


def md_inline(text: str) -> str:
    """HTML of one line of the pages' inline Markdown: backslash escapes, ``code``, **strong**, *em* and
    [links](target) (a target :func:`safe_href` refuses leaves its text only); everything else is escaped text."""
    return _render(str(text), True)


def md_plain(text: str) -> str:
    """The text a reader sees of :func:`md_inline`'s HTML (no markup, not escaped)."""
    return _render(str(text), False)


_NUMBER = re.compile(r"=?(-?\d[\d,]*(?:\.\d+)?)(?=$|\s)")


def sort_number(cell: str) -> float | None:
    """The number a cell sorts by, if it starts with one (its point estimate, a rank ``=N``, a count "k of
    n", frames with commas); None for text, a date or a dash (they sort as text, a dash last)."""
    m = _NUMBER.match(md_plain(cell).strip())
    return float(m[1].replace(",", "")) if m else None


# -- the page ------------------------------------------------------------------------------------------
STYLE = """
body { font: 15px/1.45 system-ui, -apple-system, "Segoe UI", "Liberation Sans", "DejaVu Sans", sans-serif;
  margin: 0 auto; max-width: 1500px; padding: 0 1.5em 3em; color: #1b1b1b; background: #fff; }
h1 { margin: 0.8em 0 0.2em; } h2 { margin-top: 2.2em; border-bottom: 1px solid #ddd; padding-bottom: 0.2em; }
h3 { margin: 1.2em 0 0.4em; font-size: 1em; }
code { font: 0.9em/1.3 ui-monospace, "DejaVu Sans Mono", "Liberation Mono", monospace; background: #f3f3f3;
  padding: 0 0.25em; border-radius: 3px; }
.muted, .protocol { color: #555; font-size: 0.92em; }
nav a { margin-right: 0.9em; white-space: nowrap; }
.scroll { overflow-x: auto; }
table { border-collapse: collapse; margin: 0.4em 0 0.8em; font-size: 0.9em; width: max-content; }
th, td { border: 1px solid #d8d8d8; padding: 0.3em 0.55em; text-align: left; vertical-align: top; }
thead th { background: #f0f2f5; position: sticky; top: 0; }
tbody tr:nth-child(even) { background: #fafafa; }
th { min-width: 5.5em; max-width: 12em; } td.num { font-variant-numeric: tabular-nums; white-space: nowrap; }
td.wide > div { width: 19em; }
th button { all: unset; cursor: pointer; font-weight: 600; }
th button::after { content: " \\2195"; color: #999; font-weight: normal; }
th[aria-sort="ascending"] button::after { content: " \\25B2"; color: #333; }
th[aria-sort="descending"] button::after { content: " \\25BC"; color: #333; }
th button:focus-visible { outline: 2px solid #2563eb; }
table.unranked td { color: #555; }
details { margin: 0.3em 0 0.8em; } summary { cursor: pointer; color: #2452a8; }
figure { margin: 0.6em 0 0; } figure img { max-width: 100%; height: auto; border: 1px solid #eee; }
figcaption { color: #555; font-size: 0.88em; max-width: 75em; }
""".strip()

SCRIPT = """
"use strict";
(function () {
  function key(cell) {
    var n = cell.getAttribute("data-num");
    if (n !== null) return [0, parseFloat(n)];
    var t = cell.textContent.trim();
    return t === "" || t === "\\u2014" ? [2, ""] : [1, t.toLowerCase()];
  }
  function sortBy(table, col, descending) {
    var body = table.tBodies[0];
    var keyed = Array.prototype.map.call(body.rows, function (row, i) {
      return [key(row.cells[col]), i, row];
    });
    keyed.sort(function (a, b) {
      if (a[0][0] !== b[0][0]) return a[0][0] - b[0][0];
      if (a[0][1] !== b[0][1]) return (a[0][1] < b[0][1] ? -1 : 1) * (descending ? -1 : 1);
      return a[1] - b[1];
    });
    keyed.forEach(function (k) { body.appendChild(k[2]); });
    var heads = table.tHead.rows[0].cells;
    for (var i = 0; i < heads.length; i++) {
      heads[i].setAttribute("aria-sort", i === col ? (descending ? "descending" : "ascending") : "none");
    }
  }
  document.querySelectorAll("table.sortable").forEach(function (table) {
    Array.prototype.forEach.call(table.tHead.rows[0].cells, function (th, col) {
      th.querySelector("button").addEventListener("click", function () {
        sortBy(table, col, th.getAttribute("aria-sort") === "ascending");
      });
    });
  });
  var m = /^#sort=([A-Za-z0-9_-]+):(\\d+):(asc|desc)$/.exec(window.location.hash);
  var target = m && document.getElementById(m[1]);
  if (target && target.classList.contains("sortable") && +m[2] < target.tHead.rows[0].cells.length) {
    sortBy(target, +m[2], m[3] === "desc");
  }
  document.documentElement.setAttribute("data-sorter", "ready");
})();
""".strip()


def _csp() -> str:
    digest = base64.b64encode(hashlib.sha256(SCRIPT.encode()).digest()).decode()
    return (
        f"default-src 'none'; img-src 'self' file:; style-src 'unsafe-inline'; script-src 'sha256-{digest}'; "
        "base-uri 'none'; form-action 'none'"
    )


def _columns(rows: Sequence[Row], drop: Sequence[str] = ()) -> list[str]:
    """The union of the rows' columns in first-seen order without ``drop``, the to-solve columns after
    *Solved* (as the Markdown tables)."""
    cols: list[str] = []
    for r in rows:
        cols += [c for c in r if c not in cols and c not in drop]
    solve = [c for c in cols if c.endswith("(median of solved)")]
    if solve and "Solved" in cols:
        cols = [c for c in cols if c not in solve]
        at = cols.index("Solved") + 1
        cols[at:at] = solve
    return cols


WIDE = ("Notes", "Runs", "CPU-hours")  # text columns given room (and the paper's statements)


def html_table(
    rows: Sequence[Row], cols: Sequence[str], table_id: str, css: str = "sortable", wide: Sequence[str] = WIDE
) -> list[str]:
    """A sortable table of Markdown cells (:func:`md_inline`); a cell a row lacks is a dash; the ``wide``
    columns and the paper's statements are text, given room."""
    head = "".join(f'<th scope="col"><button type="button">{escape(c)}</button></th>' for c in cols)
    lines = [f'<div class="scroll"><table class="{escape(css)}" id="{escape(table_id)}">']
    lines += [f"<thead><tr>{head}</tr></thead>", "<tbody>"]
    for r in rows:
        cells = []
        for c in cols:
            cell = r.get(c, DASH)
            text = c in wide or c.startswith("Paper")  # sorted as text even where it starts with a number
            num = None if text else sort_number(cell)
            attrs = f' class="num" data-num="{num!r}"' if num is not None else ' class="wide"' if text else ""
            inner = f"<div>{md_inline(cell)}</div>" if attrs == ' class="wide"' else md_inline(cell)
            cells.append(f"<td{attrs}>{inner}</td>")
        lines.append("<tr>" + "".join(cells) + "</tr>")
    return [*lines, "</tbody></table></div>"]


def _paragraph(lines: Sequence[str], css: str = "") -> list[str]:
    text = " ".join(line.strip() for line in lines if line.strip())
    cls = f' class="{css}"' if css else ""
    return [f"<p{cls}>{md_inline(text)}</p>"] if text else []


def _slug(task: str) -> str:
    return re.sub(r"[^A-Za-z0-9_-]", "-", task)


def task_section(
    spec: TaskSpec,
    methods: Mapping[str, list[dict[str, Any]]],
    verified: set[str] | None = None,
    page_dir: str = PAGE_DIR,
    bound: set[str] | None = None,
) -> list[str]:
    """One task's section: description, protocol, paper, the ranked table, the unranked methods apart, the
    provenance behind a disclosure and the figure."""
    name, slug = spec.name, _slug(spec.name)
    rows = task_rows(spec, methods, verified, page_dir, bound)
    top = [r for r in rows if r["Rank"] != UNRANKED]
    rest = [r for r in rows if r["Rank"] == UNRANKED]
    need = len(spec["protocol"]["seeds"])
    lines = [
        f'<section id="task-{escape(slug)}">',
        f"<h2>{escape(name)} <code>{escape(spec.id)}</code></h2>",
        *_paragraph([spec["task"]["description"] + "."]),
        *_paragraph([protocol_line(spec, n_test_starts(methods))], "protocol"),
        *_paragraph(paper_lines(spec), "muted"),
    ]
    cols = _columns(rows, PROVENANCE_COLUMNS)
    if top:
        lines += html_table(top, cols, f"rank-{slug}")
    else:
        lines.append(f'<p class="muted">No method has a record for each of the protocol\'s {need} seeds yet.</p>')
    if rest:
        lines += [
            f"<h3>Unranked: fewer than the protocol's {need} seeds (never ranked, in no comparison)</h3>",
            *html_table(rest, cols, f"unranked-{slug}", "sortable unranked"),
        ]
    prov = ["Rank", "Method", "Seeds", *PROVENANCE_COLUMNS]
    lines += [
        "<details>",
        f"<summary>Provenance of these rows: commits, dates, compute, run folders (also in "
        f'<a href="{DETAILS_NAME}#{escape(anchor(name))}">{DETAILS_NAME}</a>)</summary>',
        *html_table(rows, [c for c in prov if any(c in r for r in rows)], f"provenance-{slug}"),
        "</details>",
        "<figure>",
        f'<img src="{escape(figure_file(name))}" alt="{escape(name)}: performance profile of the success rate, IQM '
        'with its 95% interval per method, probability of improvement between ranked methods">',
        "<figcaption>Left: the fraction of each method's runs whose test-start success rate exceeds each "
        "threshold (performance profile), with a 95% bootstrap band. Middle: the interquartile mean of the "
        "primary metric with its 95% bootstrap interval (unranked methods in grey). Right: the probability that "
        "a run of the higher-ranked method beats a run of the other (ties count half), ranked methods on the "
        f"protocol's seeds only. Bootstraps: {stats.DEFAULT_REPS} resamples, seed {stats.DEFAULT_SEED}."
        "</figcaption>",
        "</figure>",
        "</section>",
    ]
    return lines


def _aggregate(by_task: dict[str, dict[str, list[dict[str, Any]]]]) -> list[str]:
    rows = aggregate(by_task)
    if not rows:
        return []
    methods, tasks = compared_tasks(by_task)
    left = sorted({m for ms in by_task.values() for m in ms} - set(methods), key=method_key)
    lines = [
        '<section id="all-tasks">',
        "<h2>All tasks (like with like, bootstrap stratified by task)</h2>",
        *_paragraph(
            [
                f"Success rate over the runs of each method on the same {len(tasks)} tasks, those where every",
                f"method below has records: {', '.join(tasks)}. Methods are compared on a common task set, so",
                "that none looks better for having run on easier tasks only; the bootstrap resamples runs within",
                "each task (stratified, as rliable); ranks and ties as in the task tables.",
            ]
        ),
    ]
    if left:
        lines += _paragraph(["Not in this table: " + ", ".join(f"`{m}`" for m in left) + "."], "muted")
    return [*lines, *html_table(rows, _columns(rows), "rank-all-tasks", wide=()), "</section>"]


def _header(by_task: Mapping[str, Any]) -> list[str]:
    nav = " ".join(f'<a href="#task-{escape(_slug(t))}">{escape(t)}</a>' for t in sorted(by_task))
    return [
        "<header>",
        "<h1>barc-bench leaderboard</h1>",
        '<p class="muted">Generated by <code>barc-bench leaderboard</code> from '
        "<code>leaderboard/results/*.jsonl</code>; do not edit by hand. The same rows as Markdown: "
        f'<a href="README.md">README.md</a> (the ranking, how to read it) and <a href="{DETAILS_NAME}">'
        f"{DETAILS_NAME}</a> (the paper's statements, times to solve, provenance).</p>",
        "<ul>",
        "<li><strong>Rank</strong>: by the mean over seeds of the task's primary metric, best first; 1 + the "
        f"number of methods whose {CONFIDENCE:.0%} interval lies entirely above; a shared rank (<code>=N</code>) "
        "is a tie. Only a method with a record for every protocol seed is ranked; the others are listed apart.</li>",
        f"<li><strong>Intervals</strong>: {CONFIDENCE:.0%} percentile bootstrap over seeds ({stats.DEFAULT_REPS} "
        f"resamples, seed {stats.DEFAULT_SEED}); IQM: the interquartile mean.</li>",
        "<li><strong>Sorting</strong>: click a column's header (again: the other way).</li>",
        "</ul>",
        f"<nav>{nav}" + (' <a href="#all-tasks">All tasks</a>' if len(by_task) > 1 else "") + "</nav>",
        "</header>",
    ]


def build_html(
    records_by_file: Mapping[str, Sequence[Any]],
    verified: set[str] | None = None,
    page_dir: str = PAGE_DIR,
    bound: set[str] | None = None,
) -> str:
    """The HTML page from the records of every results file (see the module docstring)."""
    by_task = group_by_task(records_by_file)
    lines = [
        "<!DOCTYPE html>",
        '<html lang="en">',
        "<head>",
        '<meta charset="utf-8">',
        f'<meta http-equiv="Content-Security-Policy" content="{escape(_csp(), quote=False)}">',  # no " in it
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        "<title>barc-bench leaderboard</title>",
        f"<style>\n{STYLE}\n</style>",
        "</head>",
        "<body>",
        *_header(by_task),
        "<main>",
    ]
    if not by_task:
        lines.append("<p>No results yet. Evaluate a finished run with <code>barc-bench evaluate RUN_DIR</code>.</p>")
    else:
        agents = method_agents(by_task)
        lines += ['<section id="methods">', "<h2>Methods</h2>", "<ul>"]
        lines += [f"<li>{md_inline(f'`{m}`: ' + describe_method(m, agents.get(m)))}</li>" for m in all_methods(by_task)]
        lines += ["</ul>", "</section>"]
        for name in sorted(by_task):
            lines += task_section(load_spec(name), by_task[name], verified, page_dir, bound)
        lines += _aggregate(by_task)
    lines += ["</main>", f"<script>{SCRIPT}</script>", "</body>", "</html>", ""]
    return "\n".join(lines)


def write_html(results_dir: str | Path, out: str | Path) -> Path:
    """Read ``results_dir`` (raises ResultsError on a malformed line) and write the HTML page to ``out``."""
    records, verified, bound = load_board(results_dir)
    out = Path(out)
    remove_stale_temps(out)
    atomic_write_bytes(out, build_html(records, verified, bound=bound).encode())
    return out
