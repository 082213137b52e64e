"""Environments: gymnasium Env, native VectorEnv and TorchRL EnvBase over one batched simulator.

``make_torchrl_env`` and ``BarcTorchEnv`` are imported lazily, so ``import barc_bench`` never imports torch.
"""

from typing import Any

_LAZY = {"make_torchrl_env": "barc_bench.envs.torchrl_env", "BarcTorchEnv": "barc_bench.envs.torchrl_env"}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["BarcTorchEnv", "make_torchrl_env"]
