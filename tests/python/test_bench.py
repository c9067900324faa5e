"""`bimanual bench` (issue 5) in its fast mode: every method runs, every tau that is compared agrees
with the analytic controller's, the JSON keeps its schema, the README section is generated from
it. Speed is not tested (a shared CI machine cannot promise it).

The end-to-end test runs the C++ benchmark binary that is installed with the package
(bimanual/bin/bimanual_bench); without it, the C++ rows are skipped and the test checks why."""

from __future__ import annotations

import json
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest

import bimanual

from bimanual import Controller
from bimanual.bench import methods, output, runner, workloads
from bimanual.bench.rows import tau_check

#: Keys every row carries (issue 5's schema); more may be added, none renamed.
ROW_KEYS = {"robot", "n", "k", "method", "cost", "median_us", "p10_us", "p90_us", "solve_us",
            "allocations_per_step", "tau_agrees", "ratio_to_bimanual_cpp"}
MACHINE_KEYS = {"cpu", "cores", "os"}
VERSION_KEYS = {"bimanual", "pin", "proxsuite", "numpy", "compiler"}


@pytest.fixture(scope="module")
def planar_workload():
    return workloads.make_workload("planar", 12)


def test_states_are_distinct_and_constraint_consistent(planar_workload):
    w = planar_workload
    assert len(w.states) == 12
    assert w.closure_error < 1e-10, "Gauss-Newton keeps the chain closed"
    assert w.constraint_velocity_error < 1e-10, "v lies in the null space of J_g"
    ctrl = Controller(w.system)
    qs = np.array([s.q for s in w.states])
    assert np.min(np.linalg.norm(np.diff(qs, axis=0), axis=1)) > 1e-5, "a motion, not one state"
    for s in w.states:
        ctrl.compute_terms(s.q, s.v)
        t = ctrl.terms()
        assert max(t["closure_position_error"], t["closure_orientation_error"]) < 1e-10
        assert np.max(np.abs(t["J_g"] @ s.v)) < 1e-10


@pytest.mark.parametrize("name", ["planar", "baxter", "talos", "spatial_chain_6"])
def test_python_qp_rows_hold_at_the_controllers_solution(name):
    """The Python QP rows assemble the QP from the library's terms: its a = a_des rows carry the
    controller's eq. (21), and its dynamics and object rows hold at the controller's (a_des, tau,
    lambda), whose tau the QP's optimum must then reproduce."""
    w = workloads.make_workload(name, 3)
    ctrl = Controller(w.system, kp=workloads.KP, kd=workloads.KD)
    qp = methods.PythonQp(w, "torque")
    for i, s in enumerate(w.states):
        tau = ctrl.step(s.q, s.v, w.pose_argument(s), s.v_des, s.vdot_des)
        qp.assemble(i, s)
        a_des = qp.b[w.n + w.k:]
        np.testing.assert_allclose(a_des, ctrl.a_des, atol=1e-8, err_msg="a_des, eq. (21)")
        x = np.concatenate([ctrl.a_des, tau, ctrl.lambda_c])
        residual = qp.A @ x - qp.b
        assert np.max(np.abs(residual)) < 1e-8, f"dynamics and object rows: {residual}"


def test_talos_workload_sizes():
    s = workloads.talos_box_system()
    assert (s.nv, s.k) == (16, 6)
    assert s.frame_a == "gripper_right_base_link" and s.frame_b == "gripper_left_base_link"


def test_python_rows_run_and_agree():
    doc = output.json_safe(runner.run_benchmark(robots=("planar", "baxter"), n_states=6,
                                                repeats=1, scaling=False, use_cpp=False))
    rows = doc["rows"]
    assert MACHINE_KEYS <= set(doc["machine"]) and {"bimanual", "pin", "numpy"} <= set(doc["versions"])
    timed = {(r["robot"], r["method"], r["cost"]) for r in rows}
    for robot in ("planar", "baxter"):
        for cost in ("torque", "contact_force"):
            assert (robot, "bimanual_python", cost) in timed
            assert (robot, "proxsuite_python", cost) in timed
        assert (robot, "tsid_python", None) in timed  # measured, or skipped with a reason
    for r in rows:
        assert ROW_KEYS <= set(r), f"row keys: {sorted(set(r))}"
        if r.get("skipped"):
            assert isinstance(r["skipped"], str) and r["skipped"]
            continue
        assert 0 < r["p10_us"] <= r["median_us"] <= r["p90_us"]
        if r["method"] in ("bimanual_python", "proxsuite_python"):
            assert r["tau_agrees"] is True, r
    assert any(s["method"] == "*_cpp" for s in doc["skipped"]), "C++ rows off: said so"
    text = output.format_table(doc)
    assert "bimanual_python" in text and "machine:" in text and "versions:" in text


