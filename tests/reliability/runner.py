"""Run each case in its own worker process, with a time and a memory limit, and classify it.

A worker is forked from this process (so the systems built once by ``fixtures.warm`` are
inherited, and a worker costs a fork rather than an interpreter start) and makes one call; a
crash takes down the worker only and is counted. Up to ``jobs`` workers run at once; one that
outlives its case's time limit is killed with its whole process group (a CLI case's
interpreter and the benchmark binary it may start) and counted as a hang. (A
``concurrent.futures.ProcessPoolExecutor`` is not used: one worker killed by a signal marks the
whole pool broken and fails every pending case, and ``max_tasks_per_child`` excludes fork.)

Limits: the address space of a worker may grow by ``MEMORY_LIMIT_BYTES`` above what it inherits
(a C++ allocation beyond it fails with std::bad_alloc, which the bindings raise as MemoryError);
a CLI case's interpreter has ``CLI_MEMORY_LIMIT_BYTES`` in all (it loads MuJoCo and matplotlib).

Outcomes (``classify``):

- ``ok``: a valid input accepted with a finite answer, or an invalid one rejected by an error
  that names the expected argument (case-insensitive, as a whole word; nanobind's "incompatible
  function arguments" list names every argument and so names none);
- ``crash``: the worker (or the CLI's interpreter) died of a signal;
- ``hang``: the time limit passed;
- ``traceback``: the CLI printed a Python traceback;
- ``non_finite``: an answer (tau, lambda, an array, a summary.json) with NaN or inf and no error;
- ``accepted_invalid``: an invalid input answered without error, or an answer that fails its own
  check (``cases.WrongAnswer``: the closure of the chain);
- ``unclear_error``: rejected, but the message does not name the argument;
- ``rejected_valid``: a valid input raised or the command failed.
"""

from __future__ import annotations

import multiprocessing as mp
import multiprocessing.connection
import os
import re
import resource
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable, Optional, Sequence

import numpy as np

from cases import Case, WrongAnswer

OUTCOMES = ("ok", "crash", "hang", "traceback", "non_finite", "accepted_invalid", "unclear_error",
            "rejected_valid")
#: How bad an outcome is; a case must not move to a higher rank than its baseline's.
SEVERITY = {"ok": 0, "unclear_error": 1, "rejected_valid": 1, "accepted_invalid": 2,
            "non_finite": 3, "traceback": 4, "hang": 5, "crash": 6}
MEMORY_LIMIT_BYTES = 2 << 30      #: growth of a worker's address space [B]
CLI_MEMORY_LIMIT_BYTES = 6 << 30  #: address space of a CLI case's interpreter [B]
REPO = Path(__file__).resolve().parents[2]
_TAIL = 2000  # characters of a message or an output kept


@dataclass
class Result:
    """A case's outcome, with the first line of the error or the signal (``detail``)."""

    id: str
    category: str
    target: str
    call: str
    valid: Optional[bool]
    outcome: str
    detail: str
    seconds: float


# --- in the worker ----------------------------------------------------------------------------------
def finite(x) -> bool:
    """Whether every number in an answer (arrays, numbers, dicts, lists) is finite."""
    if isinstance(x, np.ndarray):
        return x.dtype.kind not in "fciu" or bool(np.all(np.isfinite(x)))
    if isinstance(x, (float, int, complex, np.number)) and not isinstance(x, bool):
        return bool(np.isfinite(x))
    if isinstance(x, dict):
        return all(finite(v) for v in x.values())
    if isinstance(x, (list, tuple)):
        return all(finite(v) for v in x)
    return True


