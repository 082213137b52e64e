"""The leaderboard's per-task figures, in the style of rliable (Agarwal et al., 2021): the performance profile
of the success rate, the IQM of the primary metric with its 95 % interval per method, and the probability of
improvement between ranked methods (``barc-bench leaderboard`` writes them to ``leaderboard/figures/``).

The numbers come from :mod:`barc_bench.benchmark.taskplots` (this module draws only: the figures' helpers use
no benchmark module), as any object with that module's ``TaskFigure`` fields (:class:`TaskFigureData`).

The PNG bytes depend on the numbers only: drawn on an Agg canvas (no pyplot state, no display), with
matplotlib's bundled DejaVu Sans, no mathtext (a ``$`` in a method name prints as itself), a fixed SVG hash
salt and no ``Software`` metadata, so that rebuilding the board rewrites identical files.
"""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Protocol

import matplotlib
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from barc_bench.curricula import CURRICULA
from barc_bench.experiment.checkpoint import atomic_write_bytes

DPI = 90
SIZE = (15.0, 4.4)  # inches: 1350 x 396 pixels
PALETTE = ("#8c564b", "#e377c2", "#17becf", "#bcbd22", "#7f7f7f", "#9467bd", "#ff7f0e", "#2ca02c")
UNRANKED_COLOUR = "#9e9e9e"
PREFIX = "board_"  # the figure files' prefix in the figures folder (the others there are not ours)


class BandData(Protocol):
    @property
    def point(self) -> Sequence[float]: ...
    @property
    def low(self) -> Sequence[float]: ...
    @property
    def high(self) -> Sequence[float]: ...


class ImprovementData(Protocol):
    @property
    def better(self) -> str: ...
    @property
    def worse(self) -> str: ...
    @property
    def point(self) -> float: ...
    @property
    def low(self) -> float: ...
    @property
    def high(self) -> float: ...


class TaskFigureData(Protocol):
    """What one task's figure shows (:class:`barc_bench.benchmark.taskplots.TaskFigure`)."""

    @property
    def task(self) -> str: ...
    @property
    def metric(self) -> str: ...
    @property
    def methods(self) -> Sequence[str]: ...
    @property
    def seeds(self) -> Mapping[str, int]: ...
    @property
    def required_seeds(self) -> int: ...
    @property
    def iqm(self) -> Mapping[str, tuple[float, float, float]]: ...
    @property
    def taus(self) -> Sequence[float]: ...
    @property
    def profile(self) -> Mapping[str, BandData]: ...
    @property
    def improvement(self) -> Sequence[ImprovementData]: ...

    def ranked(self, method: str) -> bool: ...


def colours(methods: Sequence[str]) -> dict[str, str]:
    """A colour per method: the registry's for a built-in curriculum's own name, the palette's in turn for
    every other name (variants such as ``none@PlanarQuadDense`` included)."""
    out: dict[str, str] = {}
    others = 0
    for m in methods:
        if m in CURRICULA:
            out[m] = CURRICULA[m].colour
        else:
            out[m] = PALETTE[others % len(PALETTE)]
            others += 1
    return out


def _label(data: TaskFigureData, method: str) -> str:
    n = data.seeds[method]
    return method if data.ranked(method) else f"{method} (unranked, {n} of {data.required_seeds} seeds)"


def _profile(ax: Axes, data: TaskFigureData, colour: Mapping[str, str]) -> None:
    for m in data.methods:
        band = data.profile[m]
        style = "-" if data.ranked(m) else "--"
        ax.step(data.taus, band.point, where="post", color=colour[m], ls=style, lw=1.8, label=_label(data, m))
        ax.fill_between(data.taus, band.low, band.high, step="post", color=colour[m], alpha=0.15, lw=0)
    ax.set_xlim(0, 1)
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("success rate threshold τ")
    ax.set_ylabel("fraction of runs with success rate > τ")
    ax.set_title("Performance profile (95% bootstrap band)")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8, framealpha=0.8)