def test_tau_check_tolerance():
    ref = np.array([[10.0, -20.0], [0.1, 0.2]])
    assert tau_check(ref + 5e-7, ref)[0] is True
    assert tau_check(ref + [[1e-5, 0], [0, 0]], ref)[0] is True  # 1e-5 / 20: scaled
    assert tau_check(ref + [[0, 0], [2e-6, 0]], ref)[0] is False  # scale max(1, 0.2) = 1
    assert tau_check(ref * np.nan, ref)[0] is False
    assert tau_check(None, ref) == (None, None)


def _sample_doc():
    row = dict(robot="planar", n=6, k=3, method="bimanual_cpp", cost="torque", median_us=4.0,
               p10_us=3.9, p90_us=4.2, solve_us=2.5, allocations_per_step=0.0, tau_agrees=True,
               ratio_to_bimanual_cpp=1.0, solve_ratio_to_bimanual_cpp=1.0)
    qp = dict(row, method="proxsuite_cpp", median_us=16.0, solve_us=14.0,
              allocations_per_step=4.0, ratio_to_bimanual_cpp=4.0, solve_ratio_to_bimanual_cpp=5.6)
    tsid = dict(row, method="tsid_python", cost=None, skipped="TSID is not configured")
    return {"machine": {"cpu": "Test CPU", "cores": 2, "os": "Linux", "python": "3.11"},
            "versions": {"bimanual": "0.1.0", "pin": "4.1.0", "compiler": "GNU 12"},
            "rows": [row, qp, tsid], "scaling": [], "skipped": []}


