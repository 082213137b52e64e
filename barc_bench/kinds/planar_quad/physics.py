"""MuJoCo realization of the planar quadrotor and its map to curriculum coordinates (x, vx, y, vy, phi, omega).

Conventions: the paper's plane (x, y) is MuJoCo's (x, z), gravity along -z. x, y in m (the body centre),
vx, vy in m/s; phi in rad, wrapped to [-pi, pi), positive turns the body x axis towards +y (the hinge axis is
MuJoCo -y), so thrust tilts towards -x; omega = dphi/dt in rad/s. Controls a in [-1, 1]^2 give rotor thrusts
T_i = (1 + a_i) m g / 2 (N); rotor 1 at body x = -l, rotor 2 at +l. Rangefinder k points along body angle
2 pi k / count; a reading is the distance (m) to the nearest wall or obstacle, ``max_range`` on a miss.
Joints, actuators and sensors are looked up by their names (``planar_quad.xml`` and the elements
:func:`build_quad_model` adds); the curriculum state's layout is
:data:`barc_bench.kinds.planar_quad.layout.STATE`.
"""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
from mujoco import batch

from barc_bench.kinds.planar_quad.layout import STATE
from barc_bench.numerics import wrap_angle
from barc_bench.sim.core import STATE_SPEC, BatchedPhysics, asset_file
from barc_bench.spec import TaskSpec

STATE_NAMES = STATE  # alias of the layout (imported by other modules)
_WALL_THICKNESS = 0.1  # m, walls are boxes just outside the arena: their inner faces are the walls
# m, half-extent along MuJoCo y of walls and obstacles (visual only; rays stay at y = 0). The goal region is
# drawn at y = +ARENA_HALF_DEPTH (behind the arena), trajectory traces at y = -ARENA_HALF_DEPTH (in front).
ARENA_HALF_DEPTH = 0.3
# Drawing only: the goal region's colour and half-thickness along y (m); the side camera's vertical field of
# view (deg) and its margin (m) beyond the walls; the rangefinder sites' size (m) and colour.
_GOAL_RGBA, _GOAL_HALF_THICKNESS = [0.1, 0.75, 0.2, 0.35], 0.01
_CAMERA_FOVY, _CAMERA_MARGIN = 45.0, 0.2
_RAY_SITE_SIZE, _RAY_RGBA = 0.01, [1, 0.85, 0, 1]


def hover_thrust(spec: TaskSpec) -> float:
    """Per-rotor thrust (N) at a = 0: half the weight."""
    dyn = spec["dynamics"]
    return float(dyn["mass"] * dyn["gravity"] / 2)


def max_thrust(spec: TaskSpec) -> float:
    """Per-rotor thrust limit (N): thrust_to_weight m g / 2 (= m g, reached at a = 1, for the spec's 2)."""
    dyn = spec["dynamics"]
    return float(dyn["thrust_to_weight"] * dyn["mass"] * dyn["gravity"] / 2)


def action_limit(spec: TaskSpec) -> float:
    """The rotor command bound L (``dynamics.action_limit``): a_i in [-L, L] maps to T_i = (1 + a_i / L) m g / 2,
    so -L is no thrust, 0 hover and +L twice hover (the force limit when thrust_to_weight is 2). L = 1 is the
    suite's scale; the released code's is 3 (T = (0.5 + a / 6) T_max), where PPO's unit std explores a third
    of the thrust. The actuators' ctrlrange, :func:`thrusts` and the task's action space use it."""
    return float(spec["dynamics"]["action_limit"])


def thrusts(spec: TaskSpec, u: np.ndarray) -> np.ndarray:
    """Rotor thrusts (N) the actuators apply for controls ``u`` (..., 2): ctrl- and force-range clipped."""
    limit = action_limit(spec)
    t = (1.0 + np.clip(u, -limit, limit) / limit) * hover_thrust(spec)
    out: np.ndarray = np.clip(t, 0.0, max_thrust(spec))
    return out


