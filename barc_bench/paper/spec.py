"""A paper file (``barc_bench/paper/<name>.toml``, e.g. ``barc.toml``) loaded into typed descriptions, strictly:
an unknown or misspelt key, a task or method that does not exist, or a rule's parameter of the wrong type
fails at load, naming the file and the key.

- ``[paper]``: ``title`` and ``runs``, the folder inside the leaderboard folder that the experiments' runs
  are published to.
- ``[experiments.<name>]``: what ``barc-bench reproduce <name>`` trains. ``what``; ``jobs``, a list of
  ``{task, methods}`` (task names; one :class:`~barc_bench.experiment.job.Job` per method, on the task's
  protocol seeds and budget); ``brs_horizons`` (s) of the BRS figure of the first task; ``figure``, a kind of
  :mod:`barc_bench.paper.figures` with its options.
- ``[[claims]]``: one row of the claims table each: ``id``, ``claim`` (the row's words), ``paper`` (the
  paper's value or statement), ``where`` (where the paper says it), ``task`` and ``methods`` (names),
  optional ``runs`` (default ``[paper] runs``) and ``rule``: ``kind`` (a key of
  :data:`barc_bench.paper.rules.RULES`) and that kind's parameters.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from barc_bench.experiment.job import Job
from barc_bench.spec import SpecError, load_spec

HERE = Path(__file__).resolve().parent
FIGURE_KINDS = ("success", "start_return")
X_KEYS = ("iteration", "wall_time")


@dataclass(frozen=True)
class Style:
    """How a task's lines look on a figure: a legend note after the method's label, and a colour."""

    label: str = ""
    colour: str | None = None


@dataclass(frozen=True)
class Figure:
    """An experiment's learning-curve figure: its kind, x axes, title (default from ``what``), task styles."""

    kind: str = "success"
    x: tuple[str, ...] = ("iteration",)
    title: str | None = None
    styles: dict[str, Style] = field(default_factory=dict)


@dataclass(frozen=True)
class Experiment:
    """One experiment of the paper: the jobs ``barc-bench reproduce`` trains, and its figures."""

    name: str
    what: str
    jobs: tuple[Job, ...]
    brs_horizons: tuple[float, ...]
    figure: Figure

    def seeds(self) -> list[int]:
        """The seeds of its jobs (all jobs of an experiment train the same seeds)."""
        return self.jobs[0].seed_list()

    def tasks(self) -> list[str]:
        """Its task names, in order, each once."""
        return list(dict.fromkeys(job.task_name for job in self.jobs))


@dataclass(frozen=True)
class Claim:
    """One claim of the paper and the rule that measures it (:mod:`barc_bench.paper.rules`)."""

    id: str
    claim: str
    paper: str
    where: str
    task: str
    methods: tuple[str, ...]
    runs: str
    rule: Any  # the parameters dataclass of the rule's kind
    paper_runs: int | None = None
    """How many runs the paper's statement covers (all of them show it): the count a claim's seeds are tested
    against (None: a claim about a mean or an ordering, not a count)."""


@dataclass(frozen=True)
class Paper:
    """A paper file: title, the folder its runs are published to, experiments by name, claims in order."""

    name: str
    title: str
    runs: str
    experiments: dict[str, Experiment]
    claims: tuple[Claim, ...]

    def grid(self) -> dict[tuple[str, str], Job]:
        """Every job of its experiments by (task name, method)."""
        return {(j.task_name, j.curriculum): j for e in self.experiments.values() for j in e.jobs}


class PaperError(SpecError):
    """A paper file that does not load; the message names the file and the key."""


def _keys(where: str, table: Any, required: set[str], optional: set[str] = frozenset()) -> dict:
    if not isinstance(table, dict):
        raise PaperError(f"{where}: must be a table")
    unknown = sorted(set(table) - required - optional)
    if unknown:
        raise PaperError(f"{where}: unknown key {unknown[0]!r} (known: {sorted(required | optional)})")
    missing = sorted(required - set(table))
    if missing:
        raise PaperError(f"{where}: missing key {missing[0]!r}")
    return table


def _task(where: str, name: Any) -> str:
    try:
        return load_spec(name).name
    except (KeyError, TypeError):
        raise PaperError(f"{where}: no task {name!r} (a task name such as 'Car')") from None


