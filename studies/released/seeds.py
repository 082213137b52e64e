"""How many seeds the car's claims need (issue 24): a seed's "solved within 30 outer iterations" is a coin
with the method's per-seed solve probability p. Prints the 95 % Clopper-Pearson interval of k solved seeds of
n, and how often a claim of the form ">= 80 % of n seeds solve" holds for a given p.

    python studies/released/seeds.py
"""

from __future__ import annotations

import math

from scipy.stats import beta, binom


def interval(k: int, n: int, alpha: float = 0.05) -> tuple[float, float]:
    lo = float(beta.ppf(alpha / 2, k, n - k + 1)) if k > 0 else 0.0
    hi = float(beta.ppf(1 - alpha / 2, k + 1, n - k)) if k < n else 1.0
    return lo, hi


def main() -> None:
    print("observed                      95 % interval of the per-seed solve probability")
    for label, k, n in (("barc_released (single goal)", 4, 5), ("barc_released_goals so far", 1, 5)):
        lo, hi = interval(k, n)
        print(f"  {label:<28} {k}/{n}: [{lo:.2f}, {hi:.2f}]")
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
