"""A complete log row for tests that write run logs by hand (the schema: ``barc_bench.experiment.logrow``)."""

from barc_bench.experiment.logrow import TIME_KEYS, LogRow


def log_row(**fields) -> LogRow:
    """A valid :class:`LogRow` of a one-round iteration, with ``fields`` replacing the defaults."""
    row = LogRow(
        iteration=0,
        frames=0,
        test_success=0.0,
        test_return=0.0,
        train_episode_return=0.0,
        train_episodes=0,
        rounds=1,
        round_log=[{}],
        n_starts=None,
        n_old_starts=None,
        brs_bounds=None,
        solved=False,
        wall_time=0.0,
        time=dict.fromkeys(TIME_KEYS, 0.0),
    )
    row.update(fields)  # type: ignore[typeddict-item]
    return row
