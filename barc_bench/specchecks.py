"""A task spec's checks of its common tables beyond keys and types (:func:`barc_bench.spec.validate` runs them):
values that load but mean nonsense or would exhaust the machine, and the ``[paper]`` table."""

from __future__ import annotations

import math
import re

from barc_bench.specbase import _NUM, SpecError

# Resource bounds, checked before anything is allocated: a spec beyond them would end in a MemoryError or a BRS
# solve of minutes. They are far above every registered task (largest grid 201 x 128 nodes, 153 test starts).
MAX_GRID_NODES = 4_000_000  # nodes of one subsystem grid (the solver holds ~20 float64 arrays of that size)
MAX_TEST_STARTS = 100_000
MAX_CURRICULUM_HORIZON = 10.0  # s, T of one ExpandBackwards
MAX_HORIZON_STEPS = 100_000  # env steps per episode
MAX_DISTURBANCE = 100.0  # |mean|, std or scale of a disturbance (the paper's are at most 1.5)
_NAME = re.compile(r"[A-Z][A-Za-z0-9]*")
METRICS = ("success", "return")


def _check_disturbance(where: str, data: dict) -> None:
    """A disturbance's numbers within :data:`MAX_DISTURBANCE` (noise of more only breaks the simulation)."""
    for key, value in data.get("disturbance", {}).items():
        if isinstance(value, _NUM) and not isinstance(value, bool) and abs(value) > MAX_DISTURBANCE:
            raise SpecError(f"{where}: key 'disturbance.{key}' = {value} exceeds {MAX_DISTURBANCE:g} in size")


def _check_sane(where: str, data: dict) -> None:
    """Values that load and run, but mean nonsense or would exhaust the machine: names usable in ids and file
    names, versions, the metric, costs, tolerances, discount, and resource bounds."""
    task = data["task"]
    if not isinstance(task.get("name"), str) or not _NAME.fullmatch(task["name"]):
        raise SpecError(f"{where}: key 'task.name' must be a CamelCase identifier like 'Car', got {task.get('name')!r}")
    if not isinstance(task.get("version"), int) or isinstance(task.get("version"), bool) or task["version"] < 0:
        raise SpecError(f"{where}: key 'task.version' must be a non-negative integer, got {task.get('version')!r}")
    metric = data["protocol"].get("metric")
    if metric not in METRICS:
        raise SpecError(f"{where}: key 'protocol.metric' must be one of {list(METRICS)}, got {metric!r}")
    gamma = data.get("ppo", {}).get("gamma")
    if gamma is not None and not (isinstance(gamma, _NUM) and not isinstance(gamma, bool) and 0 < gamma <= 1):
        raise SpecError(f"{where}: key 'ppo.gamma' must be in (0, 1], got {gamma!r}")
    for table in ("reward", "goal"):
        for key, v in data.get(table, {}).items():
            if isinstance(v, _NUM) and not isinstance(v, bool) and v < 0 and (key.endswith(("cost", "tol"))):
                raise SpecError(f"{where}: key '{table}.{key}' must be non-negative, got {v}")
    scale = data.get("arena", {}).get("half_width")
    for key in ("pos_tol",):
        v = data.get("goal", {}).get(key)
        if isinstance(v, _NUM) and isinstance(scale, _NUM) and v > scale:
            raise SpecError(
                f"{where}: key 'goal.{key}' = {v} exceeds the arena's half width {scale}: every state succeeds"
            )
    _check_disturbance(where, data)
    if data["time"]["horizon"] > MAX_HORIZON_STEPS:
        raise SpecError(f"{where}: key 'time.horizon' = {data['time']['horizon']} exceeds {MAX_HORIZON_STEPS} steps")
    count = data.get("test_starts", {}).get("count")
    if isinstance(count, _NUM) and count > MAX_TEST_STARTS:
        raise SpecError(f"{where}: key 'test_starts.count' = {count} exceeds {MAX_TEST_STARTS}")
    cur = data.get("curriculum", {})
    h = cur.get("horizon")
    if isinstance(h, _NUM) and not 0 < h <= MAX_CURRICULUM_HORIZON:
        raise SpecError(f"{where}: key 'curriculum.horizon' must be in (0, {MAX_CURRICULUM_HORIZON}] s, got {h}")
    for name, nodes in cur.get("grid", {}).items():
        if isinstance(nodes, list) and all(isinstance(n, int) and not isinstance(n, bool) for n in nodes):
            total = math.prod(nodes)
            if total > MAX_GRID_NODES:
                gib = total * 8 * 20 / 2**30
                raise SpecError(
                    f"{where}: key 'curriculum.grid.{name}' = {nodes} is {total:,} nodes (about {gib:,.0f} GiB for "
                    f"the solver); at most {MAX_GRID_NODES:,}"
                )


# The ``[paper]`` table (module docstring): key -> type; a spec gives either the statements or ``same_as``.
PAPER_KEYS: dict[str, type] = {"reference": str, "metric": str, "methods": dict, "note": str}
PAPER_SAME_AS_KEYS: dict[str, type] = {"same_as": str, "note": str}
NOT_INHERITED = ("paper",)  # tables a variant does not take from the file it extends
_METHOD = re.compile(r"[a-z][a-z0-9_]*(@[A-Z][A-Za-z0-9]*)?")  # a curriculum, or curriculum@TrainTaskName
MAX_PAPER_TEXT = 200  # characters of one statement: a table cell, not a paragraph


def _check_paper(where: str, data: dict) -> None:
    """The ``[paper]`` table: its keys and types, the metric, method names and short non-empty statements."""
    paper = data.get("paper")
    if paper is None:
        return
    if not isinstance(paper, dict):
        raise SpecError(f"{where}: key 'paper' must be a table")
    keys = PAPER_SAME_AS_KEYS if "same_as" in paper else PAPER_KEYS
    for key in paper:
        if key not in keys:
            what = "with 'paper.same_as'" if keys is PAPER_SAME_AS_KEYS else f"(known: {sorted(PAPER_KEYS)})"
            raise SpecError(f"{where}: unknown key 'paper.{key}' {what}")
    for key, typ in keys.items():
        if key != "note" and key not in paper:
            raise SpecError(f"{where}: missing key 'paper.{key}'")
        v = paper.get(key)
        if v is not None and (not isinstance(v, typ) or (typ is str and not v.strip())):
            raise SpecError(f"{where}: key 'paper.{key}' must be a non-empty {typ.__name__}, got {v!r}")
    if "same_as" in paper:
        if not _NAME.fullmatch(paper["same_as"]):
            raise SpecError(f"{where}: key 'paper.same_as' must be a task name like 'Car', got {paper['same_as']!r}")
        return
    if paper["metric"] not in METRICS:
        raise SpecError(f"{where}: key 'paper.metric' must be one of {list(METRICS)}, got {paper['metric']!r}")
    if not paper["methods"]:
        raise SpecError(f"{where}: table [paper.methods] needs at least one method")
    for method, text in paper["methods"].items():
        if not _METHOD.fullmatch(method):
            raise SpecError(f"{where}: key 'paper.methods.{method}' is not a method name like 'barc' or 'none@Task'")
        if not isinstance(text, str) or not text.strip() or len(text) > MAX_PAPER_TEXT or "|" in text:
            raise SpecError(
                f"{where}: key 'paper.methods.{method}' must be a statement of 1 to {MAX_PAPER_TEXT} characters "
                f"without '|', got {text!r}"
            )
