"""Decomposed BRSs (ExpandBackwards) checked against the analytic curriculum models themselves."""

import time
from dataclasses import replace

import numpy as np
import pytest

from barc_bench import models
from barc_bench.reach import expand_backwards
from barc_bench.spec import load_spec
from barc_bench.viz.brs import plot_brs


def car_goals() -> np.ndarray:
    goals = load_spec("Car")["protocol"]["goals"]
    return np.array([[0.0, 0.0, theta, v, 0.0] for theta, v in goals])


def quad_start() -> np.ndarray:
    return np.array([load_spec("PlanarQuad")["start"]["state"]], dtype=float)


CASES = {"car5d": car_goals, "quad6d": quad_start}


def backward_states(model, start: np.ndarray, horizon: float, rng, n: int = 400, pieces: int = 5) -> np.ndarray:
    """States from which the model reaches ``start`` after a random time in (0, T], under piecewise-constant
    random admissible controls (half of them bang-bang): integrate ``sdot = -f(s, a)`` backwards (RK4)."""
    steps_per_piece = 8
    t_end = horizon * rng.uniform(0.2, 1.0, size=n)
    lo, hi = model.control_lo, model.control_hi
    controls = rng.uniform(lo, hi, size=(pieces, n, len(lo)))
    bang = rng.random(n) < 0.5
    controls[:, bang] = np.where(rng.random((pieces, int(bang.sum()), len(lo))) < 0.5, lo, hi)
    s = np.repeat(start[None], n, axis=0)
    h = (t_end / (pieces * steps_per_piece))[:, None]
    for k in range(pieces):
        a = controls[k]
        for _ in range(steps_per_piece):
            k1 = -model.dynamics(s, a)
            k2 = -model.dynamics(s + h / 2 * k1, a)
            k3 = -model.dynamics(s + h / 2 * k2, a)
            k4 = -model.dynamics(s + h * k3, a)
            s = s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return model.wrap(s)


@pytest.mark.parametrize("name", sorted(CASES))
def test_starts_inside_own_brs_and_bounds(name):
    model = models.get(name)
    starts = CASES[name]()
    rs = expand_backwards(model, starts)
    assert rs.contains(starts).all()
    lo, hi = rs.bounds
    wrapped = starts.copy()
    for d, per in enumerate(model.periodic):
        if per:  # arcs may run past the period: compare in the arc's own frame
            wrapped[:, d] = lo[d] + np.mod(starts[:, d] - lo[d], model.state_hi[d] - model.state_lo[d])
    assert np.all((wrapped >= lo) & (wrapped <= hi))


@pytest.mark.parametrize("name", sorted(CASES))
def test_backward_simulation_is_inside(name):
    model = models.get(name)
    rng = np.random.default_rng(0)
    starts = CASES[name]()[:2]
    rs = expand_backwards(model, starts)
    reached = np.concatenate([backward_states(model, s, model.horizon, rng) for s in starts])
    assert rs.contains(reached).mean() >= 0.99
    # and the test can fail: states reached in 10 T are mostly outside the T-set
    far = np.concatenate([backward_states(model, s, 10 * model.horizon, rng) for s in starts])
    assert rs.contains(far).mean() < 0.5


@pytest.mark.parametrize("name", sorted(CASES))
def test_brs_grows_with_horizon(name):
    model = models.get(name)
    starts = CASES[name]()[:1]
    small = expand_backwards(model, starts, model.horizon / 2)
    large = expand_backwards(model, starts, model.horizon)
    members = small.sample(500, np.random.default_rng(1))
    assert large.contains(members).all()
    for a, b in zip(small.parts, large.parts, strict=True):
        assert np.sum(a.values <= 0) < np.sum(b.values <= 0)


@pytest.mark.parametrize("name", sorted(CASES))
def test_sample_members_reject_and_low_acceptance(name):
    model = models.get(name)
    rs = expand_backwards(model, CASES[name]()[:1])
    rng = np.random.default_rng(2)
    x0 = rs.starts[0, 0]
    samples = rs.sample(300, rng, reject=lambda s: s[:, 0] > x0)
    assert samples.shape == (300, model.state_dim)
    assert rs.contains(samples).all() and np.all(samples[:, 0] <= x0)
    with pytest.raises(RuntimeError, match="acceptance rate"):
        rs.sample(10, rng, reject=lambda s: np.ones(len(s), bool), max_draws=20_000)


def test_many_starts_fast_and_all_inside():
    model = models.get("car5d")
    first = expand_backwards(model, car_goals()[:1])
    starts = first.sample(300, np.random.default_rng(3))
    t0 = time.perf_counter()
    rs = expand_backwards(model, starts)
    elapsed = time.perf_counter() - t0
    assert rs.contains(starts).all()
    assert elapsed < 5.0


def test_tube_contains_set():
    model = models.get("quad6d")
    starts = quad_start()
    tube = expand_backwards(model, starts)
    exact = expand_backwards(replace(model, mode="set"), starts)
    members = exact.sample(300, np.random.default_rng(4))
    assert tube.contains(members).all()


def test_plot_writes_png(tmp_path):
    out = plot_brs(models.get("car5d"), car_goals()[:1], [0.05, 0.1], tmp_path / "brs.png", samples=100)
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000
