"""Result records: schema validation, JSONL reading with line numbers, atomic append."""

import json
import re
import shutil
from pathlib import Path

import pytest

import barc_bench  # noqa: F401
from barc_bench.benchmark.results import (
    ResultsError,
    append_record,
    encode,
    latest,
    read_all,
    read_results,
    validate_record,
)

REPO = Path(__file__).resolve().parent.parent

FIXTURES = Path(__file__).parent / "fixtures" / "leaderboard_results"


@pytest.fixture
def good() -> dict:
    return json.loads((FIXTURES / "Car.jsonl").read_text().splitlines()[1])


@pytest.fixture
def results(tmp_path) -> Path:
    d = tmp_path / "results"
    shutil.copytree(FIXTURES, d)
    return d


def test_fixture_files_are_valid():
    recs = read_all(FIXTURES)
    assert sorted(recs) == ["Car", "PlanarQuad"]
    assert len(recs["Car"]) == 13 and len(recs["PlanarQuad"]) == 10


def test_latest_record_per_seed_wins():
    recs = read_results(FIXTURES / "Car.jsonl")
    barc3 = [r for r in latest(recs) if r["method"] == "barc" and r["seed"] == 3]
    assert len(barc3) == 1 and barc3[0]["success_rate"] == 0.90  # line 5 supersedes line 1
    assert len(latest(recs)) == 12


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("success_rate", 1.5),
        ("success_rate", "high"),
        ("seed", 1.0),
        ("seed", True),
        ("task", "barc_bench/Nope-v0"),
        ("curriculum", "magic"),
        ("goal", [1.0]),
        ("policy_sha256", "abc"),
        ("frames_to_solve", -1),
        ("versions", {"torch": "2"}),
        ("budget", {}),
        ("schema", "v0"),
    ],
)
def test_bad_field_is_named(good, field, value):
    good[field] = value
    with pytest.raises(ResultsError, match=f"field '{field}'"):
        validate_record(good)


def test_missing_unknown_and_inconsistent_fields(good):
    with pytest.raises(ResultsError, match="missing field 'seed'"):
        validate_record({k: v for k, v in good.items() if k != "seed"})
    with pytest.raises(ResultsError, match="unknown field 'extra'"):
        validate_record({**good, "extra": 1})
    with pytest.raises(ResultsError, match="field 'method'"):
        validate_record({**good, "method": "random"})


def _corrupt(path: Path, lineno: int, text: str) -> None:
    lines = path.read_text().splitlines(keepends=True)
    lines[lineno - 1] = text + "\n"
    path.write_text("".join(lines))


def test_malformed_line_rejected_with_line_number(results, good):
    path = results / "Car.jsonl"
    _corrupt(path, 3, encode({**good, "success_rate": "high"}).decode().strip())
    with pytest.raises(ResultsError, match=r"Car\.jsonl:3: field 'success_rate'"):
        read_results(path)
    _corrupt(path, 3, '{"schema": "barc-bench-result-v1", ')
    with pytest.raises(ResultsError, match=r"Car\.jsonl:3: not a JSON object line"):
        read_results(path)
    _corrupt(path, 3, json.dumps({**good, "mean_return": float("nan")}))
    with pytest.raises(ResultsError, match=r"Car\.jsonl:3: not a JSON object line \(NaN is not allowed"):
        read_results(path)


def test_wrong_file_and_incomplete_line(results, good):
    quad = results / "PlanarQuad.jsonl"
    quad.write_bytes(quad.read_bytes() + encode(good))
    with pytest.raises(ResultsError, match=r"PlanarQuad\.jsonl:11: field 'task'.*this file holds PlanarQuad"):
        read_results(quad)
    car = results / "Car.jsonl"
    car.write_bytes(car.read_bytes() + encode(good)[:40])
    with pytest.raises(ResultsError, match=r"Car\.jsonl:14: incomplete last line"):
        read_results(car)


def test_append_adds_exactly_one_line(tmp_path, good):
    d = tmp_path / "res"
    path = append_record(d, good)
    assert path == d / "Car.jsonl"
    first = path.read_bytes()
    goal = barc_bench.load_spec(good["train_task"])["protocol"]["goals"][1]
    append_record(d, {**good, "seed": 1, "goal": goal})
    data = path.read_bytes()
    assert data.startswith(first) and data.count(b"\n") == 2
    assert [r["seed"] for r in read_results(path)] == [good["seed"], 1]


def test_append_refuses_invalid_record_or_broken_file(results, good):
    path = results / "Car.jsonl"
    before = path.read_bytes()
    with pytest.raises(ResultsError):
        append_record(results, {**good, "success_rate": -0.1})
    assert path.read_bytes() == before
    _corrupt(path, 2, "garbage")
    broken = path.read_bytes()
    with pytest.raises(ResultsError, match=r"Car\.jsonl:2"):
        append_record(results, good)
    assert path.read_bytes() == broken


def test_the_record_types_and_the_field_checks_are_one_schema():
    """Record and AgentRecord (the TypedDicts) name exactly the fields FIELDS and EXTERNAL_FIELDS check, and
    every committed record is one of them."""
    from barc_bench.benchmark.record import EXTERNAL_FIELDS, FIELDS, AgentRecord, Record
    from barc_bench.benchmark.results import read_all

    assert set(Record.__required_keys__) == set(FIELDS) and not Record.__optional_keys__
    assert set(AgentRecord.__required_keys__) == set(EXTERNAL_FIELDS) and not AgentRecord.__optional_keys__
    records = [r for rs in read_all(REPO / "leaderboard" / "results").values() for r in rs]
    assert records and all(set(r) in (set(FIELDS), set(EXTERNAL_FIELDS)) for r in records)


def test_a_log_row_is_one_schema_with_the_runner_and_the_reader(tmp_path):
    """The runner's row (OpenIteration.row), the LogRow TypedDict and the reader's checks name the same
    fields; the reader refuses a row with a field missing, unknown or of the wrong type, naming it."""
    from barc_bench.experiment.logrow import LOG_KEYS, LOG_TYPES, LogRow
    from barc_bench.experiment.rundir import EvaluationError, read_log

    assert tuple(LogRow.__annotations__) == LOG_KEYS == tuple(LOG_TYPES)
    assert set(LogRow.__required_keys__) == set(LOG_KEYS)
    log = next((REPO / "leaderboard" / "runs").glob("**/log.jsonl"))
    good = json.loads(log.read_text().splitlines()[0])
    assert set(good) == set(LOG_KEYS)
    for edit, message in (
        (lambda r: r.pop("round_log"), "KeyError: 'round_log'"),
        (lambda r: r.update(extra=1), "unknown field 'extra'"),
        (lambda r: r.update(rounds=-1), "field 'rounds' is -1"),
        (lambda r: r.update(time={"total": float("nan")}), "field 'time'"),
    ):
        row = json.loads(json.dumps(good))
        edit(row)
        (tmp_path / "log.jsonl").write_text(json.dumps(row) + "\n")
        with pytest.raises(EvaluationError, match=re.escape(message)):
            read_log(tmp_path)
