"""What every part of a task spec shares: the namespace, the data folders, the error type, and the value
checks' helpers (:mod:`barc_bench.spec` loads specs; :mod:`barc_bench.kinds` holds the task kinds)."""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from pathlib import Path
from typing import Any

NAMESPACE = "barc_bench"
# the source checkout (of an editable install): its leaderboard/ holds the published runs, its git the commit
SOURCE_ROOT = Path(__file__).resolve().parents[1]


def data_dir(name: str) -> Path:
    """Folder ``tasks``: inside the installed package, else at the source tree's top."""
    here = Path(__file__).resolve().parent
    for candidate in (here / name, here.parent / name):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError(f"barc_bench data folder {name!r} not found next to {here}")


class SpecError(ValueError):
    """A task spec file is missing, malformed or has a bad key."""


_NUM = (int, float)
_LIST = list
# a curriculum-model bound a spec sets to "derived" is derived from the other sets, as when the key is left out
# (a variant cannot delete a key it inherits; CarReleasedPaperBRS switches the released fixed bounds back)
DERIVED = "derived"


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


# -- typed configs from user input (``--ppo``, ``--curriculum-config``, config.json) -----------------------
# Unknown keys and wrongly typed values fail with one clear message naming the key.
def _allowed(hint: Any) -> tuple[type, ...]:
    """Python types a field annotated ``hint`` accepts (int for float fields; tuples as lists from JSON)."""
    if isinstance(hint, types.UnionType) or typing.get_origin(hint) is typing.Union:
        return tuple(t for arg in typing.get_args(hint) for t in _allowed(arg))
    origin = typing.get_origin(hint) or hint
    if hint is type(None):
        return (type(None),)
    if origin is float:
        return (float, int)
    if origin is tuple:
        return (tuple, list)
    return (origin,)


def build_config(cls: type, values: dict[str, Any], what: str) -> Any:
    """``cls(**values)`` after checking every key exists and every value has the field's type."""
    if not isinstance(values, dict):
        raise ValueError(f"{what} must be a JSON object of settings, got {values!r}")
    hints = typing.get_type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(values) - set(names))
    if unknown:
        raise ValueError(f"unknown {what} keys {unknown}; known: {names}")
    for key, value in values.items():
        allowed = _allowed(hints[key])
        if isinstance(value, bool) and bool not in allowed:
            raise ValueError(f"{what} key {key!r} must be {hints[key]}, got {value!r}")
        if not isinstance(value, allowed):
            raise ValueError(f"{what} key {key!r} must be {hints[key]}, got {value!r}")
        if isinstance(value, float) and not math.isfinite(value):
            raise ValueError(f"{what} key {key!r} must be finite, got {value!r}")
    return cls(**values)
