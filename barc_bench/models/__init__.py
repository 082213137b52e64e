"""Analytic curriculum models for BaRC, each offered by a task kind (``TaskKind.models``):
``get("car5d")``, ``get("quad6d")``."""

from __future__ import annotations

from barc_bench.kindbase import KINDS, TaskKind
from barc_bench.models.base import CurriculumModel
from barc_bench.spec import TaskSpec, load_spec


def _offering(name: str) -> TaskKind:
    for kind in KINDS.values():
        if name in kind.models:
            return kind
    raise KeyError(f"unknown curriculum model {name!r}; known: {names()}")


def get(name: str, spec: TaskSpec | None = None) -> CurriculumModel:
    """Curriculum model ``name`` built from ``spec`` (default: the kind's own task, Car or PlanarQuad)."""
    kind = _offering(name)
    model = kind.model(name, load_spec(kind.default_task) if spec is None else spec)
    if not isinstance(model, CurriculumModel):
        raise TypeError(
            f"task kind {kind.name!r} built {type(model).__name__} for model {name!r}, not a CurriculumModel"
        )
    return model


def names() -> list[str]:
    """Registered curriculum model names (of every registered kind)."""
    return sorted(m for kind in KINDS.values() for m in kind.models)


__all__ = ["CurriculumModel", "from_spec", "get", "names"]


def from_spec(spec: TaskSpec) -> CurriculumModel:
    """The model named by the spec's ``curriculum.model``, built from that spec."""
    from barc_bench.models.base import need

    return get(need(spec, "curriculum.model"), spec)
