"""MuJoCo realization of the 5D car and its map to curriculum coordinates (x, y, theta, v, kappa).

Conventions: x, y in m (rear-axle position, the chassis origin); theta in rad, wrapped to [-pi, pi);
v in m/s, the rear axle's forward speed (physical, from qvel); kappa in 1/m, tan(delta) / wheelbase with
delta the front steering-joint angle (physical). Controls (a_v, a_kappa) drive integrator activations:
``act_drive`` is the speed set-point, ``act_steer`` the steering-angle set-point.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from barc_bench.sim.core import BatchedPhysics
from barc_bench.spec import TaskSpec, data_dir

STATE_NAMES = ("x", "y", "theta", "v", "kappa")


def build_car_model(spec: TaskSpec) -> mujoco.MjModel:
    """Compile ``assets/car.xml`` with every number taken from the task spec."""
    dyn = spec["dynamics"]
    s = mujoco.MjSpec.from_file(str(data_dir("assets") / spec["task"]["asset"]))
    s.option.timestep = spec["time"]["physics_dt"]
    wheelbase = dyn["wheelbase"]
    s.body("front_axle").pos = [wheelbase, 0.0, 0.0]
    chassis = s.body("chassis")
    chassis.mass = dyn["chassis_mass"]
    chassis.inertia = [dyn["chassis_yaw_inertia"]] * 3
    s.joint("steer").armature = dyn["steer_inertia"]
    drive = s.actuator("drive")
    drive.gainprm[0] = dyn["drive_gain"]
    drive.biasprm[:3] = [0.0, 0.0, -dyn["drive_gain"]]
    # The set-point limit |v| <= v_limit is met exactly by CarPhysics.controls; the activation range is a
    # hard bound above it, widened where velocity noise shifts the set-point during a step.
    margin = 10.0 * spec["disturbance"]["std"] if spec["disturbance"]["kind"] == "velocity_noise" else 0.0
    drive.actrange = [-dyn["v_limit"] - margin, dyn["v_limit"] + margin]
    steer = s.actuator("steer")
    steer.gainprm[0] = dyn["steer_kp"]
    steer.biasprm[:3] = [0.0, -dyn["steer_kp"], 0.0]
    # Feed-forward: the servos see the commanded acceleration / steering rate, so ramps track without lag.
    s.actuator("drive_ff").gainprm[0] = dyn["chassis_mass"] + s.body("front_axle").mass
    steer_ff = s.actuator("steer_ff")
    steer_ff.gainprm[0] = dyn["steer_kv"]
    steer_ff.biasprm[:3] = [0.0, 0.0, -dyn["steer_kv"]]
    delta_max = math.atan(wheelbase * dyn["kappa_limit"])
    steer.actrange = [-delta_max, delta_max]
    for name in ("rear_no_slip", "front_no_slip"):
        s.actuator(name).biasprm[:3] = [0.0, 0.0, -dyn["lateral_gain"]]
    return s.compile()


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Wrap angles (rad) to [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


class CarPhysics(BatchedPhysics):
    """N cars; reads and writes curriculum states, maps (a_v, a_kappa) to actuator controls."""

    def __init__(self, spec: TaskSpec, num_envs: int, nthread: int | None = None):
        super().__init__(build_car_model(spec), num_envs, spec.substeps, nthread)
        dyn = spec["dynamics"]
        self.wheelbase = dyn["wheelbase"]
        self.kappa_limit = dyn["kappa_limit"]
        self.v_limit = dyn["v_limit"]
        self.control_dt = spec["time"]["control_dt"]
        q, v, a = self.qpos.start, self.qvel.start, self.act.start
        self.i_x, self.i_y, self.i_th, self.i_delta = q, q + 1, q + 2, q + 3
        self.i_vx, self.i_vy, self.i_w, self.i_ddelta = v, v + 1, v + 2, v + 3
        self.i_drive, self.i_steer = a, a + 1

    def curriculum_state(self, state: np.ndarray | None = None) -> np.ndarray:
        """(N, 5) float64 curriculum states (x, y, theta, v, kappa) of full physics states."""
        s = self.state if state is None else state
        th = s[..., self.i_th]
        v = s[..., self.i_vx] * np.cos(th) + s[..., self.i_vy] * np.sin(th)
        kappa = np.tan(s[..., self.i_delta]) / self.wheelbase
        return np.stack([s[..., self.i_x], s[..., self.i_y], wrap_angle(th), v, kappa], axis=-1)

    def set_curriculum_state(self, rows: np.ndarray, cs: np.ndarray) -> None:
        """Place env ``rows`` exactly at curriculum states ``cs`` (k, 5): rolling without slip, servos
        at their set-points (speed v, steering angle atan(wheelbase kappa)), time 0."""
        x, y, th, v, kappa = np.asarray(cs, dtype=np.float64).T
        delta = np.arctan(self.wheelbase * kappa)
        full = np.tile(self.initial, (len(x), 1))
        full[:, self.i_x], full[:, self.i_y], full[:, self.i_th], full[:, self.i_delta] = x, y, th, delta
        full[:, self.i_vx], full[:, self.i_vy] = v * np.cos(th), v * np.sin(th)
        full[:, self.i_w], full[:, self.i_ddelta] = v * kappa, 0.0
        full[:, self.i_drive], full[:, self.i_steer] = v, delta
        self.state[rows] = full

    def controls(self, u: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        """Actuator controls (k, nu) for u = (a_v, a_kappa) (k, 2): set-points follow vdot = a_v,
        kappadot = a_kappa, with both set-points held inside their limits.

        The speed integrator's rate is cut where it would cross +-v_limit within the step. The steering
        integrator runs in angle space (delta = atan(wheelbase kappa)); its constant rate over the step is
        chosen so the set-point's kappa lands exactly on clip(kappa + a_kappa dt) at the step end.
        """
        s = self.state if rows is None else self.state[rows]
        a_kappa = u[:, 1]
        v_cmd = s[:, self.i_drive]
        a_v = (np.clip(v_cmd + u[:, 0] * self.control_dt, -self.v_limit, self.v_limit) - v_cmd) / self.control_dt
        kappa_cmd = np.tan(s[:, self.i_steer]) / self.wheelbase
        kappa_next = np.clip(kappa_cmd + a_kappa * self.control_dt, -self.kappa_limit, self.kappa_limit)
        steer_rate = (np.arctan(self.wheelbase * kappa_next) - s[:, self.i_steer]) / self.control_dt
        ctrl = np.zeros((s.shape[0], self.model.nu))
        ctrl[:, 0], ctrl[:, 1], ctrl[:, 4], ctrl[:, 5] = a_v, steer_rate, a_v, steer_rate
        return ctrl

    def shift_speed(self, rows: np.ndarray | None, dv: np.ndarray) -> None:
        """Add dv (m/s) to the speed of env ``rows``: velocity along the heading and the drive set-point."""
        idx = slice(None) if rows is None else rows
        th = self.state[idx, self.i_th]
        self.state[idx, self.i_vx] += dv * np.cos(th)
        self.state[idx, self.i_vy] += dv * np.sin(th)
        self.state[idx, self.i_drive] += dv
