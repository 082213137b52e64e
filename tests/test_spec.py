"""Task spec loading and validation: errors name the file and the bad key."""

import pytest

import barc_bench.spec as spec_module
from barc_bench.spec import SpecError, all_specs, data_dir, load_spec, load_spec_file


def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


def _specs_in(monkeypatch, folder):
    """``all_specs`` read from ``folder`` instead of ``tasks/`` (the uncached body: the real cache is untouched)."""
    monkeypatch.setattr(spec_module, "data_dir", lambda name: folder if name == "tasks" else data_dir(name))
    return all_specs.__wrapped__()


def test_two_spec_files_of_one_task_name_fail_to_load(tmp_path, monkeypatch):
    tasks = data_dir("tasks")
    car = (tasks / "car.toml").read_text()
    _write(tmp_path, "car.toml", car)
    _write(tmp_path, "planar_quad.toml", (tasks / "planar_quad.toml").read_text())
    specs = _specs_in(monkeypatch, tmp_path)  # the folder itself loads: distinct names
    assert sorted(specs) == ["Car", "PlanarQuad"] and specs["Car"].path == (tmp_path / "car.toml").resolve()
    # a second file (here a variant that forgot to rename the task) declaring task name "Car"
    _write(tmp_path, "car_copy.toml", 'extends = "car.toml"\n[task]\ndescription = "forgot to rename"\n')
    with pytest.raises(SpecError, match=r"car_copy\.toml: task name 'Car' also used by car\.toml"):
        _specs_in(monkeypatch, tmp_path)
    # the same name with another version is still one name: refused too
    (tmp_path / "car_copy.toml").write_text(car.replace("version = 0", "version = 1"))
    with pytest.raises(SpecError, match="task name 'Car' also used by"):
        _specs_in(monkeypatch, tmp_path)


def test_variants_inherit_and_override():
    base, var = load_spec("Car"), load_spec("CarOversteer")
    assert var["dynamics"] == base["dynamics"] and var["protocol"] == base["protocol"]
    assert var["disturbance"]["kind"] == "oversteer" and base["disturbance"]["kind"] == "none"
    assert load_spec("barc_bench/CarOversteer-v0") is var


def test_missing_key_names_file_and_key(tmp_path):
    text = (data_dir("tasks") / "car.toml").read_text().replace("pos_tol = 0.1", "")
    p = _write(tmp_path, "broken.toml", text)
    with pytest.raises(SpecError, match=r"broken\.toml.*goal\.pos_tol"):
        load_spec_file(p)


def test_wrong_type_names_key(tmp_path):
    text = (data_dir("tasks") / "car.toml").read_text().replace("horizon = 200", 'horizon = "long"')
    with pytest.raises(SpecError, match=r"time\.horizon.*wrong type"):
        load_spec_file(_write(tmp_path, "t.toml", text))


def test_bad_toml_and_unknown_kind(tmp_path):
    with pytest.raises(SpecError, match=r"bad\.toml: not valid TOML"):
        load_spec_file(_write(tmp_path, "bad.toml", "[task\nname ="))
    text = (data_dir("tasks") / "car.toml").read_text().replace('kind = "car"', 'kind = "boat"')
    with pytest.raises(SpecError, match=r"task\.kind"):
        load_spec_file(_write(tmp_path, "k.toml", text))


def test_extends_cycle_and_missing_parent(tmp_path):
    _write(tmp_path, "a.toml", 'extends = "b.toml"\n')
    _write(tmp_path, "b.toml", 'extends = "a.toml"\n')
    with pytest.raises(SpecError, match="cycle"):
        load_spec_file(tmp_path / "a.toml")
    with pytest.raises(SpecError, match="does not exist"):
        load_spec_file(_write(tmp_path, "c.toml", 'extends = "nope.toml"\n'))


def test_physics_dt_must_divide_control_dt(tmp_path):
    text = (data_dir("tasks") / "car.toml").read_text().replace("physics_dt = 0.005", "physics_dt = 0.003")
    with pytest.raises(SpecError, match="physics_dt"):
        load_spec_file(_write(tmp_path, "dt.toml", text))


def test_unknown_task_lists_ids():
    with pytest.raises(KeyError, match="barc_bench/Car-v0"):
        load_spec("Boat")
