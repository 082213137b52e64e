"""What every part of a task spec shares: the namespace, the data folders, the error type, and the value
checks' helpers (:mod:`barc_bench.spec` loads specs; :mod:`barc_bench.kinds` holds the task kinds)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

NAMESPACE = "barc_bench"


def data_dir(name: str) -> Path:
    """Folder ``assets`` or ``tasks``: inside the installed package, else at the source tree's top."""
    here = Path(__file__).resolve().parent
    for candidate in (here / name, here.parent / name):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError(f"barc_bench data folder {name!r} not found next to {here}")


class SpecError(ValueError):
    """A task spec file is missing, malformed or has a bad key."""


_NUM = (int, float)
_LIST = list


def _positive(where: str, data: dict, keys: list[str], allow_zero: bool = False) -> None:
    for key in keys:
        table, name = key.split(".")
        v = data[table][name]
        if not (v >= 0 if allow_zero else v > 0):
            raise SpecError(f"{where}: key '{key}' must be {'non-negative' if allow_zero else 'positive'}, got {v}")


def _numbers(where: str, key: str, v: Any, n: int) -> list[float]:
    if not (
        isinstance(v, list)
        and len(v) == n
        and all(isinstance(x, _NUM) and not isinstance(x, bool) and math.isfinite(x) for x in v)
    ):
        raise SpecError(f"{where}: key '{key}' must be a list of {n} finite numbers, got {v!r}")
    return [float(x) for x in v]