def _vm_size() -> int:
    """This process's address space [B] (0 if /proc is not there)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmSize:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 0


def _limit_memory(nbytes: int) -> None:
    """Soft limit of the address space (the hard one stays, so that a CLI child may set its own)."""
    _, hard = resource.getrlimit(resource.RLIMIT_AS)
    resource.setrlimit(resource.RLIMIT_AS, (nbytes if hard == resource.RLIM_INFINITY
                                            else min(nbytes, hard), hard))


def _cli_limits() -> None:
    _limit_memory(CLI_MEMORY_LIMIT_BYTES)


def _run_cli(case: Case, scratch: Path) -> dict:
    for name, data in case.files:
        (scratch / name).parent.mkdir(parents=True, exist_ok=True)
        (scratch / name).write_bytes(data)
    argv = [a.replace("{tmp}", str(scratch)).replace("{repo}", str(REPO)) for a in case.argv]
    env = dict(os.environ, MUJOCO_GL="osmesa", COLUMNS="120")
    proc = subprocess.run([sys.executable, "-m", *argv], cwd=scratch, env=env,
                          stdin=subprocess.DEVNULL, capture_output=True, preexec_fn=_cli_limits)
    text = [proc.stdout.decode(errors="replace"), proc.stderr.decode(errors="replace")]
    nonfinite = any(re.search(r"\b(NaN|-?Infinity)\b", p.read_text(errors="replace"))
                    for p in scratch.rglob("summary.json"))
    return {"status": "exited", "returncode": proc.returncode, "stdout": text[0][-_TAIL:],
            "stderr": text[1][-_TAIL:], "nonfinite": nonfinite}


def _worker(case: Case, conn, scratch: str) -> None:
    """The body of a worker: limits, the call, one message back."""
    try:
        os.setsid()  # its own process group: a hang is killed with whatever it started
    except OSError:
        pass
    out = os.open(os.path.join(scratch, "worker-output.txt"), os.O_WRONLY | os.O_CREAT, 0o600)
    os.dup2(out, 1)
    os.dup2(out, 2)
    tempfile.tempdir = scratch  # a case's own temporary files go into its scratch folder too
    _limit_memory(_vm_size() + MEMORY_LIMIT_BYTES)
    cpu = int(2 * case.timeout_s + 10)  # a backstop: the parent's wall-clock limit comes first
    resource.setrlimit(resource.RLIMIT_CPU, (cpu, resource.getrlimit(resource.RLIMIT_CPU)[1]))
    if case.kind == "cli":
        message = _run_cli(case, Path(scratch))
    else:
        try:
            answer = case.run()
            message = {"status": "returned", "finite": finite(answer)}
        except WrongAnswer as e:
            message = {"status": "wrong", "message": str(e)[:_TAIL]}
        except BaseException as e:  # noqa: BLE001 - every error is an outcome to classify
            message = {"status": "raised", "type": type(e).__name__, "message": str(e)[:_TAIL]}
    conn.send(message)
    conn.close()


# --- classification ---------------------------------------------------------------------------------
def names_argument(message: str, expect: Sequence[str]) -> bool:
    """Whether the message names one of the expected arguments as a whole word."""
    if "incompatible function arguments" in message:
        return False
    return any(re.search(rf"(?<![A-Za-z0-9_]){re.escape(n)}(?![A-Za-z0-9_])", message, re.I)
               for n in expect)


def _first_line(text: str) -> str:
    lines = [line.strip() for line in text.strip().splitlines() if line.strip()]
    return lines[-1] if lines else ""


def classify(case: Case, raw: dict) -> tuple:
    """(outcome, detail) of a case from what its worker reported (see the module's docstring)."""
    status = raw["status"]
    if status == "timeout":
        return "hang", f"killed after {case.timeout_s:g} s"
    if status == "signal":
        return "crash", f"{signal.Signals(raw['signal']).name}: {_first_line(raw.get('output', ''))}"
    if status == "died":
        return "crash", f"worker exited with status {raw['exitcode']} without an answer: " \
                        f"{_first_line(raw.get('output', ''))}"
    if status == "exited":  # a CLI case
        rc, err = raw["returncode"], raw["stderr"]
        if rc < 0:
            return "crash", f"{signal.Signals(-rc).name}: {_first_line(err)}"
        if "Traceback (most recent call last)" in err + raw["stdout"]:
            return "traceback", _first_line(err)
        if rc == 0:
            if raw["nonfinite"]:
                return "non_finite", "summary.json has NaN or Infinity"
            return ("accepted_invalid", "exit status 0") if case.valid is False else ("ok", "")
        text = _first_line(err) or _first_line(raw["stdout"])
        if case.valid is True:
            return "rejected_valid", f"exit status {rc}: {text}"
        ok = names_argument(err + raw["stdout"], case.expect)
        return ("ok" if ok else "unclear_error"), f"exit status {rc}: {text}"
    if status == "wrong":
        return "accepted_invalid", raw["message"]
    if status == "returned":
        if not raw["finite"]:
            return "non_finite", "NaN or inf in the answer"
        return ("accepted_invalid", "answered without error") if case.valid is False else ("ok", "")
    text = f"{raw['type']}: {_first_line(raw['message'])}"
    if case.valid is True:
        return "rejected_valid", text
    return ("ok" if names_argument(raw["message"], case.expect) else "unclear_error"), text


# --- the pool ----------------------------------------------------------------------------------------
def _collect(case: Case, proc, conn, scratch: Path, timed_out: bool) -> dict:
    output = ""
    try:
        output = (scratch / "worker-output.txt").read_text(errors="replace")[-_TAIL:]
    except OSError:
        pass
    if timed_out:
        return {"status": "timeout"}
    try:
        raw = conn.recv() if conn.poll() else None
    except (EOFError, OSError, ValueError):  # the worker died while sending
        raw = None
    if proc.exitcode is not None and proc.exitcode < 0:
        return {"status": "signal", "signal": -proc.exitcode, "output": output}
    if raw is None:
        return {"status": "died", "exitcode": proc.exitcode, "output": output}
    return raw


def _kill(proc) -> None:
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        proc.kill()


def run_cases(cases: Sequence[Case], jobs: int = 2,
              on_result: Optional[Callable[[Result], None]] = None) -> list:
    """Results of the cases, in their order; ``on_result`` is called as each one finishes."""
    ctx = mp.get_context("fork")
    # Long cases first, so that the last ones do not run alone.
    queue = sorted(range(len(cases)), key=lambda i: cases[i].kind != "cli")
    running, results = {}, [None] * len(cases)
    with tempfile.TemporaryDirectory(prefix="bimanual-reliability-") as root:
        while queue or running:
            while queue and len(running) < jobs:
                i = queue.pop(0)
                scratch = Path(tempfile.mkdtemp(dir=root))
                reader, writer = ctx.Pipe(duplex=False)
                proc = ctx.Process(target=_worker, args=(cases[i], writer, str(scratch)), daemon=True)
                proc.start()
                writer.close()
                running[proc.sentinel] = (i, proc, reader, scratch, time.monotonic())
            now = time.monotonic()
            deadline = min(t0 + cases[i].timeout_s for i, _, _, _, t0 in running.values())
            ready = set(mp.connection.wait(list(running), timeout=max(0.0, deadline - now)))
            now = time.monotonic()
            for sentinel in list(running):
                i, proc, reader, scratch, t0 = running[sentinel]
                late = sentinel not in ready and now >= t0 + cases[i].timeout_s
                if sentinel not in ready and not late:
                    continue
                if late:
                    _kill(proc)
                proc.join()
                raw = _collect(cases[i], proc, reader, scratch, late)
                reader.close()
                shutil.rmtree(scratch, ignore_errors=True)
                del running[sentinel]
                c = cases[i]
                outcome, detail = classify(c, raw)
                results[i] = Result(c.id, c.category, c.target, c.call, c.valid, outcome,
                                    sanitize(detail)[:300], round(now - t0, 3))
                if on_result is not None:
                    on_result(results[i])
    return results


def sanitize(text: str) -> str:
    """A message without this machine's paths: the repository, scratch folders, the
    interpreter's prefix (so a generated report reads the same everywhere)."""
    text = text.replace(str(REPO) + os.sep, "").replace(str(REPO), ".")
    text = re.sub(r"/[^\s'\"]*/bimanual-reliability-[^/\s'\"]+/[^/\s'\"]+(/tmp[^/\s'\"]*)?",
                  "<scratch>", text)
    for prefix in {sys.prefix, sys.base_prefix}:
        text = text.replace(prefix, "<python>")
    return text.replace(str(Path.home()), "~")


def as_dict(result: Result) -> dict:
    return asdict(result)
