"""Level-set solver against problems with known backward reachable sets."""

import numpy as np
import pytest

from barc_bench.reach import ControlAffine, Grid, solve


def integrator(d_half: float = 0.0, mode: str = "reach") -> ControlAffine:
    """xdot = u (+ d), |u| <= 1, |d| <= d_half."""
    extra = {"d_lo": [-d_half], "d_hi": [d_half], "g_d": lambda x: [[1.0]]} if d_half else {}
    return ControlAffine(f=lambda x: [0.0], g=lambda x: [[1.0]], u_lo=[-1.0], u_hi=[1.0], mode=mode, **extra)


def zero_crossings(grid: Grid, values: np.ndarray) -> np.ndarray:
    """Linearly interpolated zero crossings of a 1-D value function."""
    (x,) = grid.coords
    i = np.flatnonzero(np.sign(values[:-1]) != np.sign(values[1:]))
    return x[i] - values[i] * (x[i + 1] - x[i]) / (values[i + 1] - values[i])


def integrator_error(n: int, scheme: str, horizon: float = 1.0) -> float:
    grid = Grid([-2.0], [2.0], [n])
    values = solve(grid, integrator(), np.abs(grid.coords[0]) - 0.1, [horizon], scheme=scheme)[-1]
    crossings = zero_crossings(grid, values)
    assert len(crossings) == 2
    return float(np.max(np.abs(np.abs(crossings) - (0.1 + horizon))))


def test_grid_nodes_and_periodic_spacing():
    g = Grid([0.0, -np.pi], [1.0, np.pi], [11, 8], [False, True])
    assert g.coords[0][0] == 0.0 and g.coords[0][-1] == 1.0
    assert np.isclose(g.coords[1][-1], np.pi - 2 * np.pi / 8)  # n nodes on [lo, hi)
    assert g.states().shape == (11, 8, 2)


def test_interpolation_affine_exact_periodic_wrap_and_outside():
    g = Grid([0.0, -np.pi], [1.0, np.pi], [11, 16], [False, True])
    x, th = g.axes()
    values = 2 * x + 0 * th - 1
    pts = np.array([[0.33, 0.1], [0.77, -3.0], [0.5, 0.1 + 2 * np.pi]])
    assert np.allclose(g.interpolate(values, pts), 2 * pts[:, 0] - 1)
    periodic = np.cos(th) + 0 * x
    a = g.interpolate(periodic, np.array([[0.5, 1.0], [0.5, 1.0 + 4 * np.pi], [0.5, 1.0 - 2 * np.pi]]))
    assert np.allclose(a, a[0]) and abs(a[0] - np.cos(1.0)) < 0.02
    # across the seam between the last node (pi - dtheta) and pi == -pi
    seam = g.interpolate(periodic, np.array([[0.5, np.pi - 1e-3]]))
    assert abs(seam[0] + 1) < 0.02
    assert np.isinf(g.interpolate(values, np.array([[1.01, 0.0], [-0.01, 0.0]]))).all()
    assert np.isfinite(g.interpolate(values, np.array([[1.0, 0.0], [0.0, 0.0]]))).all()


def test_integrator_boundary_exact():
    assert integrator_error(201, "weno5") <= 1e-3


@pytest.mark.parametrize("scheme", ["first", "eno2", "weno5"])
def test_integrator_converges(scheme):
    errors = [integrator_error(n, scheme) for n in (51, 101, 201)]
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 0.01


def test_disturbance_and_avoid_modes():
    grid = Grid([-1.0], [1.0], [201])
    target = np.abs(grid.coords[0]) - 0.1
    disturbed = solve(grid, integrator(d_half=0.5), target, [0.5])[-1]
    assert np.allclose(np.abs(zero_crossings(grid, disturbed)), 0.1 + 0.5 * 0.5, atol=2e-3)
    avoid = solve(grid, integrator(mode="avoid"), target, [0.05])[-1]
    assert np.allclose(np.abs(zero_crossings(grid, avoid)), 0.05, atol=2e-3)


