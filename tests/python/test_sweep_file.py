"""Sweep files and their plans (no cluster): every mistake named by key, plans reproducible from
the file, draws inside their distributions, sampled rates on the plant's step, the override and
scenario texts read back to the same values, and sweeps/rate.toml as the paper's rate study."""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest

from bimanual._core import InvalidArgumentError
from bimanual.sim import run
from bimanual.study import paper, scenario, sweep_file, sweep_plan, sweep_run, toml_text
from bimanual.study.overrides import parse_override
from bimanual.study.paper_record import run_record
from bimanual.study.reader import ScenarioError, tomllib

REPO = Path(__file__).resolve().parents[2]
PLANAR = REPO / "scenarios" / "planar_paper.toml"

HEAD = f'''
name = "t"
scenario = "{PLANAR}"
set = ["controller.type=model_free"]
'''
METRICS = '''
[[metrics]]
name = "e"
key = "run.position_error_max_m"
'''
BASE = HEAD + METRICS


def sweep(extra: str, head: str = HEAD) -> str:
    """A sweep file: the top-level keys, ``extra`` (its own top-level keys first), the metric."""
    return head + extra + METRICS


def write(tmp_path, text: str, name: str = "s.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_a_grid_and_random_axes_plan_every_combination_reproducibly(tmp_path):
    p = write(tmp_path, sweep('''
runs = 4
seed = 7
seed_keys = ["plant.seed"]
[[axes]]
key = "controller.kp"
values = [100.0, 200.0]
[[axes]]
key = "controller.kd"
range = [10.0, 30.0, 3]
[[axes]]
key = "controller.model_free.mass"
uniform = [0.5, 1.5]
[[axes]]
key = "controller.object_com_error"
ball = 0.05
size = 3
'''))
    s = sweep_file.read_sweep(p)
    tasks = sweep_plan.plan(s)
    assert len(tasks) == 2 * 3 * 4
    assert len({t.run_id for t in tasks}) == len(tasks) and len({t.seed for t in tasks}) == len(tasks)
    again = sweep_plan.plan(sweep_file.read_sweep(p))
    assert [t.digest for t in tasks] == [t.digest for t in again], "a plan follows from its file"
    pairs = {(t.axes["controller.kp"], t.axes["controller.kd"]) for t in tasks}
    assert pairs == {(a, b) for a in (100.0, 200.0) for b in (10.0, 20.0, 30.0)}
    for t in tasks:
        assert 0.5 <= t.axes["controller.model_free.mass"] <= 1.5
        assert np.linalg.norm(t.axes["controller.object_com_error"]) <= 0.05
        assert f"plant.seed={t.seed}" in t.overrides
        assert t.seed == sweep_plan.run_seed(7, 0, t.index)
    other = sweep_plan.plan(sweep_file.read_sweep(write(tmp_path, p.read_text().replace(
        "seed = 7", "seed = 8"), "s8.toml")))
    assert [t.axes for t in other] != [t.axes for t in tasks], "another seed, other draws"


def test_each_draw_follows_from_its_seed_alone(tmp_path):
    """The draws of run i do not depend on the runs before it: a run is reproducible from its task."""
    text = HEAD + '''
runs = {n}
[[axes]]
key = "controller.model_free.mass"
loguniform = [0.1, 10.0]
''' + METRICS
    a = sweep_plan.plan(sweep_file.read_sweep(write(tmp_path, text.format(n=3), "a.toml")))
    b = sweep_plan.plan(sweep_file.read_sweep(write(tmp_path, text.format(n=9), "b.toml")))
    assert [t.axes for t in a] == [t.axes for t in b[:3]]


def test_sampled_rates_keep_the_plant_step_dividing_the_control_period(tmp_path):
    s = sweep_file.read_sweep(write(tmp_path, sweep('''
runs = 40
[[axes]]
key = "controller.rate_hz"
uniform = [150.0, 1100.0]
''')))
    step = 2.5e-4  # planar_paper.toml's
    for t in sweep_plan.plan(s):
        rate = t.axes["controller.rate_hz"]
        n = 1.0 / (rate * step)
        assert abs(n - round(n)) < 1e-9 and round(n) >= 1
        assert f"controller.rate_hz={toml_text.value(rate)}" in t.overrides
        scenario.build(scenario.read_scenario(t.doc, t.scenario, t.overrides))  # accepted
    assert sweep_plan.snap_rate(333.0, 5e-4) == pytest.approx(1 / (6 * 5e-4))
    assert sweep_plan.snap_rate(5000.0, 5e-4) == pytest.approx(2000.0)


def test_a_choice_of_tables_sets_several_keys_and_names_itself(tmp_path):
    s = sweep_file.read_sweep(write(tmp_path, sweep(head=HEAD.replace(
        'set = ["controller.type=model_free"]', ""), extra='''
runs = 6
[[axes]]
label = "controller"
choice = [{controller = {type = "full_model", cost = "contact_force"}},
          {controller.type = "model_free", controller.model_free.delay_steps = 2}]
labels = ["full, force", "model-free L=2"]
''')))
    tasks = sweep_plan.plan(s)
    seen = {t.axes["controller"] for t in tasks}
    assert seen <= {"full, force", "model-free L=2"}
    for t in tasks:
        if t.axes["controller"] == "model-free L=2":
            assert 'controller.type="model_free"' in t.overrides
            assert "controller.model_free.delay_steps=2" in t.overrides
        else:
            assert 'controller.cost="contact_force"' in t.overrides


@pytest.mark.parametrize("extra, names", [
    ('[[axes]]\nkey = "controller.kp"\n', ("axes", "exactly one")),
    ('[[axes]]\nkey = "controller.kp"\nvalues = [1.0]\nuniform = [1.0, 2.0]\n', ("axes", "exactly one")),
    ('[[axes]]\nkey = "controller.kp"\nrange = [1.0, 2.0, 0.5]\n', ("range", "count")),
    ('[[axes]]\nkey = "controller.kp"\nuniform = [2.0, 1.0]\n', ("uniform", "low < high")),
    ('[[axes]]\nkey = "controller.kp"\nloguniform = [0.0, 1.0]\n', ("loguniform", "> 0")),
    ('[[axes]]\nkey = "controller.kp"\nnormal = [1.0, 0.0]\n', ("normal", "std")),
    ('[[axes]]\nkey = "controller.kp"\nvalues = [1.0, 2.0]\nlabels = ["a"]\n', ("labels", "2 labels")),
    ('[[axes]]\nvalues = [1.0]\n', ("key", "missing")),
    ('[[axes]]\nchoice = [{controller.kp = 1.0}]\n', ("label", "missing")),
    ('[[axes]]\nkey = "controller..kp"\nvalues = [1.0]\n', ("key",)),
    ('[[axes]]\nkey = "controller.kp"\nvalues = []\n', ("values", "non-empty")),
    ('[[axes]]\nkey = "controller.kp"\nvalues = [1.0]\n[[axes]]\nkey = "controller.kp"\nvalues = [2.0]\n',
     ("axes", "distinct")),
    ('[[axes]]\nkey = "controller.no_such_key"\nvalues = [1.0]\n', ("no_such_key",)),
    ('[[axes]]\nkey = "controller.kp"\nvalues = ["stiff"]\n', ("kp",)),
    ('bogus = 1\n', ("bogus", "unknown key")),
    ('runs = 0\n', ("runs",)),
    ('timeout_s = 0\n', ("timeout_s",)),
    ('[[success]]\nmetric = "nope"\nmax = 1.0\n', ("success", "nope")),
    ('[[success]]\nmetric = "e"\n', ("success", "max or min")),
    ('[report]\nworst_by = "nope"\n', ("worst_by",)),
    ('[[groups]]\nname = "a"\n[[groups]]\nname = "a"\n', ("groups", "distinct")),
    ('runs = 100000\n[[axes]]\nkey = "controller.kp"\nrange = [1.0, 2.0, 10]\n', ("at most",)),
])
def test_every_mistake_in_a_sweep_file_is_named(tmp_path, extra, names):
    p = write(tmp_path, sweep(extra))
    with pytest.raises(ScenarioError) as e:
        sweep_file.read_sweep(p)
    message = str(e.value)
    assert str(p) in message
    for n in names:
        assert n in message, message


def test_the_files_themselves_are_named(tmp_path):
    with pytest.raises(ScenarioError, match="does not exist; expected a sweep file"):
        sweep_file.read_sweep(tmp_path / "missing.toml")
    with pytest.raises(ScenarioError, match="metrics"):
        sweep_file.read_sweep(write(tmp_path, f'scenario = "{PLANAR}"\n'))
    with pytest.raises(ScenarioError, match="scenario"):
        sweep_file.read_sweep(write(tmp_path, BASE.replace(f'scenario = "{PLANAR}"', ""), "n.toml"))
    with pytest.raises(ScenarioError, match="nothere.toml"):
        sweep_file.read_sweep(write(tmp_path, BASE.replace(str(PLANAR), "nothere.toml"), "m.toml"))


@pytest.mark.parametrize("value", [0.1, 1e-300, 1.5e300, float("inf"), -float("inf"), 3, True, False,
                                   "mujoco", 'a "quoted" \\ word', [1.0, 2.5], [[1, 2], [3]],
                                   {"a": 1.0, "b": "x"}])
def test_an_override_text_reads_back_to_its_value(value):
    names, parsed = parse_override(f"plant.x={toml_text.value(value)}")
    assert names == ("plant", "x") and parsed == value and type(parsed) is type(value)


@pytest.mark.parametrize("name", sorted(p.name for p in (REPO / "scenarios").glob("*.toml")))
def test_a_scenario_document_written_as_toml_reads_back_equal(name):
    doc = tomllib.loads((REPO / "scenarios" / name).read_text())
    assert tomllib.loads(toml_text.document(doc)) == doc


def test_a_worst_case_file_is_the_run_it_came_from(tmp_path):
    s = sweep_file.read_sweep(REPO / "sweeps" / "robustness.toml")
    task = sweep_plan.plan(s)[503]
    path = sweep_run.write_scenario(task, tmp_path / "w.toml", "w")
    written = scenario.load_scenario(path)
    direct = scenario.read_scenario(task.doc, task.scenario, task.overrides)
    assert written.run.horizon_s == task.horizon_s
    for part in ("robot", "object", "grasp", "trajectory", "controller", "plant", "sensors",
                 "monitor", "identification"):
        assert getattr(written, part) == getattr(direct, part), part


def test_metric_values_from_a_summary():
    m = lambda key, **kw: sweep_file.MetricSpec(name="m", key=key, **kw)  # noqa: E731
    summary = {"run": {"a": [1.0, -3.0, 2.0], "b": True, "c": {"d": 4.0}, "e": None, "s": "x"}}
    assert sweep_run.metric_value(summary, m("run.a.1")) == -3.0
    assert sweep_run.metric_value(summary, m("run.a", reduce="abs_max")) == 3.0
    assert sweep_run.metric_value(summary, m("run.a", reduce="norm")) == pytest.approx(math.sqrt(14))
    assert sweep_run.metric_value(summary, m("run.a")) is None, "a list needs a reduction"
    assert sweep_run.metric_value(summary, m("run.b")) == 1.0
    assert sweep_run.metric_value(summary, m("run.c.d", scale=1000.0)) == 4000.0
    for key in ("run.e", "run.s", "run.zz", "run.a.7", "run.c"):
        assert sweep_run.metric_value(summary, m(key)) is None, key


def test_the_rate_sweep_is_the_reproduction_rate_study():
    """sweeps/rate.toml: the rates of `bimanual reproduce`'s sweep, each run the study's
    model-free run (settings equal; numbers equal over a short horizon)."""
    s = sweep_file.read_sweep(REPO / "sweeps" / "rate.toml")
    tasks = sweep_plan.plan(s)
    settings = paper.variant_settings("paper")
    assert [t.axes["control rate [Hz]"] for t in tasks] == list(settings.sweep_rates_hz)
    for t in tasks:
        setup = scenario.build(scenario.read_scenario(t.doc, t.scenario, t.overrides))
        study = paper.setup_of(settings, paper.PlannedRun(
            "model_free", t.axes["control rate [Hz]"], settings.tde_acceleration,
            settings.model_free_initial_estimate))
        assert setup.controller == study.controller and setup.plant == study.plant
        assert setup.horizon_s == study.horizon_s
    from bimanual.study.sweep_child import run_scenario

    t = tasks[-2]  # 1 kHz
    out = run_scenario({**t.as_dict(), "horizon_s": 0.3})
    log = run(paper.setup_of(settings, paper.PlannedRun("model_free", 1000.0, settings.tde_acceleration,
                                                         settings.model_free_initial_estimate)),
              horizon_s=0.3)
    rec = run_record(log, settings.force_sampling)
    metric = s.spec.metrics[0]
    assert sweep_run.metric_value(out, metric) == rec["force_prediction_error_max_pct"][1]
    assert out["run"]["force_prediction_error_pct"][:3] == rec["force_prediction_error_pct"]


def test_a_run_that_cannot_be_built_is_invalid_not_an_exception():
    from bimanual.study.sweep_child import execute

    s = sweep_file.read_sweep(REPO / "sweeps" / "rate.toml")
    t = sweep_plan.plan(s)[0].as_dict()
    t["overrides"] = t["overrides"] + ["controller.rate_hz=-5.0"]
    rec = execute(t)
    assert rec["status"] == "invalid" and "rate_hz" in rec["error"]
    t["entry"] = "no_such_module:f"
    rec = execute(t)
    assert rec["status"] == "failed" and "no_such_module" in rec["error"]


def test_an_invalid_plan_limit_is_refused(tmp_path):
    with pytest.raises(InvalidArgumentError):
        sweep_file.read_sweep(write(tmp_path, sweep("horizon_s = -1.0\n")))


def test_the_busy_time_is_the_union_of_the_runs_intervals():
    rows = [{"finished_at": 10.0, "wall_time_s": 4.0}, {"finished_at": 12.0, "wall_time_s": 5.0},
            {"finished_at": 11.0, "wall_time_s": 1.0},  # inside the others
            {"finished_at": 100.0, "wall_time_s": 3.0},  # after a pause (a resumed sweep)
            {"finished_at": None, "wall_time_s": 3.0}]
    assert sweep_run.busy_time(rows) == pytest.approx((12.0 - 6.0) + 3.0)


# --- generated sweep files: any key of any table set to any TOML value ----------------------------
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

_SCALARS = st.one_of(st.booleans(), st.integers(-10 ** 20, 10 ** 20),
                     st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12))