def _add_arena(s: mujoco.MjSpec, spec: TaskSpec) -> None:
    """Walls, cylinder obstacles and the goal region (a site: drawn, never hit by rays) from the spec."""
    x0, x1, y0, y1 = spec["arena"]["walls"]
    w = _WALL_THICKNESS
    cx, cy, hx, hy = (x0 + x1) / 2, (y0 + y1) / 2, (x1 - x0) / 2, (y1 - y0) / 2
    walls = {
        "wall_left": ([x0 - w / 2, 0, cy], [w / 2, ARENA_HALF_DEPTH, hy + w]),
        "wall_right": ([x1 + w / 2, 0, cy], [w / 2, ARENA_HALF_DEPTH, hy + w]),
        "wall_bottom": ([cx, 0, y0 - w / 2], [hx + w, ARENA_HALF_DEPTH, w / 2]),
        "wall_top": ([cx, 0, y1 + w / 2], [hx + w, ARENA_HALF_DEPTH, w / 2]),
    }
    world = s.worldbody
    for name, (pos, size) in walls.items():
        world.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, pos=pos, size=size, material="wall")
    axis_y = [math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0, 0.0]  # cylinder axis z -> -y
    for i, (ox, oy, r) in enumerate(spec["arena"]["obstacles"]):
        world.add_geom(
            name=f"obstacle_{i}",
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            pos=[ox, 0, oy],
            quat=axis_y,
            size=[r, ARENA_HALF_DEPTH, 0],
            material="obstacle",
        )
    gx0, gx1, gy0, gy1 = spec["goal"]["region"]
    world.add_site(
        name="goal_region",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        pos=[(gx0 + gx1) / 2, ARENA_HALF_DEPTH, (gy0 + gy1) / 2],
        size=[(gx1 - gx0) / 2, _GOAL_HALF_THICKNESS, (gy1 - gy0) / 2],
        rgba=_GOAL_RGBA,
    )
    # Side view of the whole arena: looks along +y, image x = world x, image up = world z.
    fovy = _CAMERA_FOVY
    dist = (max(hx, hy) + 2 * w + _CAMERA_MARGIN) / math.tan(math.radians(fovy / 2))
    world.add_camera(name="side", pos=[cx, -dist, cy], xyaxes=[1, 0, 0, 0, 0, 1], fovy=fovy)


def _add_rangefinders(s: mujoco.MjSpec, spec: TaskSpec) -> None:
    """One site per ray in the quad body, its z axis (the ray) at body angle 2 pi k / count in the plane."""
    quad = s.body("quad")
    count = spec["sensors"]["count"]
    for k in range(count):
        a = 2 * math.pi * k / count
        site = quad.add_site(name=f"ray_{k}", size=[_RAY_SITE_SIZE, 0, 0], rgba=_RAY_RGBA)
        site.alt.type = mujoco.mjtOrientation.mjORIENTATION_ZAXIS
        site.alt.zaxis = [math.cos(a), 0.0, math.sin(a)]
        s.add_sensor(
            name=f"range_{k}",
            type=mujoco.mjtSensor.mjSENS_RANGEFINDER,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            objname=f"ray_{k}",
            cutoff=spec["sensors"]["max_range"],
            intprm=[1 << int(mujoco.mjtRayDataField.mjRAYDATA_DIST), 0, 0],
        )


def build_quad_model(spec: TaskSpec) -> mujoco.MjModel:
    """Compile the kind's ``planar_quad.xml`` with every number and the arena taken from the task spec."""
    dyn = spec["dynamics"]
    s = mujoco.MjSpec.from_file(str(asset_file(Path(__file__).parent, spec)))
    s.option.timestep = spec["time"]["physics_dt"]
    s.option.gravity = [0.0, 0.0, -dyn["gravity"]]
    quad = s.body("quad")
    quad.mass = dyn["mass"]
    quad.inertia = [dyn["inertia"]] * 3  # only the hinge axis (y) matters; equal values keep it valid
    # Linear viscous drag = joint damping (the first of MuJoCo's damping coefficients; the others stay 0).
    for joint, drag in (("x", dyn["drag_v"]), ("y", dyn["drag_v"]), ("phi", dyn["drag_phi"])):
        s.joint(joint).damping = [drag, 0.0, 0.0]
    arm = dyn["arm"]
    s.geom("hull").size[0] = spec["arena"]["body_radius"]  # radius; the half-thickness is the XML's
    s.geom("arm").size[0] = arm  # half-length; the cross-section is the XML's
    for i, sign in ((1, -1.0), (2, 1.0)):
        s.site(f"rotor_{i}").pos[0] = sign * arm
        s.geom(f"rotor_{i}").pos[0] = sign * arm  # the rotor's height above the arm is the XML's
        act = s.actuator(f"thrust_{i}")
        act.ctrlrange = [-action_limit(spec), action_limit(spec)]
        act.gainprm[0] = hover_thrust(spec) / action_limit(spec)
        act.biasprm[:3] = [hover_thrust(spec), 0.0, 0.0]
        act.forcerange = [0.0, max_thrust(spec)]
    _add_arena(s, spec)
    _add_rangefinders(s, spec)
    return s.compile()