def test_horizons_land_exactly_and_tube_only_grows():
    grid = Grid([-2.0], [2.0], [201])
    target = np.abs(grid.coords[0]) - 0.1
    values = solve(grid, integrator(), target, [0.25, 0.5, 1.0])
    assert values.shape == (4, 201) and np.array_equal(values[0], target)
    for k, horizon in enumerate([0.25, 0.5, 1.0], start=1):
        assert np.allclose(np.abs(zero_crossings(grid, values[k])), 0.1 + horizon, atol=1e-3)
    # xdot = 1 (no choice): the set translates; the tube is the swept interval
    drift = ControlAffine(f=lambda x: [1.0], g=lambda x: [[0.0]], u_lo=[0.0], u_hi=[0.0])
    s = solve(grid, drift, target, [1.0], mode="set")[-1]
    t = solve(grid, drift, target, [1.0], mode="tube")[-1]
    assert np.allclose(zero_crossings(grid, s), [-1.1, -0.9], atol=1e-2)
    assert np.allclose(zero_crossings(grid, t), [-1.1, 0.1], atol=1e-2)
    assert np.all(np.diff(solve(grid, drift, target, [0.5, 1.0], mode="tube"), axis=0) <= 1e-12)


def double_integrator_exact(grid: Grid, radius: float, horizon: float) -> np.ndarray:
    """Exact BRS of xdot = v, vdot = u, |u| <= 1 for a disc: dist((x + T v, v), R_T) <= r, where R_T is the
    (convex, symmetric) set reachable from the origin, through its support function on 3600 directions."""
    ang = np.linspace(0, 2 * np.pi, 3600, endpoint=False)
    a, b = horizon * np.cos(ang), np.sin(ang)  # n . (int (T - s) u ds, int u ds), s in [0, T]
    # h(n) = max_u int_0^T (a (T - s) / T + b) u ds = T int_0^1 |a t + b| dt
    with np.errstate(divide="ignore", invalid="ignore"):
        h = np.where(np.abs(a) > 1e-12, ((a + b) * np.abs(a + b) - b * np.abs(b)) / (2 * a), np.abs(b))
    h = horizon * h
    s = grid.states().reshape(-1, 2)
    q = np.stack([s[:, 0] + horizon * s[:, 1], s[:, 1]], axis=1)
    dist = np.max(q[:, :1] * np.cos(ang) + q[:, 1:] * np.sin(ang) - h, axis=1)
    return (dist <= radius).reshape(grid.shape)


def jaccard(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sum(a & b) / np.sum(a | b))


def double_integrator_jaccard(n: int, scheme: str) -> float:
    grid = Grid([-2.0, -2.0], [2.0, 2.0], [n, n])
    dyn = ControlAffine(f=lambda x: [x[1], 0.0], g=lambda x: [[0.0], [1.0]], u_lo=[-1.0], u_hi=[1.0])
    s = grid.states()
    values = solve(grid, dyn, np.hypot(s[..., 0], s[..., 1]) - 0.2, [1.0], scheme=scheme)[-1]
    return jaccard(values <= 0, double_integrator_exact(grid, 0.2, 1.0))


def test_double_integrator_matches_exact_brs():
    assert double_integrator_jaccard(101, "weno5") >= 0.97


def test_double_integrator_refinement():
    assert double_integrator_jaccard(41, "eno2") < double_integrator_jaccard(81, "eno2")


def test_periodic_set_wraps_across_pi():
    """thetadot = -1 (x static): the BRS of a disc at theta = pi - 0.3 after T = 0.6 is centred at -pi + 0.3."""
    grid = Grid([-1.0, -np.pi], [1.0, np.pi], [41, 128], [False, True])
    dyn = ControlAffine(f=lambda x: [0.0, -1.0], g=lambda x: [[0.0], [0.0]], u_lo=[0.0], u_hi=[0.0])
    x, th = grid.axes()

    def disc(centre: float) -> np.ndarray:
        dth = np.mod(th - centre + np.pi, 2 * np.pi) - np.pi
        return np.hypot(x, dth) - 0.3

    values = solve(grid, dyn, disc(np.pi - 0.3), [0.6])[-1]
    exact = disc(np.pi + 0.3) <= 0
    assert jaccard(values <= 0, exact) >= 0.9
    probe = grid.interpolate(values, np.array([[0.0, -np.pi + 0.3], [0.0, np.pi - 0.3], [0.0, np.pi]]))
    assert probe[0] < 0 and probe[1] > 0 and probe[2] < 0
