"""Curriculum models: numbers from the task specs, dynamics, decompositions."""

import copy
from dataclasses import replace

import numpy as np
import pytest

from barc_bench import models
from barc_bench.kinds.car.model import heading_rate_range
from barc_bench.reach import expand_backwards
from barc_bench.spec import SpecError, load_spec

DEFAULT_SPEC = {"car5d": "Car", "quad6d": "PlanarQuad"}


def test_registry_and_spec_model_names():
    assert models.names() == ["car5d", "quad6d"]
    for name, task in DEFAULT_SPEC.items():
        assert load_spec(task)["curriculum"]["model"] == name
        assert models.from_spec(load_spec(task)).name == name
    with pytest.raises(KeyError):
        models.get("bicycle")


def test_car_numbers_and_dynamics_from_spec():
    spec = load_spec("Car")
    dyn, cur = spec["dynamics"], spec["curriculum"]
    m = models.get("car5d")
    assert np.allclose(m.control_hi, [dyn["accel_limit"], dyn["kappa_rate_limit"]])
    assert np.allclose(m.control_lo, -m.control_hi)
    half = spec["arena"]["half_width"]
    assert np.allclose(m.state_hi[[0, 1, 3, 4]], [half, half, dyn["v_limit"], dyn["kappa_limit"]])
    assert m.periodic == (False, False, True, False, False)
    assert m.horizon == cur["horizon"]
    assert np.allclose(m.radius, [cur["radius"][n] for n in m.state_names])
    rng = np.random.default_rng(0)
    s = rng.uniform(m.state_lo, m.state_hi, size=(7, 5))
    a = rng.uniform(m.control_lo, m.control_hi, size=(7, 2))
    x, y, th, v, k = s.T
    expected = np.stack([v * np.cos(th), v * np.sin(th), v * k, a[:, 0], a[:, 1]], axis=1)
    assert np.allclose(m.dynamics(s, a), expected)
    assert np.array_equal(m.to_model(s), s)


def test_quad_numbers_and_dynamics_from_spec():
    spec = load_spec("PlanarQuad")
    p = spec["dynamics"]
    m = models.get("quad6d")
    t_max = p["thrust_to_weight"] * p["mass"] * p["gravity"] / 2
    assert np.allclose(m.control_hi, [t_max, t_max]) and np.allclose(m.control_lo, 0)
    walls = spec["arena"]["walls"]
    assert np.allclose(m.state_lo[[0, 2]], walls[0::2]) and np.allclose(m.state_hi[[0, 2]], walls[1::2])
    assert np.isclose(m.state_hi[4] - m.state_lo[4], 2 * np.pi) and m.periodic[4]
    rng = np.random.default_rng(1)
    s = rng.uniform(m.state_lo, m.state_hi, size=(9, 6))
    a = rng.uniform(m.control_lo, m.control_hi, size=(9, 2))
    x, vx, y, vy, phi, w = s.T
    mass, grav, cd_v = p["mass"], p["gravity"], p["drag_v"]
    expected = np.stack(
        [
            vx,
            -(cd_v * vx + (a[:, 0] + a[:, 1]) * np.sin(phi)) / mass,
            vy,
            -grav - cd_v * vy / mass + (a[:, 0] + a[:, 1]) * np.cos(phi) / mass,
            w,
            (-p["drag_phi"] * w + p["arm"] * (a[:, 1] - a[:, 0])) / p["inertia"],
        ],
        axis=1,
    )
    assert np.allclose(m.dynamics(s, a), expected)
    hover = np.array([[2.0, 0.0, 2.0, 0.0, 0.0, 0.0]])
    assert np.allclose(m.dynamics(hover, np.full((1, 2), p["mass"] * p["gravity"] / 2)), 0)


@pytest.mark.parametrize("name", sorted(DEFAULT_SPEC))
def test_decomposition_covers_state_and_resolves_targets(name):
    m = models.get(name)
    dims = sorted(d for s in m.subsystems for d in s.dims)
    assert set(dims) == set(range(m.state_dim))
    for sub in m.subsystems:
        # >= 4 nodes across every target diameter
        assert np.all(2 * m.radius[list(sub.dims)] / sub.grid.spacing >= 4 - 1e-9), sub.name
        assert sub.grid.shape == tuple(m.spec["curriculum"]["grid"][sub.name])
        assert set(sub.inputs).isdisjoint(sub.dims)


def test_car_fictitious_bounds_come_from_v_and_kappa_sets():
    m = models.get("car5d")
    start = np.array([[0.0, 0.0, 0.3, 1.5, 0.6]])
    rs = expand_backwards(m, start)
    parts = {p.subsystem.name: p for p in rs.parts}
    v_rng, k_rng = parts["v"].ranges[3], parts["kappa"].ranges[4]
    accel, kappa_rate = m.control_hi
    reach_v, reach_k = m.radius[3] + accel * m.horizon, m.radius[4] + kappa_rate * m.horizon
    assert v_rng[0] <= 1.5 - reach_v + 1e-9 and v_rng[1] >= min(1.5 + reach_v, m.state_hi[3]) - 1e-9
    assert k_rng[0] <= 0.6 - reach_k + 1e-9 and k_rng[1] >= 0.6 + reach_k - 1e-9
    dyn = next(s for s in m.subsystems if s.name == "x_theta").build({3: v_rng, 4: k_rng})
    w = heading_rate_range(v_rng, k_rng)
    assert dyn.u_lo == [v_rng[0], w[0]] and dyn.u_hi == [v_rng[1], w[1]]
    assert w[1] > 1.0  # not the released code's fixed 1.0 rad/s
    assert max(abs(w[0]), abs(w[1])) <= max(map(abs, v_rng)) * max(map(abs, k_rng)) + 1e-12
    assert heading_rate_range((-1.0, 2.0), (-0.5, 0.25)) == (-1.0, 0.5)


def test_quad_order_and_fictitious_bounds():
    m = models.get("quad6d")
    rs = expand_backwards(m, np.array([load_spec("PlanarQuad")["start"]["state"]]))
    order = [p.subsystem.name for p in rs.parts]
    assert order.index("omega") < order.index("vx_phi") < order.index("x")
    assert order.index("vy_phi") < order.index("y")
    parts = {p.subsystem.name: p for p in rs.parts}
    w = parts["omega"].ranges[5]
    vx_dyn = next(s for s in m.subsystems if s.name == "vx_phi").build({5: w})
    assert vx_dyn.u_lo[1] == w[0] and vx_dyn.u_hi[1] == w[1]
    assert np.isclose(vx_dyn.u_hi[0], 2 * m.control_hi[0])
    # one T of full differential thrust: omega spans about l * t_max / I * T either way
    p = m.spec["dynamics"]
    assert w[1] >= p["arm"] * m.control_hi[0] / p["inertia"] * m.horizon * 0.95


def test_other_spec_and_missing_key():
    variant = load_spec("CarOversteer")
    assert models.get("car5d", spec=variant).spec is variant
    base = load_spec("Car")
    data = copy.deepcopy(base.data)
    del data["curriculum"]["radius"]["kappa"]
    with pytest.raises(SpecError, match=r"car\.toml.*curriculum\.radius\.kappa"):
        models.get("car5d", spec=replace(base, data=data))
    data = copy.deepcopy(load_spec("PlanarQuad").data)
    del data["curriculum"]["range"]["omega"]
    with pytest.raises(SpecError, match=r"planar_quad\.toml.*curriculum\.range\.omega"):
        models.get("quad6d", spec=replace(load_spec("PlanarQuad"), data=data))
