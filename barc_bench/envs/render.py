"""Offscreen rendering of one environment's state (EGL when headless; shadows off for speed)."""

from __future__ import annotations

import os
from collections.abc import Sequence

import mujoco
import numpy as np

from barc_bench.sim.core import STATE_SPEC


class RenderingError(ValueError):
    """Offscreen rendering cannot start in this process (the OpenGL backend ``MUJOCO_GL`` names is missing)."""


def open_renderer(model: mujoco.MjModel, height: int, width: int) -> mujoco.Renderer:
    """A MuJoCo renderer; :class:`RenderingError` in one line when the OpenGL backend cannot start."""
    import warnings

    try:
        with warnings.catch_warnings():  # GLFW warns before it fails: the error below says it in one line
            warnings.simplefilter("ignore")
            return mujoco.Renderer(model, height, width)
    except Exception as exc:  # mujoco.FatalError, PyOpenGL's NullFunctionError, a GLFW error ...
        backend = os.environ.get("MUJOCO_GL", "")
        why = (str(exc).strip().splitlines() or [type(exc).__name__])[-1]
        raise RenderingError(
            f"offscreen rendering cannot start with MUJOCO_GL={backend!r} ({why}); headless machines render with "
            "MUJOCO_GL=egl (Mesa EGL; `make gl` installs it)"
        ) from None


class StateRenderer:
    """Renders full physics states of a model from a named camera into RGB arrays (H, W, 3) uint8, or, with
    :attr:`depth` set, into depth arrays (H, W) float32 of distances from the camera plane (m)."""

    def __init__(self, model: mujoco.MjModel, width: int = 480, height: int = 480, camera: str | None = None):
        self.model = model
        self.data = mujoco.MjData(model)
        self.width, self.height = width, height
        self.camera = camera if camera is not None else mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, 0)
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, self.camera) < 0:
            cams = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(model.ncam)]
            raise ValueError(f"unknown camera {self.camera!r}; this model has {cams}")
        self.option = mujoco.MjvOption()
        self.free_camera: mujoco.MjvCamera | None = None  # set by frame(): replaces the named camera
        self.extra: list[tuple] = []  # decorations drawn into every frame: ("arrow"|"sphere", ...)
        self._renderer: mujoco.Renderer | None = None
        self.depth = False

    def frame(
        self, lookat: Sequence[float], half_extent: float, azimuth: float = 90.0, elevation: float = -90.0
    ) -> None:
        """Use a free camera looking at ``lookat`` (world, m) that fits a square of half-side ``half_extent``
        (in a frame narrower than it is tall, the camera backs off so the square still fits across)."""
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.lookat[:] = lookat
        fovy = np.deg2rad(self.model.vis.global_.fovy)
        cam.distance = half_extent * max(1.0, self.height / self.width) / np.tan(fovy / 2)
        cam.azimuth, cam.elevation = azimuth, elevation
        self.free_camera = cam

    def render(
        self,
        state: np.ndarray,
        mocap_pos: np.ndarray | None = None,
        mocap_quat: np.ndarray | None = None,
        extra: list[tuple] | None = None,
    ) -> np.ndarray:
        """RGB frame of ``state``; ``extra``: per-frame decorations like :attr:`extra` (arrows: ("arrow", from,
        to, width, rgba); spheres: ("sphere", pos, radius, rgba))."""
        if self._renderer is None:
            self._renderer = open_renderer(self.model, self.height, self.width)
        mujoco.mj_setState(self.model, self.data, np.asarray(state, dtype=np.float64), STATE_SPEC)
        if mocap_pos is not None:
            self.data.mocap_pos[:] = mocap_pos
        if mocap_quat is not None:
            self.data.mocap_quat[:] = mocap_quat
        mujoco.mj_forward(self.model, self.data)
        camera = self.free_camera if self.free_camera is not None else self.camera
        self._renderer.update_scene(self.data, camera=camera, scene_option=self.option)
        scene = self._renderer.scene
        for item in [*self.extra, *(extra or [])]:
            if scene.ngeom >= scene.maxgeom:
                break
            geom = scene.geoms[scene.ngeom]
            if item[0] == "arrow":
                _, start, end, width, rgba = item
                mujoco.mjv_initGeom(
                    geom,
                    mujoco.mjtGeom.mjGEOM_ARROW,
                    np.zeros(3),
                    np.zeros(3),
                    np.eye(3).ravel(),
                    np.asarray(rgba, dtype=np.float32),
                )
                mujoco.mjv_connector(
                    geom, mujoco.mjtGeom.mjGEOM_ARROW, width, np.asarray(start, float), np.asarray(end, float)
                )
            else:
                _, pos, radius, rgba = item
                mujoco.mjv_initGeom(
                    geom,
                    mujoco.mjtGeom.mjGEOM_SPHERE,
                    np.full(3, radius),
                    np.asarray(pos, float),
                    np.eye(3).ravel(),
                    np.asarray(rgba, dtype=np.float32),
                )
            scene.ngeom += 1
        if self.depth:
            self._renderer.enable_depth_rendering()
        else:
            self._renderer.disable_depth_rendering()
        return self._renderer.render().copy()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