def _methods(where: str, methods: Any) -> tuple[str, ...]:
    from barc_bench.curricula import CURRICULA

    if not isinstance(methods, list) or not methods or any(m not in CURRICULA for m in methods):
        raise PaperError(f"{where}: methods must be a non-empty list of {sorted(CURRICULA)}, got {methods!r}")
    return tuple(methods)


def _figure(where: str, table: dict) -> Figure:
    _keys(where, table, set(), {"kind", "x", "title", "styles"})
    fig = Figure(**{k: tuple(v) if k == "x" else v for k, v in table.items() if k != "styles"})
    if fig.kind not in FIGURE_KINDS or any(x not in X_KEYS for x in fig.x):
        raise PaperError(f"{where}: kind must be one of {FIGURE_KINDS} and x of {X_KEYS}, got {table!r}")
    styles = {}
    for task, style in table.get("styles", {}).items():
        styles[_task(f"{where}.styles", task)] = Style(
            **_keys(f"{where}.styles.{task}", style, set(), {"label", "colour"})
        )
    return Figure(fig.kind, fig.x, fig.title, styles)


def _experiment(where: str, name: str, table: dict) -> Experiment:
    _keys(where, table, {"what", "jobs", "brs_horizons"}, {"figure"})
    jobs = []
    for i, entry in enumerate(table["jobs"]):
        _keys(f"{where}.jobs[{i}]", entry, {"task", "methods"})
        task = load_spec(_task(f"{where}.jobs[{i}]", entry["task"])).id
        jobs += [Job(task, m) for m in _methods(f"{where}.jobs[{i}]", entry["methods"])]
    if len({tuple(j.seed_list()) for j in jobs}) > 1:
        raise PaperError(f"{where}: its tasks have different protocol seeds; an experiment trains one seed list")
    horizons = tuple(float(h) for h in table["brs_horizons"])
    return Experiment(name, table["what"], tuple(jobs), horizons, _figure(f"{where}.figure", table.get("figure", {})))


def _claim(where: str, table: dict, runs: str) -> Claim:
    from barc_bench.paper.rules import build_rule, kind_of

    _keys(where, table, {"id", "claim", "paper", "where", "task", "methods", "rule"}, {"runs", "paper_runs"})
    for key in ("id", "claim", "paper", "where"):
        if not isinstance(table[key], str) or not table[key]:
            raise PaperError(f"{where}: key {key!r} must be a non-empty string")
    methods = _methods(where, table["methods"])
    rule = build_rule(f"{where}.rule", table["rule"], len(methods))
    task = _task(where, table["task"])
    paper_runs = table.get("paper_runs")
    if paper_runs is not None and (not isinstance(paper_runs, int) or isinstance(paper_runs, bool) or paper_runs < 1):
        raise PaperError(f"{where}: key 'paper_runs' must be a positive integer, got {paper_runs!r}")
    if paper_runs is None and kind_of(rule).counts:
        raise PaperError(f"{where}: a rule of kind {table['rule']['kind']!r} tests a count: it needs paper_runs")
    return Claim(
        table["id"],
        table["claim"],
        table["paper"],
        table["where"],
        task,
        methods,
        table.get("runs", runs),
        rule,
        paper_runs,
    )


def load_paper(path: str | Path = HERE / "barc.toml", claims: bool = True) -> Paper:
    """The paper file at ``path`` (default the BaRC paper, ``barc_bench/paper/barc.toml``); ``claims=False``
    leaves its claims out (the CLI's start-up reads only the experiments)."""
    path = Path(path)
    where = path.name
    with open(path, "rb") as f:
        data = _keys(where, tomllib.load(f), {"paper", "experiments", "claims"})
    head = _keys(f"{where}: [paper]", data["paper"], {"title", "runs"})
    experiments = {n: _experiment(f"{where}: [experiments.{n}]", n, t) for n, t in data["experiments"].items()}
    found = tuple(_claim(f"{where}: claims[{i}]", t, head["runs"]) for i, t in enumerate(data["claims"]) if claims)
    ids = [c.id for c in found]
    if len(set(ids)) != len(ids):
        raise PaperError(f"{where}: claim ids must differ, got {ids}")
    return Paper(path.stem, head["title"], head["runs"], experiments, found)
