"""Solver speed: each subsystem solve and one full ExpandBackwards for both curriculum models.

Prints medians of a few repeats at the default grids of tasks/*.toml; the target is one full expansion
under 0.3 s per model. Run: ``python bench/reach_speed.py``.
"""

from __future__ import annotations

import numpy as np
from _summary import median_time, summary  # bench/ is on sys.path when a bench script runs

from barc_bench import models
from barc_bench.reach import expand_backwards, solve
from barc_bench.reach.targets import ellipsoid_union
from barc_bench.spec import load_spec

TARGET_S = 0.3
REPEATS = 5


def starts_for(name: str) -> np.ndarray:
    if name == "car5d":
        theta, v = load_spec("Car")["protocol"]["goals"][0]
        return np.array([[0.0, 0.0, theta, v, 0.0]])
    return np.array([load_spec("PlanarQuad")["start"]["state"]], dtype=float)


def main(repeats: int = REPEATS) -> None:
    for name in models.names():
        model = models.get(name)
        starts = starts_for(name)
        rs = expand_backwards(model, starts)
        ranges = {d: r for part in rs.parts for d, r in part.ranges.items()}
        print(f"{name}: scheme {model.scheme}, dtype {np.dtype(model.dtype).name}, T = {model.horizon} s")
        for part in rs.parts:
            sub = part.subsystem
            dims = list(sub.dims)
            dyn = sub.build({d: ranges[d] for d in sub.inputs})
            target = ellipsoid_union(sub.grid, starts[:, dims], model.radius[dims])
            args = (sub.grid, dyn, target, [model.horizon], model.scheme, model.mode, model.dtype)
            t = median_time(lambda args=args: solve(*args), repeats)
            print(f"  {sub.name:8s} grid {str(sub.grid.shape):11s} {1e3 * t:7.1f} ms")
        for label, s in (("1 start", starts), ("300 starts", rs.sample(300, np.random.default_rng(0)))):
            t = median_time(lambda s=s, model=model: expand_backwards(model, s), repeats)
            verdict = "meets" if t < TARGET_S else "MISSES"
            print(f"  expand_backwards ({label}): {1e3 * t:7.1f} ms  ({verdict} the {TARGET_S} s target)")
            summary("reach_speed", f"{name}: expand_backwards ({label})", 1e3 * t, "ms", f"< {1e3 * TARGET_S:.0f} ms")


if __name__ == "__main__":
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=REPEATS, help="timed repeats per measurement (the median counts)")
    main(ap.parse_args().repeats)
