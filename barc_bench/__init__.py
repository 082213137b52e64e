"""barc-bench: MuJoCo benchmark suite for curriculum RL (BaRC, Ivanovic et al., ICRA 2019).

``import barc_bench`` registers every task of ``tasks/*.toml`` with gymnasium as ``barc_bench/<Name>-v0``.
Headless rendering uses EGL unless ``MUJOCO_GL`` is already set (it must be set before mujoco is imported).
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

from barc_bench.spec import (  # noqa: E402
    get_spec,
    load_spec,  # noqa: E402
    make,
    register_all,
    task_ids,
)

__version__ = "0.1.0"
__all__ = ["get_spec", "load_spec", "make", "register_all", "task_ids"]

register_all()
