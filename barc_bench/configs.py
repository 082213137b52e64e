"""Typed config dataclasses built from user input (``--ppo``, ``--curriculum-config``, config.json): unknown
keys and wrongly typed values fail with one clear message naming the key."""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from typing import Any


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


def build(cls: type, values: dict[str, Any], what: str) -> Any:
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
