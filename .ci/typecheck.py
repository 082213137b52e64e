"""The type check of `make lint`: mypy --strict over barc_bench, against a committed baseline that may only
shrink, and with no error at all in the core packages (CORE).

A new error (one not in `.ci/mypy-baseline.txt`, compared by file, message and code, line numbers aside)
fails the check, and so does any error under CORE, baseline or not; errors fixed since leave the baseline
larger than it needs to be, which the check reports (`python .ci/typecheck.py --update` rewrites it). The
settings are `[tool.mypy]` in pyproject.toml (strict there).
"""

from __future__ import annotations

import re
import subprocess
import sys
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BASELINE = ROOT / ".ci" / "mypy-baseline.txt"
# the packages that must type-check clean under --strict: the kinds, the learner, the reachability solver,
# the experiment runner and the benchmark
CORE = tuple(f"barc_bench/{p}/" for p in ("kinds", "rl", "reach", "experiment", "benchmark"))
LINE = re.compile(r"^(?P<path>[^:]+):\d+(?::\d+)?: error: (?P<rest>.*)$")


def errors() -> Counter[str]:
    out = subprocess.run(
        [sys.executable, "-m", "mypy", "barc_bench", "--no-error-summary", "--hide-error-context"],
        capture_output=True,
        text=True,
        cwd=ROOT,
    ).stdout
    found = Counter(f"{m['path']}: {m['rest']}" for line in out.splitlines() if (m := LINE.match(line)))
    if not found and "error" in out:
        raise SystemExit(f"mypy did not run: {out[-2000:]}")
    return found


def main() -> int:
    found = errors()
    if "--update" in sys.argv:
        core = sorted(e for e in found.elements() if e.startswith(CORE))
        if core:
            print("\n".join(f"type error in a core package: {e}" for e in core))
            return 1  # the core packages are never baselined
        BASELINE.write_text("".join(f"{e}\n" for e in sorted(found.elements())))
        print(f"typecheck: baseline written, {sum(found.values())} errors")
        return 0
    baseline = Counter(line for line in BASELINE.read_text().splitlines() if line.strip())
    new, gone = found - baseline, baseline - found
    core = Counter({e: n for e, n in found.items() if e.startswith(CORE)})
    for e in sorted(new.elements()):
        print(f"new type error: {e}")
    for e in sorted((core - new).elements()):
        print(f"type error in a core package: {e}")
    if gone:
        print(f"typecheck: {sum(gone.values())} baseline errors are fixed; shrink it: python .ci/typecheck.py --update")
    print(f"typecheck: {sum(found.values())} errors, {sum(new.values())} new (baseline {sum(baseline.values())})")
    return 1 if new or core else 0


if __name__ == "__main__":
    sys.exit(main())
