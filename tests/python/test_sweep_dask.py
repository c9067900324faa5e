"""`bimanual sweep` on Dask: a small sweep of short runs on a LocalCluster, through the command
line; resume after the process is killed mid-sweep; runs that raise, crash, hang or return NaN
recorded as such, never dropped; the same sweep on a `dask scheduler` with `dask worker`
processes started here."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import pytest

from bimanual import cli
from bimanual.study import sweep_file, sweep_plan, sweep_run
from bimanual.study.sweep_cluster import ProcessCluster

pyarrow = pytest.importorskip("pyarrow")
import pyarrow.parquet as pq  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
PLANAR = REPO / "scenarios" / "planar_paper.toml"


def small_sweep(tmp_path: Path, n_rates: int = 3, runs: int = 1) -> Path:
    rates = [100.0, 200.0, 400.0, 500.0, 800.0, 1000.0, 2000.0, 250.0][:n_rates]
    p = tmp_path / "small.toml"
    p.write_text(f'''
name = "small"
scenario = "{PLANAR}"
set = ["controller.type=model_free"]
runs = {runs}
[[axes]]
key = "controller.rate_hz"
label = "rate [Hz]"
values = {rates}
[[metrics]]
name = "force error max y"
key = "run.force_prediction_error_max_pct.1"
unit = "%"
[[metrics]]
name = "tracking"
key = "run.position_error_max_m"
scale = 1000.0
unit = "mm"
[[success]]
metric = "tracking"
max = 1.0
''')
    return p


def read_results(out: Path) -> list:
    return pq.read_table(out / "results.parquet").to_pylist()


def test_a_small_sweep_on_a_local_cluster(tmp_path):
    sweep = small_sweep(tmp_path)
    out = tmp_path / "out"
    code = cli.main(["sweep", str(sweep), "--out", str(out), "--short", "--workers", "2",
                     "--no-progress"])
    assert code == 0
    rows = read_results(out)
    assert [r["status"] for r in rows] == ["ok"] * 3
    assert [r["axis:rate [Hz]"] for r in rows] == [100.0, 200.0, 400.0]
    errors = [r["metric:force error max y"] for r in rows]
    assert all(e > 0 for e in errors) and errors[0] > errors[-1], "the error falls with the rate"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["statuses"]["ok"] == 3 and summary["ended_abnormally"] == 0
    assert summary["execution"]["where"].startswith("LocalCluster")
    assert summary["execution"]["workers"] == 2
    assert summary["success"]["runs"] == 3
    report = (out / "report.md").read_text()
    assert "## Worst cases" in report and "metrics.png" in report
    assert (out / "metrics.png").stat().st_size > 0
    # each worst case is a scenario file that `bimanual simulate` runs as the sweep did
    worst = summary["worst"][0]
    file = worst["scenario_file"]
    assert worst["command"] == f"bimanual simulate {file} --short"
    sim = tmp_path / "sim"
    assert cli.main(["simulate", file, "--short", "--no-video", "--no-study", "--out", str(sim)]) == 0
    again = json.loads((sim / "summary.json").read_text())["run"]
    assert again["force_prediction_error_max_pct"][1] == worst["metrics"]["force error max y"]
    # a second run into the same folder without --resume is refused, with --resume nothing reruns
    assert cli.main(["sweep", str(sweep), "--out", str(out), "--short", "--no-progress"]) == 2
    mtimes = {p.name: p.stat().st_mtime_ns for p in (out / "runs").glob("*.parquet")}
    assert cli.main(["sweep", str(sweep), "--out", str(out), "--short", "--no-progress",
                     "--resume"]) == 0
    assert mtimes == {p.name: p.stat().st_mtime_ns for p in (out / "runs").glob("*.parquet")}
    assert json.loads((out / "summary.json").read_text())["execution"]["ran"] == 0


def _fault_tasks(tmp_path, monkeypatch):
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(
        [str(HERE), *filter(None, [os.environ.get("PYTHONPATH")])]))
    sweep = sweep_file.read_sweep(small_sweep(tmp_path, n_rates=6))
    tasks = sweep_plan.plan(sweep, short=True)
    entries = ["sweep_faults:raises", "sweep_faults:segfaults", "sweep_faults:hangs",
               "sweep_faults:returns_nan", "sweep_faults:exhausts_memory", None]
    out = []
    for t, entry in zip(tasks, entries):
        t = replace(t, timeout_s=6.0 if entry == "sweep_faults:hangs" else 120.0, memory_gb=1.0)
        out.append(replace(t, entry=entry) if entry else t)
    return sweep, out


def test_runs_that_raise_crash_hang_or_return_nan_are_recorded(tmp_path, monkeypatch):
    sweep, tasks = _fault_tasks(tmp_path, monkeypatch)
    out = tmp_path / "out"
    t0 = time.monotonic()
    stats = sweep_run.run_sweep(sweep, tasks, out, workers=2)
    assert time.monotonic() - t0 < 100, "the hung run is stopped at its time limit"
    assert stats["ran"] == len(tasks)
    rows = {r["run_id"]: r for r in sweep_run.gather(sweep, tasks, out)}
    status = [rows[t.run_id]["status"] for t in tasks]
    assert status == ["failed", "crashed", "timeout", "nan", "failed", "ok"]
    errors = [rows[t.run_id]["error"] for t in tasks]
    assert "RuntimeError: a run that raises" in errors[0] and "sweep_faults.py" in errors[0]
    assert "SIGSEGV" in errors[1]
    assert "timeout_s = 6" in errors[2]
    assert "position_error_max_m" in errors[3]
    assert "MemoryError" in errors[4] and "memory_gb" in errors[4]
    assert not any(rows[t.run_id]["success"] for t in tasks[:5])


def _wait_for(predicate, timeout_s: float, what: str):
    t0 = time.monotonic()
    while not predicate():
        if time.monotonic() - t0 > timeout_s:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.2)


def test_a_sweep_killed_midway_resumes_where_it_stopped(tmp_path):
    sweep = small_sweep(tmp_path, n_rates=5, runs=2)  # 10 runs
    out = tmp_path / "out"
    argv = [sys.executable, "-m", "bimanual", "sweep", str(sweep), "--out", str(out), "--short",
            "--workers", "2", "--no-progress"]
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    try:
        _wait_for(lambda: len(list((out / "runs").glob("*.parquet"))) >= 2
                  if (out / "runs").is_dir() else False, 240, "two runs")
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the whole sweep: client, scheduler, workers
        proc.wait()
    before = {p.name: p.stat().st_mtime_ns for p in (out / "runs").glob("*.parquet")}
    assert 2 <= len(before) < 10
    assert not (out / "results.parquet").exists()
    result = subprocess.run(argv + ["--resume"], capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr[-2000:]
    after = {p.name: p.stat().st_mtime_ns for p in (out / "runs").glob("*.parquet")}
    assert len(after) == 10 and all(after[k] == v for k, v in before.items()), \
        "the runs done before the kill are kept, not rerun"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["recorded"] == 10 and summary["statuses"]["ok"] == 10
    assert summary["execution"]["done_before"] == len(before)
    assert summary["execution"]["ran"] == 10 - len(before)


def test_a_damaged_fragment_is_run_again(tmp_path):
    sweep = sweep_file.read_sweep(small_sweep(tmp_path, n_rates=2))
    tasks = sweep_plan.plan(sweep, short=True)
    out = tmp_path / "out"
    sweep_run.run_sweep(sweep, tasks, out, workers=1)
    damaged = out / "runs" / f"{tasks[1].run_id}.parquet"
    damaged.write_bytes(damaged.read_bytes()[:40])
    stats = sweep_run.run_sweep(sweep, tasks, out, workers=1, resume=True)
    assert stats["done_before"] == 1 and stats["ran"] == 1
    assert [r["status"] for r in sweep_run.gather(sweep, tasks, out)] == ["ok", "ok"]


def test_the_same_sweep_on_a_dask_scheduler_and_worker_processes(tmp_path):
    sweep = small_sweep(tmp_path)
    out = tmp_path / "out"
    with ProcessCluster(workers=2) as cluster:
        assert cluster.address.startswith("tcp://")
        code = cli.main(["sweep", str(sweep), "--out", str(out), "--short", "--scheduler",
                         cluster.address, "--no-progress"])
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["statuses"]["ok"] == 3
    assert summary["execution"]["where"].startswith(f"scheduler {cluster.address}")
    assert summary["execution"]["workers"] == 2


def test_a_scheduler_that_is_not_there_is_a_clear_error(tmp_path, capsys):
    sweep = small_sweep(tmp_path)
    code = cli.main(["sweep", str(sweep), "--out", str(tmp_path / "o"), "--short",
                     "--scheduler", "tcp://127.0.0.1:9", "--no-progress"])
    assert code == 2
    err = capsys.readouterr().err
    assert "--scheduler" in err and "tcp://127.0.0.1:9" in err
