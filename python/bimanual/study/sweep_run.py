"""A sweep's runs on Dask, one Parquet fragment per run, and the gathered table.

``run_sweep`` sends each planned ``Task`` (plain data) to a Dask cluster: by default a
``LocalCluster`` of one single-threaded worker process per core, or the scheduler at
``tcp://HOST:PORT``. A worker runs ``bimanual.study.sweep_worker.run_task``, which runs the
scenario in a child process with a time limit. As each run ends, the client writes its record
to ``OUT/runs/<run_id>.parquet`` (written aside, then renamed: an interrupted write leaves no
unreadable fragment), so an interrupted sweep resumes where it stopped (``resume=True`` skips
every run whose fragment holds the same task). ``gather`` reads the fragments into one table,
``OUT/results.parquet``: per run its id, group, seed, status and error, the axes' values, the
metrics and whether it succeeded.
"""

from __future__ import annotations

import json
import logging
import math
import os
import time
from pathlib import Path
from typing import Callable, Dict, List, Optional

import numpy as np

from bimanual._core import InvalidArgumentError
from bimanual.study.sweep_file import MetricSpec, Sweep
from bimanual.study.sweep_plan import Task

STATUSES = ("ok", "invalid", "diverged", "failed", "nan", "crashed", "timeout")
FRAGMENTS = "runs"
RESULTS = "results.parquet"


class SweepInterrupted(Exception):
    """The sweep was stopped (Ctrl-C); its finished runs are kept for ``--resume``."""


def _pa():
    import pyarrow as pa
    import pyarrow.parquet as pq

    return pa, pq


# --- fragments -------------------------------------------------------------------------------------
def write_fragment(out: Path, task: Task, record: dict, cluster: str = "") -> Path:
    pa, pq = _pa()
    folder = Path(out) / FRAGMENTS
    folder.mkdir(parents=True, exist_ok=True)
    row = {
        "run_id": task.run_id, "group": task.group, "index": task.index, "seed": task.seed,
        "digest": task.digest, "status": str(record.get("status", "crashed")),
        "error": str(record.get("error") or ""),
        "wall_time_s": float(record.get("wall_time_s") or 0.0),
        "run_time_s": float(record.get("run_time_s") or 0.0),
        "host": str(record.get("host") or ""),
        "finished_at": time.time(),  # [s since the epoch] when the client recorded it
        "cluster": cluster,  # where it ran (the invocation's cluster)
        "overrides": json.dumps(list(task.overrides)),
        "axes": json.dumps(task.axes, allow_nan=True),
        "summary": json.dumps(record.get("summary"), allow_nan=True),
    }
    table = pa.Table.from_pylist([row])
    path = folder / f"{task.run_id}.parquet"
    tmp = folder / f".{task.run_id}.parquet.tmp"
    pq.write_table(table, tmp)
    os.replace(tmp, path)
    return path


def read_fragments(out: Path) -> Dict[str, dict]:
    """run_id -> the fragment's row; a fragment that cannot be read is skipped (it reruns)."""
    _, pq = _pa()
    folder = Path(out) / FRAGMENTS
    rows: Dict[str, dict] = {}
    if not folder.is_dir():
        return rows
    for path in sorted(folder.glob("*.parquet")):
        try:
            row = pq.read_table(path).to_pylist()[0]
        except Exception:  # noqa: BLE001  a damaged file: the run is not done
            continue
        if row.get("finished_at") is None:  # a fragment of an earlier layout: its file's time
            row["finished_at"] = path.stat().st_mtime
        rows[row["run_id"]] = row
    return rows


# --- the cluster ----------------------------------------------------------------------------------
def _worker_version() -> str:
    import bimanual

    return getattr(bimanual, "__version__", "unknown")


def _reachable(address: str) -> None:
    """A tcp:// scheduler that refuses connections fails here at once (Dask's client retries
    until its timeout)."""
    import socket
    from urllib.parse import urlsplit

    if not address.startswith("tcp://"):
        return
    try:
        parts = urlsplit(address)
        host, port = parts.hostname, parts.port
    except ValueError:
        host, port = None, None
    if not host or not port:
        raise InvalidArgumentError(f"--scheduler: expected an address tcp://HOST:PORT, got "
                                   f"{address!r}")
    try:
        socket.create_connection((host, port), timeout=10).close()
    except OSError as e:
        raise InvalidArgumentError(f"--scheduler: expected a running Dask scheduler at "
                                   f"{address!r} (started with `dask scheduler`), could not "
                                   f"connect: {e.strerror or e}") from None


