"""A Dask cluster of separate processes on this machine, and the sweep's scaling measurement.

``ProcessCluster`` starts ``dask scheduler`` and ``dask worker`` as their own processes, talking
over TCP as on several machines (the same commands run on a real cluster's nodes). ``scaling``
runs the first runs of a sweep on a LocalCluster of 1 and of 2 workers and on such a cluster, and
times each invocation.
"""

from __future__ import annotations

import json
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import List

from bimanual._core import InvalidArgumentError


class ProcessCluster:
    """``dask scheduler`` and ``workers`` x ``dask worker --nthreads 1`` as processes."""

    def __init__(self, workers: int = 2, start_timeout_s: float = 60.0):
        self.folder = Path(tempfile.mkdtemp(prefix="bimanual-dask-"))
        self.procs: List[subprocess.Popen] = []
        file = self.folder / "scheduler.json"
        dask = [sys.executable, "-m", "dask"]
        log = open(self.folder / "log.txt", "w")
        self.procs.append(subprocess.Popen(
            dask + ["scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                    "--scheduler-file", str(file)], stdout=log, stderr=subprocess.STDOUT,
            start_new_session=True))
        t0 = time.monotonic()
        while not file.exists() or not file.read_text().strip():
            if time.monotonic() - t0 > start_timeout_s or self.procs[0].poll() is not None:
                self.close()
                raise InvalidArgumentError(f"dask scheduler did not start within "
                                           f"{start_timeout_s:g} s")
            time.sleep(0.1)
        time.sleep(0.2)  # the file is written whole, but give the writer its close
        self.address = json.loads(file.read_text())["address"]
        for _ in range(workers):
            self.procs.append(subprocess.Popen(
                dask + ["worker", self.address, "--nthreads", "1", "--nworkers", "1",
                        "--no-dashboard", "--memory-limit", "0"],
                stdout=log, stderr=subprocess.STDOUT, start_new_session=True))
        self.workers = workers

    def close(self) -> None:
        for p in reversed(self.procs):
            if p.poll() is None:
                try:
                    p.send_signal(signal.SIGTERM)
                except ProcessLookupError:
                    pass
        for p in reversed(self.procs):
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        shutil.rmtree(self.folder, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def scaling(sweep, tasks, runs: int, progress=None) -> dict:
    """Wall time of the first ``runs`` runs on LocalCluster(1), LocalCluster(2) and a cluster of
    separate scheduler and worker processes (2 workers); each in a fresh folder."""
    from bimanual.study.sweep_run import run_sweep

    tasks = tasks[:runs]
    rows = []
    for name, workers, processes in (("LocalCluster", 1, False), ("LocalCluster", 2, False),
                                     ("dask scheduler + dask worker processes (TCP)", 2, True)):
        folder = Path(tempfile.mkdtemp(prefix="bimanual-scaling-"))
        try:
            t0 = time.perf_counter()
            if processes:
                with ProcessCluster(workers) as cluster:
                    stats = run_sweep(sweep, tasks, folder, scheduler=cluster.address,
                                      progress=progress)
            else:
                stats = run_sweep(sweep, tasks, folder, workers=workers, progress=progress)
            wall = time.perf_counter() - t0
        finally:
            shutil.rmtree(folder, ignore_errors=True)
        rows.append({"cluster": name, "workers": workers, "wall_time_s": wall,
                     "runs": stats["ran"]})
    return {"runs": len(tasks), "rows": rows}

