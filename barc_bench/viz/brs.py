"""Figure of decomposed BRSs (the paper appendix's): zero contours of each 2-D subsystem for several horizons."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from barc_bench.reach.brs import expand_backwards  # noqa: E402
from barc_bench.reach.system import DecomposedSystem  # noqa: E402


def plot_brs(
    model: DecomposedSystem,
    starts: np.ndarray,
    horizons: Sequence[float],
    path: str | Path,
    samples: np.ndarray | int | None = None,
    seed: int = 0,
) -> Path:
    """Save a PNG: one panel per 2-D subsystem, ``{V(-T) <= 0}`` outlined per horizon ``T`` (s), the starts
    (black crosses) and BRS samples (dots; an int draws that many from the longest horizon's set)."""
    starts = model.as_states(starts)
    sets = [expand_backwards(model, starts, h) for h in sorted(horizons)]
    if isinstance(samples, int):
        samples = sets[-1].sample(samples, np.random.default_rng(seed))
    planar = [k for k, p in enumerate(sets[0].parts) if len(p.subsystem.dims) == 2]
    fig, axes = plt.subplots(1, len(planar), figsize=(4.5 * len(planar), 4), squeeze=False)
    colours = plt.cm.viridis(np.linspace(0, 0.9, len(sets)))
    for ax, k in zip(axes[0], planar, strict=True):
        sub = sets[0].parts[k].subsystem
        a, b = sub.dims
        xs, ys = sub.grid.coords
        for rs, colour in zip(sets, colours, strict=True):
            ax.contour(xs, ys, rs.parts[k].values.T.astype(float), levels=[0.0], colors=[colour])
            ax.plot([], [], color=colour, label=f"T = {rs.horizon:g} s")
        if samples is not None:
            ax.plot(samples[:, a], samples[:, b], ".", ms=2, color="tab:orange", label="samples")
        ax.plot(starts[:, a], starts[:, b], "kx", label="starts")
        ax.set_xlabel(model.state_names[a])
        ax.set_ylabel(model.state_names[b])
        ax.set_title(f"{model.name}: ({model.state_names[a]}, {model.state_names[b]})")
        ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
