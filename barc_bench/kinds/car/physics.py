"""MuJoCo realization of the 5D car and its map to curriculum coordinates (x, y, theta, v, kappa).

Conventions: x, y in m (rear-axle position, the chassis origin); theta in rad, wrapped to [-pi, pi);
v in m/s, the rear axle's forward speed (physical, from qvel); kappa in 1/m, tan(delta) / wheelbase with
delta the front steering-joint angle (physical). Controls (a_v, a_kappa) drive integrator activations:
the activation of actuator ``drive`` is the speed set-point, that of ``steer`` the steering-angle set-point.
Joints, actuators and bodies are looked up by their names in ``car.xml``; the curriculum state's
layout is :data:`barc_bench.kinds.car.layout.STATE`.
"""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np

from barc_bench import numerics
from barc_bench.kinds.car.layout import STATE
from barc_bench.numerics import wrap_angle
from barc_bench.sim.core import BatchedPhysics, asset_file
from barc_bench.spec import TaskSpec

# Drive activation range margin for VelocityNoise, in standard deviations of the noise: the noise shifts the
# speed set-point by d_v ~ N(mean, std) during a step; with the specs' zero mean a 10-std draw never happens
# in practice (probability ~1e-23), so the hard activation bound never cuts a noisy set-point.
VELOCITY_NOISE_ACT_MARGIN_STD = 10.0
# Arena walls (drawn only: leaving |x|, |y| <= arena.half_width is judged by CarTask, contacts are off):
# boxes centred on the arena boundary, this half-thickness (m) and half-height (m), resting on the floor.
WALL_HALF_THICKNESS = 0.02
WALL_HALF_HEIGHT = 0.02


def _add_arena(s: mujoco.MjSpec, spec: TaskSpec) -> None:
    """Floor half-extent, the four arena walls (at |x| or |y| = ``arena.half_width``) and the goal disc's
    radius (``goal.pos_tol``) from the spec."""
    hw = spec["arena"]["half_width"]
    s.geom("floor").size[:2] = [hw, hw]
    t, h = WALL_HALF_THICKNESS, WALL_HALF_HEIGHT
    walls = {
        "wall_e": ([hw, 0, h], [t, hw, h]),
        "wall_w": ([-hw, 0, h], [t, hw, h]),
        "wall_n": ([0, hw, h], [hw, t, h]),
        "wall_s": ([0, -hw, h], [hw, t, h]),
    }
    for name, (pos, size) in walls.items():
        s.worldbody.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, pos=pos, size=size, material="arena")
    s.geom("goal_zone").size[0] = spec["goal"]["pos_tol"]


def build_car_model(spec: TaskSpec) -> mujoco.MjModel:
    """Compile the kind's ``car.xml`` with every number taken from the task spec."""
    dyn = spec["dynamics"]
    s = mujoco.MjSpec.from_file(str(asset_file(Path(__file__).parent, spec)))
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
    dist = spec["disturbance"]
    margin = VELOCITY_NOISE_ACT_MARGIN_STD * dist["std"] if dist["kind"] == "velocity_noise" else 0.0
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
    _add_arena(s, spec)
    return s.compile()