def connect(scheduler: Optional[str], workers: Optional[int]):
    """(client, cluster or None, a description)."""
    from dask.distributed import Client, LocalCluster

    if scheduler:
        if not scheduler.startswith(("tcp://", "tls://", "inproc://", "ws://", "wss://")) \
                and "://" in scheduler:
            raise InvalidArgumentError(f"--scheduler: expected an address tcp://HOST:PORT, got "
                                       f"{scheduler!r}")
        _reachable(scheduler)
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError) as e:
            raise InvalidArgumentError(f"--scheduler: expected a running Dask scheduler at "
                                       f"{scheduler!r} (started with `dask scheduler`), could not "
                                       f"connect: {e}") from None
        try:
            client.wait_for_workers(1, timeout=60)
        except TimeoutError:
            client.close()
            raise InvalidArgumentError(f"--scheduler: the scheduler at {scheduler!r} has no "
                                       f"worker after 60 s (start some with `dask worker "
                                       f"{scheduler}`)") from None
        cluster = None
        where = f"scheduler {scheduler}"
    else:
        n = workers or os.cpu_count() or 1
        # dashboard_address ":0": any free port (the default 8787 may be another cluster's)
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               dashboard_address=":0", silence_logs=logging.ERROR)
        client = Client(cluster)
        where = f"LocalCluster, {n} worker process{'es' if n > 1 else ''}"
    versions = client.run(_worker_version)
    mine = _worker_version()
    other = {w: v for w, v in versions.items() if v != mine}
    if other:
        client.close()
        if cluster is not None:
            cluster.close()
        raise InvalidArgumentError(f"--scheduler: every worker needs bimanual {mine} (this "
                                   f"client's); got {other}")
    return client, cluster, f"{where} ({len(versions)} workers)"


def run_sweep(sweep: Sweep, tasks: List[Task], out: Path, scheduler: Optional[str] = None,
              workers: Optional[int] = None, resume: bool = False,
              progress: Optional[Callable[[dict], None]] = None,
              on_start: Optional[Callable[[int, int, str], None]] = None) -> dict:
    """Run the tasks not done yet on Dask; each record lands as a fragment in ``out``.

    progress(record) is called after each run; on_start(to_run, done_before, where) once."""
    from dask.distributed import as_completed

    from bimanual.study.sweep_worker import run_task

    out = Path(out)
    done = read_fragments(out)
    current = {t.run_id: t for t in tasks}
    kept = {rid for rid, row in done.items() if rid in current and row["digest"] == current[rid].digest}
    if done and not resume:
        raise InvalidArgumentError(f"--out: {out} already holds {len(done)} runs of a sweep; "
                                   f"--resume continues it, or choose another folder")
    todo = [t for t in tasks if t.run_id not in kept]
    stats = {"planned": len(tasks), "done_before": len(kept), "ran": 0, "where": "",
             "wall_time_s": 0.0, "workers": 0}
    if not todo:
        if on_start:
            on_start(0, len(kept), "nothing to run")
        return stats
    t0 = time.perf_counter()
    client, cluster, where = connect(scheduler, workers)
    stats["where"], stats["workers"] = where, len(client.scheduler_info()["workers"])
    if on_start:
        on_start(len(todo), len(kept), where)
    futures = []
    try:
        by_key = {}
        for t in todo:
            f = client.submit(run_task, t.as_dict(), key=f"bimanual-sweep-{t.run_id}-{t.digest}",
                              pure=False, retries=0)
            by_key[f.key] = t
            futures.append(f)
        for f in as_completed(futures):
            t = by_key[f.key]
            try:
                record = f.result()
            except Exception as e:  # noqa: BLE001  the worker itself died (KilledWorker, ...)
                record = {"status": "crashed", "error": f"the Dask task failed: "
                                                        f"{type(e).__name__}: {e}"}
            write_fragment(out, t, record, where)
            stats["ran"] += 1
            if progress:
                progress(record)
    except KeyboardInterrupt:
        raise SweepInterrupted(f"interrupted after {stats['ran']} of {len(todo)} runs "
                               f"({len(kept) + stats['ran']} of {len(tasks)} done); --resume "
                               f"continues") from None
    finally:
        for f in futures:
            f.cancel()
        client.close()
        if cluster is not None:
            cluster.close()
        stats["wall_time_s"] = time.perf_counter() - t0
    return stats


# --- the gathered table ----------------------------------------------------------------------------
def metric_value(summary, m: MetricSpec):
    """The metric's number from a run's summary, or None (missing, not a number)."""
    node = summary
    for part in m.key.split("."):
        if isinstance(node, dict) and part in node:
            node = node[part]
        elif isinstance(node, list) and part.isdigit() and int(part) < len(node):
            node = node[int(part)]
        else:
            return None
    if isinstance(node, bool):
        node = float(node)
    if isinstance(node, list):
        try:
            x = np.asarray(node, dtype=float).ravel()
        except (TypeError, ValueError):
            return None
        if m.reduce == "none" or x.size == 0:
            return None
        node = {"max": np.max, "min": np.min, "mean": np.mean, "abs_max": lambda a: np.max(np.abs(a)),
                "norm": np.linalg.norm}[m.reduce](x)
    if not isinstance(node, (int, float, np.floating)) or node is None:
        return None
    return float(node) * m.scale


