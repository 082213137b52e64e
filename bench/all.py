"""Every bench script in one run (``make bench``), then one table of their headline figures (the
``bench-summary`` lines, :mod:`_summary`). Each figure is a ratio measured side by side inside its own script,
so the table holds on a shared machine too; say what else ran when you quote it.

    python bench/all.py            # the full sizes (tens of minutes on one idle core)
    python bench/all.py --tiny     # every script at a smoke size (what CI runs: the figures mean nothing)
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

BENCH = Path(__file__).resolve().parent
CAR, QUAD = "barc_bench/Car-v0", "barc_bench/PlanarQuad-v0"

# name -> (script, full-size arguments, tiny arguments); one script may run in several configurations
RUNS: dict[str, tuple[str, list[str], list[str]]] = {
    "throughput": ("throughput.py", [], ["--seconds", "0.05", "--tasks", CAR, QUAD]),
    "learner_speed": ("learner_speed.py", [], ["--iters", "1", "--population", "2", "--tasks", QUAD]),
    "quad_sensors": ("quad_sensors.py", [], ["--seconds", "0.05", "--rounds", "1", "--population", "1"]),
    "barc_overhead": ("barc_overhead.py", [], ["--ppo-iters", "1"]),
    "barc_overhead_population": ("barc_overhead.py", ["--population", "5"], ["--ppo-iters", "1", "--population", "2"]),
    "evaluate_rho": ("evaluate_rho.py", [], ["--population", "2", "--rounds", "2", "--ppo-iters", "1"]),
    "eval_cost": ("eval_cost.py", [], ["--repeats", "1"]),
    "portable_cost": ("portable_cost.py", [], ["--repeats", "1", "--ppo-iters", "1"]),
    "reach_speed": ("reach_speed.py", [], ["--repeats", "1"]),
    "update_profile": ("update_profile.py", [], ["--steps", "5", "--repeats", "1"]),
    "memory": ("memory.py", [], ["--num-envs", "4", "--steps", "5", "--tasks", CAR]),
}


def run(name: str, tiny: bool) -> tuple[list[dict], float]:
    """Run one configuration; returns its summary lines and wall time. A failing script stops everything."""
    from _summary import parse  # bench/ is on sys.path when a bench script runs

    script, full, small = RUNS[name]
    t0 = time.perf_counter()
    res = subprocess.run(
        [sys.executable, str(BENCH / script), *(small if tiny else full)], capture_output=True, text=True
    )
    if res.returncode != 0:
        raise RuntimeError(f"bench/{script} ({name}) failed:\n{res.stdout[-2000:]}{res.stderr[-3000:]}")
    lines = parse(res.stdout)
    if not lines:
        raise RuntimeError(f"bench/{script} ({name}) printed no bench-summary line")
    return lines, time.perf_counter() - t0


def table(lines: list[dict]) -> str:
    out = ["| script | figure | value | target |", "|---|---|---:|---|"]
    for r in lines:
        value = f"{r['value']:.2f}x" if r["unit"] == "x" else f"{r['value']:.1f} {r['unit']}"
        out.append(f"| {r['script']} | {r['figure']} | {value} | {r['target'] or '-'} |")
    return "\n".join(out)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tiny", action="store_true", help="smoke sizes: checks that every script runs")
    ap.add_argument("--only", nargs="*", choices=list(RUNS), help="a subset of the configurations")
    args = ap.parse_args()
    lines = []
    for name in args.only or list(RUNS):
        got, seconds = run(name, args.tiny)
        print(f"{name}: {len(got)} figure(s) in {seconds:.0f} s", flush=True)
        lines += got
    print()
    print(table(lines))
    if args.tiny:
        print("\n(--tiny: smoke sizes; these figures are not measurements)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
