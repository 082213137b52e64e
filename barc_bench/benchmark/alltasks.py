"""The leaderboard's all-tasks table: methods compared like with like, on the tasks where each of them has
records, with a bootstrap stratified by task."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from barc_bench.benchmark import stats
from barc_bench.benchmark.ranking import CONFIDENCE, _fmt, _table, method_key, ranked

# task name -> method -> its latest records (read as mappings: the page shows records it has not validated too)
ByTask = Mapping[str, Mapping[str, Sequence[Mapping[str, Any]]]]


def compared_tasks(by_task: ByTask) -> tuple[list[str], list[str]]:
    """(methods, tasks) of the all-tasks comparison. It starts from the methods with records on two or more
    tasks, over the tasks where each of them has records; then the method with the fewest tasks (the last in
    method order among equals) leaves, one at a time. Of the method sets met on the way whose common tasks
    number two or more, the table compares the one with the most (method, task) cells, ties going to the one
    with more tasks: a method run on a few tasks only does not shrink the comparison of the others."""
    tasks_of: dict[str, set[str]] = {}
    for task, by_method in by_task.items():
        for m in by_method:
            tasks_of.setdefault(m, set()).add(task)
    methods = sorted((m for m, ts in tasks_of.items() if len(ts) >= 2), key=method_key)

    def common(ms: list[str]) -> set[str]:
        return set.intersection(*(tasks_of[m] for m in ms)) if ms else set()

    best: tuple[list[str], list[str]] = ([], [])
    while methods:
        tasks = sorted(common(methods))
        if len(tasks) >= 2 and (len(methods) * len(tasks), len(tasks)) > (len(best[0]) * len(best[1]), len(best[1])):
            best = (list(methods), tasks)
        methods.remove(min(reversed(methods), key=lambda m: len(tasks_of[m])))
    return best


def aggregate(by_task: ByTask) -> list[dict[str, str]]:
    """Across the tasks of :func:`compared_tasks`, per compared method: success mean and IQM over its runs, with
    intervals from the bootstrap stratified by task (runs are resampled within each task), ranked by the mean
    with the rule of the task tables."""
    methods, tasks = compared_tasks(by_task)
    strata = {m: [[r["success_rate"] for r in by_task[t][m]] for t in tasks] for m in methods}
    cis = {
        m: {
            name: stats.stratified_bootstrap(s, stats.STATISTICS[name], confidence=CONFIDENCE)
            for name in ("mean", "iqm")
        }
        for m, s in strata.items()
    }
    rows = []
    for method, rank in ranked({m: c["mean"] for m, c in cis.items()}):
        rows.append(
            {
                "Rank": rank,
                "Method": f"`{method}`",
                "Tasks": str(len(tasks)),
                "Runs": str(sum(map(len, strata[method]))),
                "Success mean [95% CI]": _fmt(cis[method]["mean"], ".3f"),
                "Success IQM [95% CI]": _fmt(cis[method]["iqm"], ".3f"),
            }
        )
    return rows


def aggregate_section(by_task: ByTask) -> list[str]:
    rows = aggregate(by_task)
    if not rows:
        return []
    methods, tasks = compared_tasks(by_task)
    left = sorted({m for ms in by_task.values() for m in ms} - set(methods), key=method_key)
    lines = [
        "## All tasks (like with like, bootstrap stratified by task)",
        "",
        f"Success rate over the runs of each method on the same {len(tasks)} tasks, those where every method below",
        f"has records: {', '.join(tasks)}. Averaging each method over the tasks it happens to have would",
        "mix easy and hard tasks differently per method (a method run only on the easier tasks would look",
        "better), so methods are compared on a common task set instead. From the methods with records on two",
        "or more tasks, the method with the fewest tasks leaves, one at a time; of the sets met on the way with",
        "two or more common tasks, the one with the most (method, task) cells is compared (ties: more tasks).",
        "The bootstrap resamples runs within each task separately (stratified, as rliable); ranks and ties as",
        "in the task tables. The success rate is the one metric every task has (returns differ in scale).",
        "",
    ]
    if left:
        counts = {m: sum(m in ms for ms in by_task.values()) for m in left}
        lines += [
            "Not in this table: "
            + ", ".join(f"`{m}` ({counts[m]} task{'s' if counts[m] != 1 else ''})" for m in left)
            + ".",
            "",
        ]
    return [*lines, *_table(rows), ""]