class CarPhysics(BatchedPhysics):
    """N cars; reads and writes curriculum states, maps (a_v, a_kappa) to actuator controls."""

    state_names = STATE  # curriculum state layout, (x, y, theta, v, kappa)

    def __init__(self, spec: TaskSpec, num_envs: int, nthread: int | None = None):
        super().__init__(build_car_model(spec), num_envs, spec.substeps, nthread)
        dyn = spec["dynamics"]
        self.wheelbase = dyn["wheelbase"]
        self.kappa_limit = dyn["kappa_limit"]
        self.v_limit = dyn["v_limit"]
        self.control_dt = spec["time"]["control_dt"]
        m = self.model
        # Columns of the full physics state [time, qpos, qvel, act] (BatchedPhysics.state), by element name.
        qpos = {j: self.qpos.start + int(m.joint(j).qposadr[0]) for j in ("x", "y", "theta", "steer")}
        qvel = {j: self.qvel.start + int(m.joint(j).dofadr[0]) for j in ("x", "y", "theta", "steer")}
        act = {a: self.act.start + int(m.actuator(a).actadr[0]) for a in ("drive", "steer")}
        self.i_x, self.i_y, self.i_th, self.i_delta = qpos["x"], qpos["y"], qpos["theta"], qpos["steer"]
        self.i_vx, self.i_vy, self.i_w, self.i_ddelta = qvel["x"], qvel["y"], qvel["theta"], qvel["steer"]
        self.i_drive, self.i_steer = act["drive"], act["steer"]  # speed and steering-angle set-points
        # Control columns: the servos' integrators and their feed-forward twins get the same rate.
        self.u_drive, self.u_steer = m.actuator("drive").id, m.actuator("steer").id
        self.u_drive_ff, self.u_steer_ff = m.actuator("drive_ff").id, m.actuator("steer_ff").id

    def curriculum_state(self, state: np.ndarray | None = None) -> np.ndarray:
        """(N, 5) float64 curriculum states (x, y, theta, v, kappa) of full physics states."""
        s = self.state if state is None else state
        th = s[..., self.i_th]
        v = s[..., self.i_vx] * numerics.cos(th) + s[..., self.i_vy] * numerics.sin(th)
        kappa = numerics.tan(s[..., self.i_delta]) / self.wheelbase
        cols = {"x": s[..., self.i_x], "y": s[..., self.i_y], "theta": wrap_angle(th), "v": v, "kappa": kappa}
        return np.stack([cols[n] for n in self.state_names], axis=-1)

    def set_curriculum_state(self, rows: np.ndarray, cs: np.ndarray) -> None:
        """Place env ``rows`` exactly at curriculum states ``cs`` (k, 5): rolling without slip, servos
        at their set-points (speed v, steering angle atan(wheelbase kappa)), time 0."""
        c = dict(zip(self.state_names, np.asarray(cs, dtype=np.float64).T, strict=True))
        x, y, th, v, kappa = c["x"], c["y"], c["theta"], c["v"], c["kappa"]
        delta = numerics.arctan(self.wheelbase * kappa)
        full = np.tile(self.initial, (len(x), 1))
        full[:, self.i_x], full[:, self.i_y], full[:, self.i_th], full[:, self.i_delta] = x, y, th, delta
        full[:, self.i_vx], full[:, self.i_vy] = v * numerics.cos(th), v * numerics.sin(th)
        full[:, self.i_w], full[:, self.i_ddelta] = v * kappa, 0.0
        full[:, self.i_drive], full[:, self.i_steer] = v, delta
        self.state[rows] = full

    def controls(self, u: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        """Actuator controls (k, nu) for u = (a_v, a_kappa) (k, 2): set-points follow vdot = a_v,
        kappadot = a_kappa, with both set-points held inside their limits.

        The speed integrator's rate is cut where it would cross +-v_limit within the step. The steering
        integrator runs in angle space (delta = atan(wheelbase kappa)); its constant rate over the step is
        chosen so the set-point's kappa lands exactly on clip(kappa + a_kappa dt) at the step end. The
        no-slip servos' controls stay 0.
        """
        s = self.state if rows is None else self.state[rows]
        a_kappa = u[:, 1]
        v_cmd = s[:, self.i_drive]
        a_v = (np.clip(v_cmd + u[:, 0] * self.control_dt, -self.v_limit, self.v_limit) - v_cmd) / self.control_dt
        kappa_cmd = numerics.tan(s[:, self.i_steer]) / self.wheelbase
        kappa_next = np.clip(kappa_cmd + a_kappa * self.control_dt, -self.kappa_limit, self.kappa_limit)
        steer_rate = (numerics.arctan(self.wheelbase * kappa_next) - s[:, self.i_steer]) / self.control_dt
        ctrl = np.zeros((s.shape[0], self.model.nu))
        ctrl[:, self.u_drive], ctrl[:, self.u_steer] = a_v, steer_rate
        ctrl[:, self.u_drive_ff], ctrl[:, self.u_steer_ff] = a_v, steer_rate
        return ctrl

    def shift_speed(self, rows: np.ndarray | None, dv: np.ndarray) -> None:
        """Add dv (m/s) to the speed of env ``rows``: velocity along the heading and the drive set-point."""
        idx = slice(None) if rows is None else rows
        th = self.state[idx, self.i_th]
        self.state[idx, self.i_vx] += dv * numerics.cos(th)
        self.state[idx, self.i_vy] += dv * numerics.sin(th)
        self.state[idx, self.i_drive] += dv