def test_readme_section_between_markers(tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text(f"# title\n\nbefore\n{output.BEGIN_MARKER}\nold table\n{output.END_MARKER}\nafter\n")
    output.update_readme(readme, _sample_doc())
    text = readme.read_text()
    assert "old table" not in text
    assert text.startswith("# title\n\nbefore\n" + output.BEGIN_MARKER)
    assert text.endswith(output.END_MARKER + "\nafter\n")
    assert "Test CPU" in text and "pin 4.1.0" in text
    assert "| planar (n=6, k=3) | **bimanual, C++** (k × k route) | 4.0 |" in text
    assert "16.0 (4.00x)" in text
    assert "TSID: not measured (TSID is not configured)" in text
    readme.write_text("no markers here\n")
    with pytest.raises(ValueError, match="bench:begin"):
        output.update_readme(readme, _sample_doc())


def test_update_readme_script(tmp_path):
    from pathlib import Path

    script = Path(__file__).resolve().parents[2] / "scripts" / "update_readme_bench.py"
    if not script.is_file():
        pytest.skip("scripts/ is not part of an installed package")
    doc_path = tmp_path / "bench.json"
    doc_path.write_text(json.dumps(_sample_doc()))
    readme = tmp_path / "README.md"
    readme.write_text(f"{output.BEGIN_MARKER}\n{output.END_MARKER}\n")
    proc = subprocess.run([sys.executable, str(script), str(doc_path), "--readme", str(readme)],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert "**bimanual, C++**" in readme.read_text()


def test_bench_fast_end_to_end(tmp_path):
    """`python -m bimanual.bench --fast --json FILE`: exit code 0 (every compared tau agrees), the
    JSON holds every row; with the C++ binary installed with the package, the C++ rows are there
    and ours allocates nothing."""
    out = tmp_path / "bench.json"
    proc = subprocess.run(
        [sys.executable, "-m", "bimanual.bench", "--fast", "--json", str(out),
         "--plot", str(tmp_path / "bench_scaling.png")],
        capture_output=True, text=True, timeout=1800)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    doc = json.loads(out.read_text())
    assert MACHINE_KEYS <= set(doc["machine"]) and VERSION_KEYS <= set(doc["versions"])
    assert "machine:" in proc.stdout and "versions:" in proc.stdout
    rows = doc["rows"]
    assert {r["robot"] for r in rows} == {"planar", "baxter", "talos", "talos_standing",
                                          "centauro_standing"}
    for robot in ("talos_standing", "centauro_standing"):  # the floating-base rows
        methods = {r["method"]: r for r in rows if r["robot"] == robot}
        assert {"bimanual_whole_body_python", "proxsuite_whole_body_python",
                "tsid_whole_body_python"} <= set(methods), robot
        qp = methods["proxsuite_whole_body_python"]
        assert qp["tau_agrees"] is True and qp["not_solved"] == 0, qp
        assert methods["bimanual_whole_body_python"]["not_solved"] == 0
    for r in rows:
        assert ROW_KEYS <= set(r)
        assert r.get("skipped") or r["tau_agrees"] in (True, None), r
    cpp = [r for r in rows if r["language"] == "cpp" and not r.get("skipped")]
    if not cpp:
        assert any(s["method"] == "*_cpp" for s in doc["skipped"]), "why no C++ rows"
        return
    ours = [r for r in cpp if r["method"] == "bimanual_cpp"]
    assert len(ours) == 6
    assert all(r["allocations_per_step"] == 0 for r in ours), "a control step allocates nothing"
    whole = [r for r in cpp if r["method"] == "bimanual_whole_body_cpp"]
    assert {r["robot"] for r in whole} == {"talos_standing", "centauro_standing"}
    assert all(r["allocations_per_step"] == 0 and r["not_solved"] == 0 for r in whole), whole
    for method in ("pinocchio_terms_cpp", "kkt_cpp", "kkt_reduced_cpp", "proxsuite_cpp"):
        assert any(r["method"] == method for r in cpp), method
    for r in cpp:
        if r["cost"] is not None:
            assert r["tau_agrees"] is True, r
            assert r["ratio_to_bimanual_cpp"] > 0
    assert doc["scaling"], "the scaling study ran"
    assert (tmp_path / "bench_scaling.png").stat().st_size > 1000


def test_without_the_binary_times_the_python_rows_and_says_why(monkeypatch):
    """Without the benchmark binary (a package installed without it), the bench says to reinstall
    the package and times the Python rows; a --binary that is not there is a bad input."""
    monkeypatch.setattr(runner, "installed_binary", lambda: None)
    doc = output.json_safe(runner.run_benchmark(robots=("planar",), n_states=3, repeats=1))
    reasons = [s["reason"] for s in doc["skipped"] if s["method"] == "*_cpp"]
    assert reasons and "reinstall the package" in reasons[0]
    assert doc["conditions"]["cpp_binary"] is None
    assert any(s["method"] == "scaling" for s in doc["skipped"])
    assert {r["language"] for r in doc["rows"]} == {"python"}
    assert all(r["ratio_to_bimanual_cpp"] is None for r in doc["rows"])
    assert "reinstall the package" in output.format_table(doc)
    with pytest.raises(bimanual.InvalidArgumentError, match="--binary: expected an executable"):
        runner.find_binary("/nonexistent/bimanual_bench")


@pytest.mark.parametrize("argv", [["--repeats", "-1"], ["--states", "0"], ["--repeats", "x"],
                                  ["--binary", "/nonexistent/bimanual_bench", "--fast"],
                                  ["--robots", "planar_chain_0"], ["--robots", ""],
                                  ["--robots", "planar,,baxter"]])
def test_bad_bench_arguments_exit_2(argv, capsys):
    from bimanual.cli import main

    with pytest.raises(SystemExit) as e:  # argparse's own errors exit with 2
        raise SystemExit(main(["bench", "--no-scaling", "--robots", "planar", *argv]))
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert argv[0] in err or "robot" in err


def test_the_installed_package_ships_the_benchmark_binary():
    """`pip install .` builds bimanual/bin/bimanual_bench: `bimanual bench` needs no build."""
    binary = runner.installed_binary()
    if binary is None and Path(runner.__file__).resolve().parents[2].name == "python":
        pytest.skip("run from the source tree without a build's bimanual/bin/")
    assert binary is not None, "bimanual/bin/bimanual_bench is missing from the installed package"
    proc = subprocess.run([str(binary), "--help"], capture_output=True, text=True, timeout=60)
    assert proc.returncode in (0, 1, 2), proc.stderr  # it runs: its libraries are found
    assert "error while loading shared libraries" not in proc.stderr


def test_the_tsid_worker_is_a_plain_script():
    """The TSID worker runs in TSID's environment, where bimanual cannot be imported: a script
    file whose top-level imports are the standard library and numpy (-I: no PYTHONPATH)."""
    import ast

    tree = ast.parse(methods.TSID_WORKER.read_text())
    top = set()
    for node in tree.body:
        if isinstance(node, ast.Import):
            top |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            top.add((node.module or "").split(".")[0])
    assert top <= set(sys.stdlib_module_names) | {"numpy"}, top
    proc = subprocess.run([sys.executable, "-I", str(methods.TSID_WORKER)], capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode != 0 and "usage:" in proc.stderr, proc.stderr


def test_the_bench_arguments_are_parsed_by_the_cli(capsys):
    """`bimanual bench` and `python -m bimanual.bench` share cli.py's parser."""
    from bimanual import cli

    with pytest.raises(SystemExit) as exit_:
        cli.main(["bench", "--help"])
    assert exit_.value.code == 0
    text = capsys.readouterr().out
    for flag in ("--json", "--fast", "--repeats", "--states", "--robots", "--no-scaling", "--plot",
                 "--no-cpp", "--binary", "--jobs", "--tsid-python", "--setup-tsid"):
        assert flag in text, flag
    proc = subprocess.run([sys.executable, "-m", "bimanual.bench", "--help"], capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 0 and "--setup-tsid" in proc.stdout, proc.stderr
