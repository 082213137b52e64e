"""Analytic curriculum models for BaRC: ``get("car5d")``, ``get("quad6d")``."""

from __future__ import annotations

from collections.abc import Callable

from barc_bench.models.base import CurriculumModel
from barc_bench.models.car5d import build_car5d
from barc_bench.models.quad6d import build_quad6d
from barc_bench.spec import TaskSpec, load_spec

# model name -> (builder, default task spec name)
_MODELS: dict[str, tuple[Callable[[TaskSpec], CurriculumModel], str]] = {
    "car5d": (build_car5d, "Car"),
    "quad6d": (build_quad6d, "PlanarQuad"),
}


def get(name: str, spec: TaskSpec | None = None) -> CurriculumModel:
    """Curriculum model ``name`` built from ``spec`` (default: the model's own task, Car or PlanarQuad)."""
    if name not in _MODELS:
        raise KeyError(f"unknown curriculum model {name!r}; known: {sorted(_MODELS)}")
    build, default = _MODELS[name]
    return build(load_spec(default) if spec is None else spec)


def names() -> list[str]:
    """Registered curriculum model names."""
    return sorted(_MODELS)


__all__ = ["CurriculumModel", "from_spec", "get", "names"]


def from_spec(spec: TaskSpec) -> CurriculumModel:
    """The model named by the spec's ``curriculum.model``, built from that spec."""
    from barc_bench.models.base import need

    return get(need(spec, "curriculum.model"), spec)
