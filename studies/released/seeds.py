"""How many seeds the car's claims need (issue 24): a seed's "solved within 30 outer iterations" is a coin
with the method's per-seed solve probability p. Prints, per experiment of ``studies/released/experiments.py``
that has runs, the 95 % Clopper-Pearson interval of its k solved seeds of n and the two-sided Fisher exact
p-value of its count against the full profile's (``barc_released``); then how often a claim of the form
">= 80 % of n seeds solve" holds for a given p.

    python studies/released/seeds.py [--root /work/runs/released]

The counts are ``summary.py``'s, read from the same folders (``--root``, else the committed copies). "so far"
marks an experiment with a seed whose verdict is not in yet (running, or stopped before its 30 outer
iterations and its budget).
"""

from __future__ import annotations

import argparse
import math
import runpy
from pathlib import Path

from scipy.stats import beta, binom, fisher_exact

HERE = Path(__file__).resolve().parent
SUMMARY = runpy.run_path(str(HERE / "summary.py"))
PROFILE = "barc_released"


def interval(k: int, n: int, alpha: float = 0.05) -> tuple[float, float]:
    lo = float(beta.ppf(alpha / 2, k, n - k + 1)) if k > 0 else 0.0
    hi = float(beta.ppf(1 - alpha / 2, k + 1, n - k)) if k < n else 1.0
    return lo, hi


def against(k: int, n: int, k0: int, n0: int) -> float:
    """Two-sided Fisher exact p-value of k of n solved against k0 of n0."""
    return float(fisher_exact([[k, n - k], [k0, n0 - k0]]).pvalue)


def observed(root: Path) -> list[str]:
    names = [*SUMMARY["PROFILE"]["EXPERIMENTS"], *SUMMARY["PROFILE"]["ABLATIONS"]]
    counts = {}
    for name in names:
        lines = SUMMARY["seed_lines"](name, root)
        if lines:
            counts[name] = (SUMMARY["solved_within"](lines), len(lines), all(ln["decided"] for ln in lines))
    k0, n0, _ = counts[PROFILE]
    out = [f"{'observed':<32}{'solved':<14}95 % interval of p   Fisher p against {PROFILE} ({k0}/{n0})"]
    for name, (k, n, decided) in counts.items():
        lo, hi = interval(k, n)
        vs = "" if name == PROFILE or name.startswith("quad") else f"{against(k, n, k0, n0):.3f}"
        out.append(f"  {name:<30}{f'{k}/{n}' + ('' if decided else ' so far'):<14}[{lo:.2f}, {hi:.2f}]         {vs}")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", type=Path, default=Path("/work/runs/released"))
    args = ap.parse_args()
    print("\n".join(observed(args.root)))
    print("\nn seeds | P(claim '>= 80 % solve' holds) if p = 0.8 / 0.5 | intervals of 0.8 n and 0.2 n solved")
    for n in (5, 10, 15, 20, 30):
        need = math.ceil(0.8 * n)
        hold = [float(binom.sf(need - 1, n, p)) for p in (0.8, 0.5)]
        a, b = interval(round(0.8 * n), n), interval(round(0.2 * n), n)
        apart = "apart" if a[0] > b[1] else "overlap"
        print(
            f"  {n:>3}   | {hold[0]:.2f} / {hold[1]:.2f}"
            f"                             | [{a[0]:.2f}, {a[1]:.2f}] vs [{b[0]:.2f}, {b[1]:.2f}]: {apart}"
        )


if __name__ == "__main__":
    main()
