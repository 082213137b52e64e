"""The machine-readable last lines of every bench script: one ``bench-summary:`` JSON line per headline
figure, which ``bench/all.py`` (``make bench``) collects into one table. Not a bench script itself."""

from __future__ import annotations

import json

PREFIX = "bench-summary: "


def summary(script: str, figure: str, value: float, unit: str = "x", target: str = "") -> None:
    """Print one headline figure of ``script`` (a ratio measured side by side in one run, unless ``unit`` says
    otherwise) and its target, if it has one."""
    line = {"script": script, "figure": figure, "value": float(value), "unit": unit, "target": target}
    print(PREFIX + json.dumps(line), flush=True)


def parse(stdout: str) -> list[dict]:
    """The summary lines of a bench script's output."""
    return [json.loads(line[len(PREFIX) :]) for line in stdout.splitlines() if line.startswith(PREFIX)]