_VALUES = st.recursive(_SCALARS, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.sampled_from(["a", "key", "values"]), inner,
                                                 max_size=3)), max_leaves=8)
_TABLES = [(), ("axes", 0), ("metrics", 0), ("report",), ("success", 0)]
_NAMES = ["name", "scenario", "set", "runs", "seed", "seed_keys", "horizon_s", "timeout_s",
          "memory_gb", "key", "label", "values", "range", "logrange", "uniform", "normal",
          "loguniform", "ball", "size", "labels", "choice", "reduce", "scale", "unit", "metric",
          "max", "min", "map", "worst_by", "worst", "bins", "groups", "axes", "metrics", "bogus"]


@settings(max_examples=int(os.environ.get("BIMANUAL_SWEEP_EXAMPLES", 150)), deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(table=st.sampled_from(_TABLES), name=st.sampled_from(_NAMES), value=_VALUES)
def test_a_generated_sweep_file_is_read_or_refused_by_name(tmp_path_factory, table, name, value):
    doc = tomllib.loads((REPO / "sweeps" / "rate.toml").read_text())
    doc["scenario"] = str(PLANAR)
    doc["success"] = [{"metric": "force error max, y", "max": 50.0}]
    node = doc
    for part in table:
        node = node[part]
    node[name] = value
    path = tmp_path_factory.mktemp("gen") / "gen.toml"
    path.write_text(toml_text.document(doc))
    try:
        s = sweep_file.read_sweep(path)
    except ScenarioError as e:
        assert str(path) in str(e) or str(PLANAR) in str(e), str(e)
        return
    tasks = sweep_plan.plan(s)
    assert 1 <= len(tasks) <= sweep_file.MAX_RUNS
    assert len({t.run_id for t in tasks}) == len(tasks)


def _fake_rows(tasks, value):
    """Rows as gather makes them, with a metric computed from the axes (no run)."""
    rows = []
    for t in tasks:
        row = {"run_id": t.run_id, "group": t.group, "status": "ok", "error": "", "seed": t.seed}
        row.update(sweep_run._axis_columns(t.axes))
        row["metric:e"] = value(t.axes)
        row["success"] = row["metric:e"] < 1.0
        rows.append(row)
    return rows


def test_the_figures_of_a_grid_and_of_a_random_sweep(tmp_path):
    from bimanual.report import sweep_figures, sweep_report

    grid = sweep_file.read_sweep(write(tmp_path, sweep('''
[[axes]]
key = "controller.kp"
values = [100.0, 200.0, 300.0]
[[axes]]
key = "controller.kd"
values = [10.0, 20.0]
'''), "grid.toml"))
    tasks = sweep_plan.plan(grid)
    rows = _fake_rows(tasks, lambda a: a["controller.kp"] / a["controller.kd"])
    out = tmp_path / "grid"
    out.mkdir()
    figs = sweep_figures.write_figures(grid, rows, out)
    assert figs["metrics"] == ["heat_maps.png"] and (out / "heat_maps.png").stat().st_size > 0
    summary = sweep_report.write_all(grid, rows, len(tasks), {"ran": 6}, out, {}, figs)
    assert [r["controller.kp"] for r in summary["grid"]] == [100.0, 100.0, 200.0, 200.0, 300.0, 300.0]
    assert "heat_maps.png" in (out / "report.md").read_text()

    rand = sweep_file.read_sweep(write(tmp_path, sweep('''
runs = 60
[[axes]]
key = "controller.kp"
uniform = [100.0, 300.0]
[[axes]]
key = "controller.model_free.mass"
loguniform = [0.1, 10.0]
[[axes]]
label = "delay"
choice = [{controller.model_free.delay_steps = 1}, {controller.model_free.delay_steps = 2}]
[[success]]
metric = "e"
max = 1.0
''') + '[report]\nmap = ["controller.kp", "controller.model_free.mass"]\n', "random.toml"))
    tasks = sweep_plan.plan(rand)
    rows = _fake_rows(tasks, lambda a: a["controller.model_free.mass"] / 5.0)
    rows[0]["status"], rows[0]["metric:e"], rows[0]["success"] = "diverged", None, False
    out = tmp_path / "random"
    out.mkdir()
    figs = sweep_figures.write_figures(rand, rows, out)
    assert figs["metrics"] == ["metric_1.png"] and figs["success_map"] == "success_map.png"
    summary = sweep_report.write_all(rand, rows, len(tasks), {"ran": 60}, out, {}, figs)
    ok = [r for r in rows if r["status"] == "ok"]
    assert summary["success"]["succeeded"] == sum(r["metric:e"] < 1.0 for r in ok)
    assert summary["worst"][0]["metrics"]["e"] == max(r["metric:e"] for r in ok)
    assert summary["failures"][0]["run_id"] == rows[0]["run_id"]
    assert "grid" not in summary


def test_a_campaign_divergence_names_the_rough_mass_and_a_lighter_one_holds(tmp_path, capsys):
    """Run baxter-00050 of sweeps/robustness.toml (model-free, a 0.22 kg box, the rough model's
    1 kg): it diverges, and the hint names the rough mass; with 0.5 kg it holds."""
    from bimanual import cli

    s = sweep_file.read_sweep(REPO / "sweeps" / "robustness.toml")
    task = next(t for t in sweep_plan.plan(s) if t.run_id == "baxter-00050")
    assert task.axes["controller"] == "model-free" and task.axes["object mass [kg]"] < 0.25
    path = sweep_run.write_scenario(task, tmp_path / "run.toml", "run")
    argv = ["simulate", str(path), "--no-study", "--no-video", "--horizon", "0.3"]
    assert cli.main(argv + ["--out", str(tmp_path / "a")]) == 1
    err = capsys.readouterr().err
    assert "diverged" in err and "rough object mass" in err and "mass = 1 kg" in err
    assert cli.main(argv + ["--out", str(tmp_path / "b"), "--set",
                            "controller.model_free.mass=0.5"]) == 0
