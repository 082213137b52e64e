"""``from barc_bench import suite``: the dm_control suite of the barc-bench tasks, as ``dm_control.suite``
(``suite.load(domain_name, task_name)``, ``suite.ALL_TASKS``, ``suite.BENCHMARKING``); it lives in
:mod:`barc_bench.envs.suite`."""

from barc_bench.envs.suite import ALL_TASKS, BENCHMARKING, BarcTask, Physics, load

__all__ = ["ALL_TASKS", "BENCHMARKING", "BarcTask", "Physics", "load"]
