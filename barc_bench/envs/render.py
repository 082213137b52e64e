"""Offscreen rendering of one environment's state (EGL when headless; shadows off for speed)."""

from __future__ import annotations

import mujoco
import numpy as np

from barc_bench.sim.core import STATE_SPEC


class StateRenderer:
    """Renders full physics states of a model from a named camera into RGB arrays (H, W, 3) uint8."""

    def __init__(self, model: mujoco.MjModel, width: int = 480, height: int = 480, camera: str | None = None):
        self.model = model
        self.data = mujoco.MjData(model)
        self.width, self.height = width, height
        self.camera = camera if camera is not None else mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, 0)
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, self.camera) < 0:
            cams = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(model.ncam)]
            raise ValueError(f"unknown camera {self.camera!r}; this model has {cams}")
        self.option = mujoco.MjvOption()
        self._renderer: mujoco.Renderer | None = None

    def render(self, state: np.ndarray, mocap_pos=None, mocap_quat=None) -> np.ndarray:
        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.model, self.height, self.width)
        mujoco.mj_setState(self.model, self.data, np.asarray(state, dtype=np.float64), STATE_SPEC)
        if mocap_pos is not None:
            self.data.mocap_pos[:] = mocap_pos
        if mocap_quat is not None:
            self.data.mocap_quat[:] = mocap_quat
        mujoco.mj_forward(self.model, self.data)
        self._renderer.update_scene(self.data, camera=self.camera, scene_option=self.option)
        return self._renderer.render().copy()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