def _intervals(ax: Axes, labels: Sequence[str], cis: Sequence[tuple[float, float, float]], cols: Sequence[str]) -> None:
    """rliable's interval plot: one row per entry, a bar over the interval and a tick at the point estimate."""
    for i, ((point, lo, hi), c) in enumerate(zip(cis, cols, strict=True)):
        y = len(cis) - 1 - i
        ax.barh(y, hi - lo, left=lo, height=0.6, color=c, alpha=0.55, lw=0)
        ax.plot([point, point], [y - 0.3, y + 0.3], color="black", lw=2)
    ax.set_yticks(range(len(cis)), list(reversed(labels)))
    ax.set_ylim(-0.6, max(len(cis), 1) - 0.4)
    ax.grid(axis="x", alpha=0.3)


def _iqm(ax: Axes, data: TaskFigureData, colour: Mapping[str, str]) -> None:
    methods = list(data.methods)
    cols = [colour[m] if data.ranked(m) else UNRANKED_COLOUR for m in methods]
    _intervals(ax, [_label(data, m) for m in methods], [data.iqm[m] for m in methods], cols)
    ax.set_xlabel(f"IQM of the {data.metric} over runs")
    ax.set_title("IQM (95% bootstrap interval)")
    if data.metric == "success rate":
        ax.set_xlim(-0.02, 1.02)


def _improvement(ax: Axes, data: TaskFigureData, colour: Mapping[str, str]) -> None:
    pairs = list(data.improvement)
    ax.set_title("Probability of improvement (95% interval)")
    ax.set_xlim(-0.02, 1.02)
    ax.axvline(0.5, color="grey", ls=":", lw=1)
    ax.set_xlabel(f"P(X > Y) of the {data.metric}, ranked methods only")
    if not pairs:
        ax.set_yticks([])
        ax.text(0.5, 0.5, "fewer than two ranked methods", ha="center", va="center", transform=ax.transAxes)
        return
    labels = [f"{p.better} > {p.worse}" for p in pairs]
    _intervals(ax, labels, [(p.point, p.low, p.high) for p in pairs], [colour[p.better] for p in pairs])


def render(data: TaskFigureData) -> bytes:
    """One task's figure as PNG bytes: profile, IQM and probability of improvement side by side."""
    with matplotlib.rc_context(  # the module docstring says why
        {
            "font.family": "DejaVu Sans",
            "font.size": 9.0,
            "svg.hashsalt": "barc-bench",
            "text.parse_math": False,
            "path.simplify": False,
        }
    ):
        fig = Figure(figsize=SIZE, dpi=DPI)
        FigureCanvasAgg(fig)
        axes = fig.subplots(1, 3, gridspec_kw={"width_ratios": [1.15, 1, 1]})
        colour = colours(data.methods)
        _profile(axes[0], data, colour)
        _iqm(axes[1], data, colour)
        _improvement(axes[2], data, colour)
        fig.suptitle(f"{data.task}: runs of each method ({data.required_seeds} protocol seeds)", fontsize=11)
        fig.tight_layout()
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=DPI, metadata={"Software": None})
    return buf.getvalue()


def write_figures(figures: Sequence[TaskFigureData], folder: str | Path, names: Mapping[str, str]) -> list[Path]:
    """Write each task's figure to ``folder / names[task]`` (rewritten only when its bytes change) and delete
    the board's figures of tasks no longer on it (files named ``board_*.png`` beside them); returns the paths."""
    folder = Path(folder)
    written = []
    for data in figures:
        path = folder / names[data.task]
        png = render(data)
        if not path.is_file() or path.read_bytes() != png:
            atomic_write_bytes(path, png)
        written.append(path)
    for d in {p.parent for p in written}:
        for old in d.glob(f"{PREFIX}*.png"):
            if old not in written:
                old.unlink()
    return written
