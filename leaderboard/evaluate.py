"""Evaluate a run on its task's protocol and append one record to ``leaderboard/results/<task name>.jsonl``.

Usage: ``python leaderboard/evaluate.py RUN_DIR [--iteration K] [--results-dir D]`` (the same as
``barc-bench evaluate``; see ``barc_bench/evaluation.py`` for the protocol and ``barc_bench/results.py``
for the record schema). Rebuild the page afterwards with ``barc-bench leaderboard``.
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # run from a checkout without installing

from barc_bench.cli import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main(["evaluate", *sys.argv[1:]]))
