"""What a Dask worker runs for one task: the run in a child process with a time limit.

Dask has no task timeout, and a segfault in a task would kill the worker (and, after retries, the
sweep). So each run is ``python -m bimanual.study.sweep_child`` in its own process group: killed
at ``timeout_s`` (status ``timeout``), and a child that dies by a signal or without a result is
``crashed``, with the end of its stderr. The function takes and returns plain data only.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time

#: Environment of the child: one thread per run (a worker per core runs one child at a time).
_THREADS = {k: "1" for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
_STDERR_TAIL = 2000  # characters of a crashed child's stderr kept in its record


def _signal_name(code: int) -> str:
    try:
        return signal.Signals(-code).name
    except ValueError:
        return f"signal {-code}"


def run_task(task: dict) -> dict:
    """The record of one run: ``status``, ``error``, ``summary``, ``wall_time_s``, ``host``."""
    t0 = time.perf_counter()
    record = {"run_id": task["run_id"], "host": socket.gethostname(), "summary": None}
    env = {**os.environ, **_THREADS, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "osmesa")}
    with tempfile.TemporaryDirectory(prefix="bimanual-sweep-") as tmp:
        result_path = os.path.join(tmp, "result.json")
        proc = subprocess.Popen([sys.executable, "-m", "bimanual.study.sweep_child", result_path],
                                stdin=subprocess.PIPE, stdout=subprocess.DEVNULL,
                                stderr=subprocess.PIPE, env=env, cwd=tmp,
                                start_new_session=True)
        try:
            _, err = proc.communicate(json.dumps(task, allow_nan=True).encode(),
                                      timeout=float(task["timeout_s"]))
        except subprocess.TimeoutExpired:
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            proc.communicate()
            record.update(status="timeout", error=f"still running after timeout_s = "
                                                  f"{task['timeout_s']:g} s; stopped")
            record["wall_time_s"] = time.perf_counter() - t0
            return record
        tail = err.decode(errors="replace")[-_STDERR_TAIL:].strip()
        if os.path.exists(result_path):
            with open(result_path) as f:
                record.update(json.load(f))
        elif proc.returncode < 0:
            record.update(status="crashed", error=f"the run's process died of "
                                                  f"{_signal_name(proc.returncode)}"
                                                  + (f": {tail}" if tail else ""))
        else:
            record.update(status="crashed", error=f"the run's process exited with status "
                                                  f"{proc.returncode} and no result"
                                                  + (f": {tail}" if tail else ""))
    record["wall_time_s"] = time.perf_counter() - t0
    return record
