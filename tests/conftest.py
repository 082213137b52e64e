"""Test-session settings: one torch thread per pytest-xdist worker (two workers share two cores; OpenMP threads
spinning against each other made a learning test 20x slower). Subprocesses inherit it."""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")
