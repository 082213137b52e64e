"""``barc-bench train`` as a library call: a population trained into its run folders, with an optional
TensorBoard copy of the log."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from barc_bench.experiment.logrow import LogRow
from barc_bench.experiment.runner import Population, RunConfig


def train(
    outs: Sequence[Path | str],
    configs: Sequence[RunConfig],
    resume: bool = False,
    allow_changes: bool = False,
    tensorboard: Sequence[Path] | None = None,
) -> list[tuple[list[LogRow], dict[str, Any] | None]]:
    """Train (or continue) the population of run folders ``outs``; ``tensorboard``: one event folder per
    seed, which also gets a resumed run's earlier rows. Returns each seed's log rows and ``solved_at``."""
    tb = None
    if tensorboard is not None:
        from barc_bench.experiment.logexport import TensorBoardLog, require_tensorboard

        require_tensorboard()  # before any training: a missing package fails at once
        tb = TensorBoardLog(tensorboard)
    try:
        population = Population(outs, configs, resume=resume, allow_changes=allow_changes)
        try:
            if tb is not None:  # a resumed run's earlier rows first, so the event folder holds the whole run
                for j, member in enumerate(population.members):
                    for row in member.rows():
                        tb.write(j, row)
            logs = population.run(on_row=tb.write if tb is not None else None)
        finally:
            population.close()
    finally:
        if tb is not None:
            tb.close()
    return [(rows, member.solved_at) for rows, member in zip(logs, population.members, strict=True)]
