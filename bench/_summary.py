"""What the bench scripts share: the machine-readable last lines of every script (one ``bench-summary:`` JSON
line per headline figure, which ``bench/all.py``, ``make bench``, collects into one table) and a timer. Not a
bench script itself."""

from __future__ import annotations

import json
import statistics
import time
from collections.abc import Callable

PREFIX = "bench-summary: "


def summary(script: str, figure: str, value: float, unit: str = "x", target: str = "") -> None:
    """Print one headline figure of ``script`` (a ratio measured side by side in one run, unless ``unit`` says
    otherwise) and its target, if it has one."""
    line = {"script": script, "figure": figure, "value": float(value), "unit": unit, "target": target}
    print(PREFIX + json.dumps(line), flush=True)


def parse(stdout: str) -> list[dict]:
    """The summary lines of a bench script's output."""
    return [json.loads(line[len(PREFIX) :]) for line in stdout.splitlines() if line.startswith(PREFIX)]


def median_time(fn: Callable[[], object], repeats: int) -> float:
    """Median wall time of ``repeats`` calls of ``fn``, seconds."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)
