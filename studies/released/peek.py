"""Summarize the released-profile logs: per seed, per outer iteration: test success, frames, rounds, and the
largest |action|, |v|, |kappa| seen in training (log_extremes)."""

import json
import sys
from pathlib import Path

root = Path(sys.argv[1] if len(sys.argv) > 1 else "/work/runs/released/barc_released")
for d in sorted(root.glob("seed*")):
    f = d / "log.jsonl"
    if not f.is_file():
        continue
    rows = [json.loads(line) for line in f.read_text().splitlines() if line.strip()]
    print(d.name)
    for r in rows:
        rl = r["round_log"]
        ma = [max(x["ppo"].get("max_abs_action", [0, 0])[i] for x in rl) for i in range(2)]
        mo = [max(x["ppo"].get("max_abs_obs", [0] * 6)[i] for x in rl) for i in (4, 5)]
        print(
            f"  it {r['iteration']:3d} test {r['test_success']:.3f} frames {r['frames']:8d} rounds {r['rounds']:2d}"
            f" sel_unique {rl[-1]['frac_selected_unique']:.2f} max|a| {ma[0]:.1f} {ma[1]:.1f}"
            f" max|v| {mo[0]:.2f} max|kappa| {mo[1]:.2f}"
        )