class QuadPhysics(BatchedPhysics):
    """N planar quadrotors; reads and writes curriculum states, maps actions to thrust controls.

    ``mujoco.rollout`` reports sensors at each substep's pre-step state (and :meth:`step` skips them), so
    :meth:`ranges` evaluates the rangefinders itself at the states asked for: the position stage and its
    sensors of all of them in one ``mujoco.batch`` call, on the physics' threads.
    """

    state_names = STATE  # curriculum state layout, (x, vx, y, vy, phi, omega)

    def __init__(self, spec: TaskSpec, num_envs: int, nthread: int | None = None):
        super().__init__(build_quad_model(spec), num_envs, spec.substeps, nthread)
        self.max_range = float(spec["sensors"]["max_range"])
        m = self.model
        # Columns of the full physics state [time, qpos, qvel, act] (BatchedPhysics.state), by joint name.
        qpos = {j: self.qpos.start + int(m.joint(j).qposadr[0]) for j in ("x", "y", "phi")}
        qvel = {j: self.qvel.start + int(m.joint(j).dofadr[0]) for j in ("x", "y", "phi")}
        self.i_x, self.i_y, self.i_phi = qpos["x"], qpos["y"], qpos["phi"]
        self.i_vx, self.i_vy, self.i_w = qvel["x"], qvel["y"], qvel["phi"]
        # The physics column of each curriculum component (phi is wrapped on reading).
        column = {"x": self.i_x, "vx": self.i_vx, "y": self.i_y, "vy": self.i_vy, "phi": self.i_phi, "omega": self.i_w}
        self._columns = [(n, column[n]) for n in self.state_names]
        # sensordata entries of rangefinders range_0 .. range_{count-1}, in ray order.
        self._range_adr = np.array([int(m.sensor(f"range_{k}").adr[0]) for k in range(spec["sensors"]["count"])])
        self._thrust_ids = [m.actuator(f"thrust_{i}").id for i in (1, 2)]  # actuators of actions 0, 1
        # Sensing batch: mjb_forward to mjSTAGE_POS runs mj_fwdPosition + mj_sensorPos per simulation, the same
        # bits as one MjData at any thread count. Its threads include the caller's (1: the caller alone).
        self._sense = batch.Batch(m, num_envs, nthread=max(1, self.nthread))
        columns: dict[str, int | slice] = {"time": 0, "qpos": self.qpos, "qvel": self.qvel, "act": self.act}
        self._sense_in = [(self._sense.bind(field), cols) for field, cols in columns.items()]
        self._sensordata = self._sense.bind("sensordata")
        self._all_ids = np.arange(num_envs, dtype=np.int32)

    def curriculum_state(self, state: np.ndarray | None = None) -> np.ndarray:
        """(..., 6) float64 curriculum states (x, vx, y, vy, phi, omega) of full physics states."""
        s = self.state if state is None else state
        return np.stack([wrap_angle(s[..., i]) if n == "phi" else s[..., i] for n, i in self._columns], axis=-1)

    def set_curriculum_state(self, rows: np.ndarray, cs: np.ndarray) -> None:
        """Place env ``rows`` exactly at curriculum states ``cs`` (k, 6), time 0."""
        cs = np.asarray(cs, dtype=np.float64)
        full = np.tile(self.initial, (cs.shape[0], 1))
        for j, (_, i) in enumerate(self._columns):
            full[:, i] = cs[:, j]
        self.state[rows] = full

    def controls(self, u: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        """Actuator controls (k, nu): action i drives actuator ``thrust_{i+1}`` as it is (gain and bias make
        T_i = (1 + a_i / L) m g / 2, L = :func:`action_limit`)."""
        u = np.asarray(u, dtype=np.float64).reshape(-1, len(self._thrust_ids))
        ctrl = np.zeros((u.shape[0], self.model.nu))
        ctrl[:, self._thrust_ids] = u
        return ctrl

    def ranges(self, state: np.ndarray | None = None) -> np.ndarray:
        """Rangefinder readings (k, count) in m at full physics states (k, nstate); a miss reads max_range.

        Bit for bit :func:`ranges_per_env`, except that a state with a NaN or a coordinate beyond mjMAXVAL
        (1e10) reads at the model's reset pose, as mj_step's checks treat it; the quad's states stay far inside.
        """
        s = self.state if state is None else state
        n, out = self.num_envs, np.empty((s.shape[0], len(self._range_adr)))
        for lo in range(0, s.shape[0], n):  # one batch call per num_envs states
            part = s[lo : lo + n]
            k = part.shape[0]
            for field, cols in self._sense_in:
                field[:k] = part[:, cols]
            self._sense.forward(None if k == n else self._all_ids[:k], stage=mujoco.mjtStage.mjSTAGE_POS)
            out[lo : lo + k] = self._sensordata[:k, self._range_adr]
        return _clip_ranges(out, self.max_range)

    def close(self) -> None:
        super().close()
        self._sense = None  # joins the sensing batch's threads


def _clip_ranges(raw: np.ndarray, max_range: float) -> np.ndarray:
    """Raw rangefinder values (MuJoCo's -1 on a miss) as readings in [0, max_range]."""
    return np.where(raw < 0, max_range, np.minimum(raw, max_range))


def ranges_per_env(physics: QuadPhysics, state: np.ndarray, data: mujoco.MjData | None = None) -> np.ndarray:
    """The reference read of :meth:`QuadPhysics.ranges`, one state at a time on one MjData (``data``, or a new
    one): mj_setState, mj_kinematics, mj_sensorPos. The batched read equals it bit for bit
    (``tests/test_quad.py``); ``bench/quad_sensors.py`` times the two side by side."""
    m, adr = physics.model, physics._range_adr
    d = mujoco.MjData(m) if data is None else data
    out = np.empty((state.shape[0], len(adr)))
    for i in range(state.shape[0]):
        mujoco.mj_setState(m, d, state[i], STATE_SPEC)
        mujoco.mj_kinematics(m, d)
        mujoco.mj_sensorPos(m, d)
        out[i] = d.sensordata[adr]
    return _clip_ranges(out, physics.max_range)
