"""Environments: gymnasium Env, native VectorEnv and TorchRL EnvBase over one batched simulator.

``make_torchrl_env`` and ``BarcTorchEnv`` are imported lazily, so ``import barc_bench`` never imports torch.

Each task's class docstring is its specification (:class:`~barc_bench.kinds.car.task.CarTask`,
:class:`~barc_bench.kinds.planar_quad.task.QuadTask`): action and observation spaces, reward, starting state,
episode end, ``gymnasium.make`` arguments and version history.

**Versions.** A task id ends in ``-vN``, N = ``task.version`` of its spec file (``tasks/*.toml``). N is bumped
by any change to the dynamics, the observation, the reward, the starting states, the episode end
(termination or truncation), or the test starts and protocol numbers a recorded result depends on
(``[test_starts]``, ``[protocol]``): anything that can change a trajectory or a result. A refactor that keeps
observations, rewards, terminations and trajectories bit-identical does not bump it. A variant file inherits
``task.version`` from the file it ``extends`` unless it sets its own. The old version stays registered only
if its spec file is kept; otherwise the new version replaces it (today :func:`barc_bench.spec.all_specs`
keys specs by ``task.name``, which must be unique, so keeping an old version beside a new one needs that
key to become the id first). Each bump adds a line to the task class's version history.
"""

from typing import Any

_LAZY = {"make_torchrl_env": "barc_bench.envs.torchrl_env", "BarcTorchEnv": "barc_bench.envs.torchrl_env"}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["BarcTorchEnv", "make_torchrl_env"]
