"""``python -m barc_bench.cli``."""

import sys

from barc_bench.cli import main

sys.exit(main())
