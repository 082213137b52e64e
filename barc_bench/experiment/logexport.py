"""A run's ``log.jsonl`` as flat scalars: CSV export (``barc-bench log-csv``) and TensorBoard scalars
(``barc-bench train --tensorboard DIR``).

A row's numbers are flattened with ``/`` (``time/total``, ``stage/...``); booleans become 0 / 1; lists (BaRC's
``brs_bounds``, the per-round ``round_log``) are left out. The CSV's ``iteration`` column is the log's own,
0-based; TensorBoard's step is the number of outer iterations done (``iteration + 1``), as people count them.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from barc_bench.experiment.logrow import LogRow

TENSORBOARD_MISSING = (
    "--tensorboard needs the tensorboard package: pip install 'barc-bench[tensorboard]' (or pip install tensorboard)"
)


def row_scalars(row: Mapping[str, Any], prefix: str = "") -> dict[str, float]:
    """The row's numbers and booleans, nested dicts flattened with ``/``; lists and strings left out."""
    out: dict[str, float] = {}
    for key, value in row.items():
        name = f"{prefix}{key}"
        if isinstance(value, bool):
            out[name] = float(value)
        elif isinstance(value, int | float):
            out[name] = float(value)
        elif isinstance(value, dict):
            out.update(row_scalars(value, f"{name}/"))
    return out


def log_csv(rows: Sequence[LogRow]) -> str:
    """CSV text of log rows: one line per row, columns in order of first appearance (``iteration`` first);
    a row without a column leaves it empty. Integers are written as integers."""
    flat = [row_scalars(r) for r in rows]
    columns: dict[str, None] = {"iteration": None}
    for r in flat:
        columns.update(dict.fromkeys(r))
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(list(columns))
    for r in flat:
        writer.writerow(["" if c not in r else _number(r[c]) for c in columns])
    return buf.getvalue()


def _number(x: float) -> str:
    return str(int(x)) if math.isfinite(x) and x == int(x) and abs(x) < 2**53 else repr(x)


def write_log_csv(run_dir: str | Path, out: str | Path) -> Path:
    """Write ``run_dir``'s log as CSV to ``out``; returns the path."""
    from barc_bench.experiment.rundir import read_log

    text = log_csv(read_log(Path(run_dir)))
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    return out


def require_tensorboard() -> None:
    """Raise one clear ValueError when the tensorboard package (``torch.utils.tensorboard``) is missing."""
    try:
        from torch.utils.tensorboard import SummaryWriter  # noqa: F401
    except ImportError:
        raise ValueError(TENSORBOARD_MISSING) from None


class TensorBoardLog:
    """One TensorBoard event folder per run: :meth:`write` adds a log row's scalars at step ``iteration + 1``."""

    def __init__(self, folders: Sequence[Path]):
        require_tensorboard()
        from torch.utils.tensorboard import SummaryWriter

        self.writers = [SummaryWriter(log_dir=str(f)) for f in folders]

    def write(self, j: int, row: LogRow) -> None:
        """Row ``row`` of run ``j``."""
        writer = self.writers[j]
        step = int(row["iteration"]) + 1
        for name, value in row_scalars(row).items():
            if name != "iteration":
                writer.add_scalar(name, value, step)
        writer.flush()

    def close(self) -> None:
        for w in self.writers:
            w.close()
