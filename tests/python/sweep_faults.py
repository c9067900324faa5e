"""Entries of sweep runs that fail on purpose (tests/python/test_sweep_dask.py): each runs in the
sweep's child process, as ``bimanual.study.sweep_child.run_scenario`` does."""

import os
import signal
import time


def raises(task):
    raise RuntimeError(f"a run that raises ({task['run_id']})")


def segfaults(task):
    os.kill(os.getpid(), signal.SIGSEGV)


def hangs(task):
    time.sleep(3600)


def returns_nan(task):
    return {"run": {"position_error_max_m": float("nan"), "ok": 1.0}}


def exhausts_memory(task):
    blocks = []
    while True:
        blocks.append(bytearray(256 * 1024 ** 2))
