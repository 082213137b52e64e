"""Result records: schema validation, JSONL reading with line numbers, atomic append."""

import json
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
