"""Batched MuJoCo stepping: one model, the full physics state of N environments in one array.

A control step holds the control constant for ``substeps`` MuJoCo steps; all N environments advance in
one call of ``mujoco.rollout`` (C++, a persistent thread pool), which also returns every substep's state,
so per-substep checks (e.g. collisions) need no Python loop over physics steps.
"""

from __future__ import annotations

import copy
import os
from pathlib import Path
from typing import TYPE_CHECKING

import mujoco
import numpy as np
from mujoco import rollout

if TYPE_CHECKING:
    from barc_bench.spec import TaskSpec

STATE_SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS


def asset_file(folder: Path, spec: TaskSpec) -> Path:
    """The MJCF file a spec names (``task.asset``), a file of its kind's ``folder``."""
    name = str(spec["task"]["asset"])
    path = folder / name
    if Path(name).name != name or not path.is_file():
        known = sorted(p.name for p in folder.glob("*.xml"))
        raise FileNotFoundError(
            f"{spec.path.name}: key 'task.asset' is {name!r}, not a model of this kind; known: {known}"
        )
    return path


_THREAD_CAP: list[int | None] = [None]  # process-wide cap on stepping threads (``set_thread_cap``)


def set_thread_cap(threads: int | None) -> None:
    """Cap the stepping threads of every simulator made from now on in this process (``--threads``: a run
    on one thread must not start MuJoCo thread pools for its evaluations either); None lifts the cap."""
    _THREAD_CAP[0] = threads


def default_threads(num_envs: int) -> int:
    """Worker threads for stepping: one per core, at most one per env and the process cap (0 = the calling
    thread)."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    threads = min(cores, num_envs, _THREAD_CAP[0] or cores)
    return 0 if threads <= 1 else threads


class BatchedPhysics:
    """Full physics states ``(N, nstate)`` of N copies of one model, stepped together.

    State layout (``mjSTATE_FULLPHYSICS``): ``[time, qpos, qvel, act]`` (no plugins here). The slices
    ``qpos``, ``qvel``, ``act`` index the last axis of :attr:`state`. The model is not to be changed after
    construction: :attr:`step_model`, which the rollouts step, is a copy of it where the model has sensors.
    """

    def __init__(self, model: mujoco.MjModel, num_envs: int, substeps: int, nthread: int | None = None):
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        self.model = model
        self.num_envs = num_envs
        self.substeps = substeps
        self.nthread = default_threads(num_envs) if nthread is None else nthread
        self._datas = [mujoco.MjData(model) for _ in range(max(1, self.nthread))]
        self._pool = rollout.Rollout(nthread=self.nthread)
        # step() returns states only, so the rollouts skip the sensors (the quad's eight ray casts at every
        # substep). Sensors feed nothing back into the dynamics: the states are the same bits.
        self.step_model = model
        if model.nsensor:
            self.step_model = copy.copy(model)
            self.step_model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_SENSOR
        self._models = [self.step_model] * num_envs  # skip_checks needs one model per rollout
        nstate = mujoco.mj_stateSize(model, STATE_SPEC)
        nq, nv, na = model.nq, model.nv, model.na
        self.qpos = slice(1, 1 + nq)
        self.qvel = slice(1 + nq, 1 + nq + nv)
        self.act = slice(1 + nq + nv, 1 + nq + nv + na)
        if 1 + nq + nv + na != nstate:
            raise ValueError("model has plugin state; BatchedPhysics supports time, qpos, qvel, act only")
        data = mujoco.MjData(model)
        self.initial = np.empty(nstate)
        mujoco.mj_getState(model, data, self.initial, STATE_SPEC)
        self.state = np.tile(self.initial, (num_envs, 1))
        self._out_state = np.empty((num_envs, substeps, nstate))

    def step(self, ctrl: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        """Advance env ``rows`` (default all) by one control step holding ``ctrl`` (k, nu) constant.

        Returns the substep states ``(k, substeps, nstate)``; the last one becomes the new state.
        The returned array is a buffer reused by the next call: copy it to keep it.
        """
        state = self.state if rows is None else self.state[rows]
        k = state.shape[0]
        ctrl = np.repeat(np.asarray(ctrl, dtype=np.float64).reshape(k, 1, self.model.nu), self.substeps, axis=1)
        out_s = self._out_state[:k]
        self._pool.rollout(
            self._models[:k],
            self._datas,
            np.ascontiguousarray(state),
            ctrl,
            nstep=self.substeps,
            state=out_s,
            skip_checks=True,
        )
        if rows is None:
            self.state[:] = out_s[:, -1]
        else:
            self.state[rows] = out_s[:, -1]
        return out_s

    def curriculum_state(self, state: np.ndarray | None = None) -> np.ndarray:
        """Curriculum states ``(N, n)`` of full physics states (default: :attr:`state`): each task kind's
        physics defines its layout (``kinds/<kind>/layout.py``)."""
        raise NotImplementedError(f"{type(self).__name__} does not map physics states to curriculum states")

    def set_curriculum_state(self, rows: np.ndarray, cs: np.ndarray) -> None:
        """Place env ``rows`` exactly at curriculum states ``cs`` ``(k, n)`` (each task kind's physics)."""
        raise NotImplementedError(f"{type(self).__name__} does not place curriculum states")

    def close(self) -> None:
        if self._pool is not None:
            self._pool.close()
            self._pool = None

    def __del__(self) -> None:  # the pool's threads must not outlive the object
        try:
            self.close()
        except Exception:
            pass
