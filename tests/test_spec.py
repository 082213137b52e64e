"""Task spec loading and validation: errors name the file and the bad key."""

import pytest

import barc_bench.spec as spec_module
from barc_bench.spec import SpecError, data_dir, load_spec, load_spec_file


def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


def _specs_in(monkeypatch, folder):
    """``all_specs`` read from ``folder`` instead of ``tasks/`` (the uncached body: the real cache is untouched)."""
    monkeypatch.setattr(spec_module, "data_dir", lambda name: folder if name == "tasks" else data_dir(name))
    return spec_module._specs_in.__wrapped__((folder,))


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


@pytest.mark.parametrize(
    "override, message",
    [
        ('[task]\nname = ""\n', "task.name' must be a CamelCase identifier"),
        ('[task]\nname = "../../evil"\n', "task.name' must be a CamelCase identifier"),
        ("[task]\nname = 'Bad'\nversion = -1\n", "task.version' must be a non-negative integer"),
        ("[task]\nname = 'Bad'\n[protocol]\nmetric = \"bogus\"\n", "protocol.metric' must be one of"),
        ("[task]\nname = 'Bad'\n[ppo]\ngamma = 5.0\n", r"ppo.gamma' must be in \(0, 1\]"),
        ("[task]\nname = 'Bad'\n[goal]\npos_tol = 1e6\n", "exceeds the arena's half width"),
        ("[task]\nname = 'Bad'\n[goal]\nv_tol = -0.1\n", "goal.v_tol' must be"),
        ("[task]\nname = 'Bad'\n[test_starts]\ncount = 100_000_000\n", "test_starts.count' = 100000000 exceeds"),
        ("[task]\nname = 'Bad'\n[curriculum]\nhorizon = 1e9\n", r"curriculum.horizon' must be in \(0, 10.0\]"),
        ("[task]\nname = 'Bad'\n[curriculum.grid]\nx_theta = [50000, 40000]\n", "2,000,000,000 nodes"),
    ],
)
def test_nonsense_and_oversized_specs_are_refused_before_anything_runs(tmp_path, override, message):
    """A spec that would load and run but mean nonsense, or exhaust memory or time, fails with one line."""
    _write(tmp_path, "car.toml", (data_dir("tasks") / "car.toml").read_text())
    bad = _write(tmp_path, "bad.toml", 'extends = "car.toml"\n' + override)
    with pytest.raises(SpecError, match=message):
        load_spec_file(bad)


def test_a_quad_control_cost_must_not_be_negative(tmp_path):
    _write(tmp_path, "planar_quad.toml", (data_dir("tasks") / "planar_quad.toml").read_text())
    bad = _write(
        tmp_path, "bad.toml", 'extends = "planar_quad.toml"\n[task]\nname = "Bad"\n[reward]\ncontrol_cost = -1.0\n'
    )
    with pytest.raises(SpecError, match="reward.control_cost' must be non-negative"):
        load_spec_file(bad)


def test_suite_task_names_are_unique(tmp_path, monkeypatch):
    tasks = data_dir("tasks")
    _write(tmp_path, "car.toml", (tasks / "car.toml").read_text())
    _write(tmp_path, "shadow.toml", 'extends = "car.toml"\n[task]\nname = "Shadow"\n')  # inherits suite_task
    with pytest.raises(SpecError, match="suite task car/nominal is also car.toml's"):
        _specs_in(monkeypatch, tmp_path)


def test_paper_table_is_not_inherited():
    """[paper] is what the paper reports for the file's own task: a variant states its own or has none."""
    assert load_spec("Car")["paper"]["metric"] == "success"
    assert load_spec("CarControlNoise").get("paper") is None  # extends car.toml, not in the paper
    assert load_spec("PlanarQuadDense").get("paper") is None
    assert load_spec("CarOversteer")["paper"]["same_as"] == "CarControlBias"


_PAPER = '[paper]\nreference = "Sec. V-A"\nmetric = "success"\n[paper.methods]\nbarc = "> 0.95"\n'


@pytest.mark.parametrize(
    "table, message",
    [
        (_PAPER.replace('metric = "success"', 'metric = "speed"'), "paper.metric' must be one of"),
        (_PAPER.replace('reference = "Sec. V-A"\n', ""), "missing key 'paper.reference'"),
        (_PAPER.replace("metric", 'figure = "Fig. 1"\nmetric'), "unknown key 'paper.figure'"),
        (_PAPER.replace("barc =", '"Bad Name" ='), "paper.methods.Bad Name' is not a method name"),
        (_PAPER.replace('"> 0.95"', '""'), "paper.methods.barc' must be a statement"),
        (_PAPER.replace('"> 0.95"', '"a | b"'), "without '|'"),
        (_PAPER.replace('"> 0.95"', "0.95"), "paper.methods.barc' must be a statement"),
        ('[paper]\nsame_as = "Car"\nmetric = "success"\n', "unknown key 'paper.metric' with 'paper.same_as'"),
        ('[paper]\nsame_as = "car"\n', "paper.same_as' must be a task name"),
        ('[paper]\nreference = "x"\nmetric = "success"\nmethods = {}\n', r"\[paper.methods\] needs at least one"),
    ],
)
def test_bad_paper_tables_fail_in_the_loader(tmp_path, table, message):
    _write(tmp_path, "car.toml", (data_dir("tasks") / "car.toml").read_text())
    bad = _write(tmp_path, "bad.toml", 'extends = "car.toml"\n[task]\nname = "Bad"\n' + table)
    with pytest.raises(SpecError, match="bad.toml: .*" + message):
        load_spec_file(bad)


def test_paper_same_as_must_name_a_task_with_its_own_statements(tmp_path, monkeypatch):
    from barc_bench.spec import paper_claims

    tasks = data_dir("tasks")
    _write(tmp_path, "car.toml", (tasks / "car.toml").read_text())
    _write(tmp_path, "v.toml", 'extends = "car.toml"\n[task]\nname = "V"\nsuite_task = "v"\n[paper]\nsame_as = "Car"\n')
    specs = _specs_in(monkeypatch, tmp_path)
    assert paper_claims(specs["V"])["methods"] == specs["Car"]["paper"]["methods"]
    _write(tmp_path, "w.toml", 'extends = "car.toml"\n[task]\nname = "W"\nsuite_task = "w"\n[paper]\nsame_as = "V"\n')
    with pytest.raises(SpecError, match=r"w\.toml: key 'paper.same_as' = 'V' must name a task whose \[paper\]"):
        _specs_in(monkeypatch, tmp_path)
