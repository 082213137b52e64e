"""Decomposed BRSs (ExpandBackwards) checked against the analytic curriculum models themselves."""

from dataclasses import replace

import matplotlib.pyplot as plt
import numpy as np
import pytest
from png_helpers import pixels_per_panel, read_png

from barc_bench import models
from barc_bench.reach import Grid, expand_backwards
from barc_bench.reach.brs import projection_range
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


def test_brs_of_many_starts_is_the_union_of_their_brss():
    """The BRS of 300 starts contains every start and every single start's own BRS (node for node, and by
    sampling), and is larger than each of them: the target is the union of all start neighbourhoods."""
    model = models.get("car5d")
    first = expand_backwards(model, car_goals()[:1])
    rng = np.random.default_rng(3)
    starts = first.sample(300, rng)
    rs = expand_backwards(model, starts)
    assert rs.contains(starts).all()
    for i in (0, 150, 299):
        one = expand_backwards(model, starts[i : i + 1])
        assert rs.contains(one.sample(300, rng)).all()
        for a, b in zip(one.parts, rs.parts, strict=True):
            assert np.all(b.values[a.values <= 0] <= 0), a.subsystem.name
        assert sum(int(np.sum(b.values <= 0)) for b in rs.parts) > sum(int(np.sum(a.values <= 0)) for a in one.parts)


def test_tube_contains_set():
    model = models.get("quad6d")
    starts = quad_start()
    tube = expand_backwards(model, starts)
    exact = expand_backwards(replace(model, mode="set"), starts)
    members = exact.sample(300, np.random.default_rng(4))
    assert tube.contains(members).all()


def test_plot_draws_contours_samples_and_starts(tmp_path):
    """Two panels (the car's planar subsystems (x, theta), (y, theta)) of 9 x 4 in at 100 dpi, each with the
    zero contour of both horizons (viridis colours) and the orange samples drawn in the plot below the legend
    (the goal's theta is -2.2 rad: the lower half of each panel)."""
    horizons = [0.5, 1.0]
    out = plot_brs(models.get("car5d"), car_goals()[:1], horizons, tmp_path / "brs.png", samples=100)
    rgb = read_png(out, (400, 900))
    below_legend = slice(200, 400)
    for colour in [plt.cm.viridis(x)[:3] for x in np.linspace(0, 0.9, len(horizons))] + ["tab:orange"]:
        counts = pixels_per_panel(rgb, colour, 2, below_legend)
        assert min(counts) >= 20, (colour, counts)


# -- projection_range: the range of one axis over member nodes (periodic axes: arcs that may wrap) -----------
N = 16
CIRCLE = Grid([-np.pi, 0.0], [np.pi, 1.0], [N, 5], periodic=[True, False])  # axis 0 periodic, 16 nodes
DX = 2 * np.pi / N


def _members(nodes) -> np.ndarray:
    """Member mask with the given axis-0 nodes set, each in another node of axis 1 (projected away)."""
    m = np.zeros(CIRCLE.shape, dtype=bool)
    for k, i in enumerate(nodes):
        m[i, k % CIRCLE.shape[1]] = True
    return m


def _shortest_arc(nodes) -> tuple[int, int]:
    """Brute force: (first node, node count) of the shortest run of consecutive nodes (cyclically) that holds
    every member node."""
    best = None
    for first in range(N):
        for count in range(1, N + 1):
            if set(nodes) <= {(first + j) % N for j in range(count)}:
                if best is None or count < best[1]:
                    best = (first, count)
                break
    return best


def test_projection_arc_across_the_seam():
    """Members on both sides of the seam (nodes 14, 15, 0, 1): one arc from node 13 to node 2 + 16 (one cell of
    widening each side): ``hi`` beyond grid.hi, 5 cells long (not the whole 16-cell circle)."""
    lo, hi = projection_range(CIRCLE, _members([14, 15, 0, 1]), 0)
    assert CIRCLE.lo[0] <= lo < CIRCLE.hi[0] and hi > CIRCLE.hi[0]
    assert lo == pytest.approx(-np.pi + 13 * DX) and hi == pytest.approx(-np.pi + 18 * DX)
    assert hi - lo == pytest.approx(5 * DX) and hi - lo < 2 * np.pi


def test_projection_arc_whole_circle_and_single_node():
    full = (pytest.approx(-np.pi), pytest.approx(np.pi))
    assert projection_range(CIRCLE, _members(range(N)), 0) == full
    assert projection_range(CIRCLE, _members(range(0, N, 2)), 0) == full  # gaps of one node: covered by widening
    lo, hi = projection_range(CIRCLE, _members([5]), 0)  # one node: widened by one cell on each side
    assert lo == pytest.approx(-np.pi + 4 * DX) and hi == pytest.approx(-np.pi + 6 * DX)
    lo, hi = projection_range(CIRCLE, _members([0]), 0)  # node 0: the arc starts at node 15 and wraps
    assert lo == pytest.approx(-np.pi + 15 * DX) and hi == pytest.approx(-np.pi + 17 * DX) and hi > np.pi
    with pytest.raises(ValueError, match="empty"):
        projection_range(CIRCLE, np.zeros(CIRCLE.shape, dtype=bool), 0)


def test_projection_arc_is_the_shortest_covering_arc():
    """Random member sets: the arc is the shortest run of nodes holding every member, one cell wider at each
    end (the whole circle when that reaches around), and every member node lies on it."""
    rng = np.random.default_rng(0)
    for _ in range(200):
        nodes = sorted(set(rng.integers(0, N, size=rng.integers(1, 6)).tolist()))
        lo, hi = projection_range(CIRCLE, _members(nodes), 0)
        first, count = _shortest_arc(nodes)
        if count + 1 >= N:  # widened by one cell each side, the arc closes
            assert (lo, hi) == (pytest.approx(-np.pi), pytest.approx(np.pi)), nodes
            continue
        assert CIRCLE.lo[0] <= lo < CIRCLE.hi[0], nodes
        assert hi - lo == pytest.approx((count + 1) * DX), nodes
        x = CIRCLE.coords[0][nodes]
        assert np.all(lo + np.mod(x - lo, 2 * np.pi) <= hi + 1e-9), nodes


def test_projection_range_non_periodic_axis():
    """The non-periodic axis 1 (5 nodes on [0, 1]): one cell of widening, clipped to the grid."""
    m = np.zeros(CIRCLE.shape, dtype=bool)
    m[3, 2] = m[7, 3] = True
    assert projection_range(CIRCLE, m, 1) == (pytest.approx(0.25), pytest.approx(1.0))
    m[:] = False
    m[0, 0] = True
    assert projection_range(CIRCLE, m, 1) == (pytest.approx(0.0), pytest.approx(0.25))
