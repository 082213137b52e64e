"""Pretrained policies: :func:`load_policy` (``barc_bench.load_policy``) loads a trained policy from a run
folder or one of its policy files; :func:`published_policy` loads the policy behind a leaderboard record.

Every policy file is read with ``torch.load(weights_only=True)`` (a file never executes code) and checked
against its run's ``config.json`` (task, goal, seed, curriculum). The returned
:class:`~barc_bench.experiment.rundir.LoadedPolicy` acts with the protocol's deterministic float64 policy::

    import barc_bench

    policy = barc_bench.load_policy("leaderboard/runs/reproduce/Car/barc/seed1")
    env = barc_bench.make(policy.spec.id, goal=policy.goal)
    obs, _ = env.reset(seed=0)
    action = policy.act(obs[None])[0]
"""

from __future__ import annotations

from pathlib import Path

from barc_bench.experiment.rundir import LoadedPolicy


def load_policy(source: str | Path, iteration: int | None = None) -> LoadedPolicy:
    """The policy of a run folder (``iteration``: 0-based as in ``log.jsonl`` and ``policies/iter_NNNN.pt``;
    default the last saved) or of one policy file ``RUN/policies/iter_NNNN.pt`` (its run folder's
    ``config.json`` must be beside ``policies/``)."""
    from barc_bench.experiment import rundir

    path = Path(source)
    if path.is_file():
        match = rundir._POLICY_NAME.fullmatch(path.name)
        if match is None or path.parent.name != "policies":
            raise ValueError(f"{path}: not a policy file of a run folder (expected RUN/policies/iter_NNNN.pt)")
        if iteration is not None and iteration != int(match.group(1)):
            raise ValueError(f"{path} holds iteration {int(match.group(1))}, not {iteration}")
        run_dir, iteration = path.parent.parent, int(match.group(1))
    elif path.is_dir():
        run_dir = path
    else:
        raise FileNotFoundError(f"{path}: no such run folder or policy file")
    if not (run_dir / "config.json").is_file():
        raise FileNotFoundError(f"{run_dir}: not a run folder (no config.json)")
    return rundir.load_policy(run_dir, iteration)


def published_policy(task: str, method: str, seed: int, board: str | Path | None = None) -> LoadedPolicy:
    """The evaluated policy of the current leaderboard record of (``task``, ``method``, ``seed``); ``board``:
    the leaderboard folder (default: ``./leaderboard``, else the checkout's)."""
    from barc_bench.benchmark.published import published_run

    pub = published_run(task, method, seed, board)
    return load_policy(pub.run_dir, pub.iteration)
