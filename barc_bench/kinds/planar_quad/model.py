"""6-D planar quadrotor curriculum model (paper appendix eq. quad6D, with the env's drag signs).

State ``(x, vx, y, vy, phi, omega)`` in m, m/s, m, m/s, rad, rad/s; controls: rotor thrusts ``(T1, T2)`` in N,
each in ``[0, thrust_to_weight * m g / 2]`` (the env's action ``a_i`` in [-1, 1] maps to ``(1 + a_i) m g / 2``):

    vxdot = -(Cd_v vx + (T1 + T2) sin phi) / m,   vydot = -g - Cd_v vy / m + (T1 + T2) cos phi / m,
    phidot = omega,   omegadot = (-Cd_phi omega + l (T2 - T1)) / Iyy.

Decomposition omega, (vx, phi), (vy, phi), x, y, solved in that order: the thrust sum and difference are
real (independent) controls of each subsystem; omega bounds phidot in (vx, phi) and (vy, phi); the vx and
vy ranges of those tubes bound xdot and ydot. phi is periodic with period 2 pi.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from barc_bench.kinds.planar_quad.layout import STATE
from barc_bench.models.base import CurriculumModel, curriculum_settings, need, state_range, subsystem_grid
from barc_bench.reach.dynamics import ControlAffine
from barc_bench.reach.grid import Grid
from barc_bench.reach.system import Ranges, Subsystem
from barc_bench.spec import TaskSpec
from barc_bench.specbase import SpecError

X, VX, Y, VY, PHI, OMEGA = (STATE.index(n) for n in ("x", "vx", "y", "vy", "phi", "omega"))


@dataclass(frozen=True)
class _Quad:
    """The quad's physics numbers, and its dynamics and BRS subsystems' control-affine parts from them."""

    m: float
    inertia: float
    arm: float
    grav: float
    cd_v: float
    cd_phi: float
    t_max: float  # the largest thrust of one rotor

    def f(self, s: np.ndarray, a: np.ndarray) -> np.ndarray:
        m, grav, cd_v = self.m, self.grav, self.cd_v
        thrust = a[:, 0] + a[:, 1]
        vx_dot = -(cd_v * s[:, VX] + thrust * np.sin(s[:, PHI])) / m
        vy_dot = -grav - cd_v * s[:, VY] / m + thrust * np.cos(s[:, PHI]) / m
        w_dot = (-self.cd_phi * s[:, OMEGA] + self.arm * (a[:, 1] - a[:, 0])) / self.inertia
        return np.stack([s[:, VX], vx_dot, s[:, VY], vy_dot, s[:, OMEGA], w_dot], axis=1)

    def omega(self, ranges: Ranges) -> ControlAffine:
        # u = T2 - T1 in [-t_max, t_max]
        cd_phi, inertia, arm = self.cd_phi, self.inertia, self.arm
        return ControlAffine(
            f=lambda x: [-cd_phi / inertia * x[0]],
            g=lambda x: [[arm / inertia]],
            u_lo=[-self.t_max],
            u_hi=[self.t_max],
        )

    def vx_phi(self, ranges: Ranges) -> ControlAffine:
        # u = (T1 + T2, omega)
        m, cd_v = self.m, self.cd_v
        return ControlAffine(
            f=lambda x: [-cd_v / m * x[0], 0.0],
            g=lambda x: [[-np.sin(x[1]) / m, 0.0], [0.0, 1.0]],
            u_lo=[0.0, ranges[OMEGA][0]],
            u_hi=[2 * self.t_max, ranges[OMEGA][1]],
        )

    def vy_phi(self, ranges: Ranges) -> ControlAffine:
        m, cd_v, grav = self.m, self.cd_v, self.grav
        return ControlAffine(
            f=lambda x: [-grav - cd_v / m * x[0], 0.0],
            g=lambda x: [[np.cos(x[1]) / m, 0.0], [0.0, 1.0]],
            u_lo=[0.0, ranges[OMEGA][0]],
            u_hi=[2 * self.t_max, ranges[OMEGA][1]],
        )


def _position(speed: int) -> Callable[[Ranges], ControlAffine]:
    def build(ranges: Ranges) -> ControlAffine:
        lo, hi = ranges[speed]
        return ControlAffine(f=lambda x: [0.0], g=lambda x: [[1.0]], u_lo=[lo], u_hi=[hi])

    return build


def build_quad6d(spec: TaskSpec) -> CurriculumModel:
    """The quad model from ``spec``: ``[dynamics]`` physics, ``[arena]`` walls and ``[curriculum]`` numbers."""
    m, inertia = float(need(spec, "dynamics.mass")), float(need(spec, "dynamics.inertia"))
    arm, grav = float(need(spec, "dynamics.arm")), float(need(spec, "dynamics.gravity"))
    cd_v, cd_phi = float(need(spec, "dynamics.drag_v")), float(need(spec, "dynamics.drag_phi"))
    t_max = float(need(spec, "dynamics.thrust_to_weight")) * m * grav / 2
    quad = _Quad(m, inertia, arm, grav, cd_v, cd_phi, t_max)
    walls = need(spec, "arena.walls")
    if not (isinstance(walls, list) and len(walls) == 4):
        raise SpecError(f"{spec.path.name}: key 'arena.walls' must be [x_min, x_max, y_min, y_max]")
    names = STATE
    settings = curriculum_settings(spec, names)
    (vx_lo, vx_hi), (vy_lo, vy_hi) = state_range(spec, "vx"), state_range(spec, "vy")
    w_lo, w_hi = state_range(spec, "omega")
    lo = np.array([walls[0], vx_lo, walls[2], vy_lo, -np.pi, w_lo], dtype=float)
    hi = np.array([walls[1], vx_hi, walls[3], vy_hi, np.pi, w_hi], dtype=float)
    periodic = (False, False, False, False, True, False)

    def grid(name: str, dims: tuple[int, ...]) -> Grid:
        return subsystem_grid(spec, name, dims, lo, hi, periodic)

    subsystems = (
        Subsystem("omega", (OMEGA,), grid("omega", (OMEGA,)), (), quad.omega),
        Subsystem("vx_phi", (VX, PHI), grid("vx_phi", (VX, PHI)), (OMEGA,), quad.vx_phi),
        Subsystem("vy_phi", (VY, PHI), grid("vy_phi", (VY, PHI)), (OMEGA,), quad.vy_phi),
        Subsystem("x", (X,), grid("x", (X,)), (VX,), _position(VX)),
        Subsystem("y", (Y,), grid("y", (Y,)), (VY,), _position(VY)),
    )
    return CurriculumModel(
        name="quad6d",
        spec=spec,
        state_names=names,
        control_names=("T1", "T2"),
        state_lo=lo,
        state_hi=hi,
        periodic=periodic,
        control_lo=np.zeros(2),
        control_hi=np.full(2, t_max),
        f=quad.f,
        subsystems=subsystems,
        **settings,
    )
