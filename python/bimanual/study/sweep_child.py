"""One run of a sweep in its own process: ``python -m bimanual.study.sweep_child RESULT.json``.

The task (``bimanual.study.sweep_plan.Task.as_dict``) comes on stdin as JSON; the outcome goes to
RESULT.json: ``status`` (ok, invalid, diverged, failed, nan), ``error`` and the run's
``summary`` (as ``bimanual simulate`` writes under ``run``). A crash (a signal), a hang or an
exhausted address space ends this process, not the Dask worker that started it
(``bimanual.study.sweep_worker``), which records it as crashed or timed out.
"""

from __future__ import annotations

import importlib
import json
import math
import sys
import time
import traceback


def run_scenario(task: dict) -> dict:
    """The default entry: the scenario with the task's overrides through the one closed loop."""
    from bimanual._core import InvalidArgumentError
    from bimanual.sim import metrics, plant_steps, run
    from bimanual.sim.plant import MAX_PLANT_STEPS
    from bimanual.study import scenario

    s = scenario.read_scenario(task["doc"], task["scenario"], task["overrides"])
    setup = scenario.build(s, short=bool(task.get("short")))
    horizon = task.get("horizon_s")
    if horizon is not None and not task.get("short"):
        setup.horizon_s = float(horizon)
        if plant_steps(setup) > MAX_PLANT_STEPS:
            raise InvalidArgumentError(f"horizon_s: expected at most {MAX_PLANT_STEPS} plant steps "
                                       f"in a run, got {plant_steps(setup)}")
    log = run(setup)
    return {"scenario": s.name, "horizon_s": setup.horizon_s, "run": metrics.run_summary(log)}


def nan_paths(value, path: str = "", out=None) -> list:
    """Where a summary holds NaN (a silent NaN: the run 'worked' and its numbers are not numbers)."""
    out = [] if out is None else out
    if isinstance(value, float) and math.isnan(value):
        out.append(path or "(the summary)")
    elif isinstance(value, dict):
        for k, v in value.items():
            nan_paths(v, f"{path}.{k}" if path else str(k), out)
    elif isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            nan_paths(v, f"{path}.{i}", out)
    return out


def _limit_memory(gib: float) -> None:
    try:
        import resource

        limit = int(gib * 1024 ** 3)
        soft, hard = resource.getrlimit(resource.RLIMIT_AS)
        if hard != resource.RLIM_INFINITY:
            limit = min(limit, hard)
        resource.setrlimit(resource.RLIMIT_AS, (limit, hard))
    except (ImportError, ValueError, OSError):  # not on this platform: the time limit still holds
        pass


def execute(task: dict) -> dict:
    """Run the task's entry; every outcome is a record, none an exception."""
    from bimanual._core import BimanualError
    from bimanual.sim import SimulationDiverged

    t0 = time.perf_counter()
    status, error, summary = "ok", "", None
    try:
        module, _, name = str(task.get("entry") or "").partition(":")
        summary = getattr(importlib.import_module(module), name)(task)
        bad = nan_paths(summary)
        if bad:
            status, error = "nan", f"NaN in the summary at {', '.join(bad[:8])}" + (
                f" and {len(bad) - 8} more" if len(bad) > 8 else "")
    except BimanualError as e:  # the scenario with these values is not a valid one
        status, error = "invalid", str(e)
    except SimulationDiverged as e:
        status, error = "diverged", str(e)
    except MemoryError:
        status, error = "failed", f"MemoryError: the run needs more than memory_gb = " \
                                  f"{task.get('memory_gb')} GiB of address space"
    except Exception as e:  # noqa: BLE001  anything else is a failure of ours: record where
        frames = traceback.extract_tb(e.__traceback__)[-3:]
        where = "; ".join(f"{f.filename.rsplit('/', 1)[-1]}:{f.lineno} in {f.name}" for f in frames)
        status, error = "failed", f"{type(e).__name__}: {e} (at {where})"
    return {"status": status, "error": error, "summary": summary,
            "run_time_s": time.perf_counter() - t0}


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print("usage: python -m bimanual.study.sweep_child RESULT.json < TASK.json", file=sys.stderr)
        return 2
    task = json.loads(sys.stdin.read())
    _limit_memory(float(task.get("memory_gb", 4.0)))
    result = execute(task)
    with open(argv[0] + ".tmp", "w") as f:
        json.dump(result, f, allow_nan=True)
    import os

    os.replace(argv[0] + ".tmp", argv[0])
    return 0


if __name__ == "__main__":
    sys.exit(main())
