"""barc-bench: MuJoCo benchmark suite for curriculum RL (BaRC, Ivanovic et al., ICRA 2019).

``import barc_bench`` registers every task of ``tasks/*.toml`` with gymnasium as ``barc_bench/<Name>-v0``.
Headless rendering uses EGL unless ``MUJOCO_GL`` is already set (it must be set before mujoco is imported).

Names that need torch or mujoco (:func:`load_policy`, :func:`evaluate_agent`, ...) are imported on first use
(module ``__getattr__``), so ``import barc_bench`` and ``barc-bench --help`` stay fast.
``from barc_bench import suite`` is the dm_control suite.

Task kinds from outside the package (CONTRIBUTING, "A new kind") are modules that register themselves when
imported. ``BARC_BENCH_KINDS`` names them for every process, the CLI's and a sweep's included: a list of
``.py`` files or module names, separated by ``os.pathsep`` (``:``); ``import barc_bench`` imports each.
"""

import importlib
import os
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

from barc_bench import kinds  # noqa: E402, F401 (registers the built-in task kinds)
from barc_bench.spec import (  # noqa: E402
    get_spec,
    load_spec,  # noqa: E402
    make,
    register_all,
    task_ids,
)

__version__ = "0.4.0"

# Lazily exported names: name -> "module:attribute", imported on first access.
_LAZY = {
    "load_policy": "barc_bench.pretrained:load_policy",
    "published_policy": "barc_bench.pretrained:published_policy",
    "evaluate_agent": "barc_bench.benchmark.agents:evaluate_agent",
    "load_mlp": "barc_bench.rl.mlp_file:load_mlp",
}

__all__ = ["get_spec", "load_spec", "make", "register_all", "task_ids", *_LAZY]


def __getattr__(name: str) -> Any:
    if name not in _LAZY:
        raise AttributeError(f"module 'barc_bench' has no attribute {name!r}")
    module, attr = _LAZY[name].split(":")
    value = getattr(importlib.import_module(module), attr)
    globals()[name] = value  # later accesses skip __getattr__
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


register_all()


def _load_kind_modules() -> None:
    """Import the task-kind modules ``BARC_BENCH_KINDS`` names (files or module names); each registers itself."""
    for item in filter(None, os.environ.get("BARC_BENCH_KINDS", "").split(os.pathsep)):
        if item.endswith(".py"):
            import importlib.util
            import sys
            from pathlib import Path

            path = Path(item).resolve()
            if not path.is_file():
                raise ImportError(f"BARC_BENCH_KINDS: task-kind module {item} does not exist")
            loaded = sys.modules.get(path.stem)
            if loaded is not None and getattr(loaded, "__file__", None) == str(path):
                continue
            spec = importlib.util.spec_from_file_location(path.stem, path)
            module = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
            sys.modules[path.stem] = module  # before it runs: its dataclasses look it up
            spec.loader.exec_module(module)  # type: ignore[union-attr]
        else:
            importlib.import_module(item)


_load_kind_modules()