def _axis_columns(axes: dict) -> dict:
    out = {}
    for label, v in axes.items():
        if isinstance(v, list):
            x = np.asarray(v, dtype=float)
            for i, c in enumerate(x):
                out[f"axis:{label}[{i}]"] = float(c)
            out[f"axis:{label}"] = float(np.linalg.norm(x))  # a vector's axis: its norm
        else:
            out[f"axis:{label}"] = v
    return out


def succeeded(status: str, values: dict, sweep: Sweep) -> bool:
    if status != "ok":
        return False
    for s in sweep.spec.success:
        x = values.get(s.metric)
        if x is None or not math.isfinite(x):
            return False
        if s.max is not None and not x <= s.max:
            return False
        if s.min is not None and not x >= s.min:
            return False
    return True


def busy_time(rows: List[dict]) -> float:
    """[s] the time during which at least one run was going: the union of the runs' intervals
    (the pause of an interrupted and resumed sweep is not in it)."""
    spans = sorted((r["finished_at"] - (r["wall_time_s"] or 0.0), r["finished_at"]) for r in rows
                   if r.get("finished_at") is not None)
    total, end = 0.0, -math.inf
    for a, b in spans:
        if b <= end:
            continue
        total += b - max(a, end)
        end = b
    return total


def gather(sweep: Sweep, tasks: List[Task], out: Path) -> List[dict]:
    """The rows of the current tasks' fragments, written to ``out/results.parquet``."""
    pa, pq = _pa()
    done = read_fragments(out)
    rows = []
    for t in tasks:
        row = done.get(t.run_id)
        if row is None or row["digest"] != t.digest:
            continue
        summary = json.loads(row["summary"]) if row["summary"] else None
        values = {m.name: (metric_value(summary, m) if summary is not None else None)
                  for m in sweep.spec.metrics}
        flat = {k: row.get(k) for k in ("run_id", "group", "index", "seed", "status", "error",
                                        "wall_time_s", "run_time_s", "host", "finished_at",
                                        "cluster", "overrides")}
        flat.update(_axis_columns(json.loads(row["axes"])))
        flat.update({f"metric:{k}": v for k, v in values.items()})
        flat["success"] = succeeded(row["status"], values, sweep)
        flat["summary"] = row["summary"]
        rows.append(flat)
    columns: List[str] = []
    for r in rows:
        columns += [k for k in r if k not in columns]
    # one type per column: a column of numbers and labels (a choice) is written as text
    table = {}
    for c in columns:
        vals = [r.get(c) for r in rows]
        kinds = {type(v) for v in vals if v is not None}
        if kinds <= {int, float} and kinds and c.startswith(("axis:", "metric:")):
            vals = [None if v is None else float(v) for v in vals]
        elif len(kinds) > 1 or (kinds and not kinds <= {int, float, bool, str}):
            vals = [None if v is None else str(v) for v in vals]
        table[c] = vals
    pq.write_table(pa.table(table), Path(out) / RESULTS)
    return rows


# --- a run as a scenario file ----------------------------------------------------------------------
def write_scenario(task: Task, path: Path, name: str, note: str = "") -> Path:
    """The run's scenario (its base document with its overrides) as a file that
    ``bimanual simulate`` runs as the sweep did: its horizon set, a relative URDF made absolute."""
    from bimanual.study.overrides import apply_overrides
    from bimanual.study.schema import ERD_PREFIX
    from bimanual.study.toml_text import document

    doc, _ = apply_overrides(task.doc, task.overrides, task.scenario)
    doc = {"name": name, **{k: v for k, v in doc.items() if k != "name"}}
    robot = doc.get("robot")
    if isinstance(robot, dict) and isinstance(robot.get("urdf"), str) \
            and not robot["urdf"].startswith(ERD_PREFIX) and not Path(robot["urdf"]).is_absolute():
        doc["robot"] = {**robot, "urdf": str((Path(task.scenario).parent / robot["urdf"]).resolve())}
    if task.horizon_s is not None and not task.short:
        run = doc.get("run") if isinstance(doc.get("run"), dict) else {}
        doc["run"] = {**run, "horizon_s": task.horizon_s}
        trajectory = doc.get("trajectory")
        if isinstance(trajectory, dict) and "settle_s" in trajectory:  # only lengthens the
            doc["trajectory"] = {k: v for k, v in trajectory.items() if k != "settle_s"}  # default
    head = [f"# {note}" if note else "", f"# base scenario: {task.scenario}",
            *[f"#   --set {o}" for o in task.overrides]]
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(h for h in head if h) + "\n" + document(doc))
    return path
