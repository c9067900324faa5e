"""The ``bimanual`` command line."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np


def _example(args: argparse.Namespace) -> int:
    from bimanual.systems import paper_planar_system
    from bimanual._core import Controller, CostKind

    system = paper_planar_system(args.variant)
    q0 = system.reference_configuration
    v = np.zeros(system.nv)
    z0 = np.array([0.0, 0.9, 0.0])
    np.set_printoptions(precision=4, suppress=True)
    print(f"[Shahbazi] planar system ({args.variant}), q0 = {q0}, object held still at z_o = {z0}")
    for cost in (CostKind.TORQUE, CostKind.CONTACT_FORCE):
        ctrl = Controller(system, cost=cost)
        tau = ctrl.step(q0, v, z0, np.zeros(3), np.zeros(3))
        print(f"\ncost {cost.name.lower()}:")
        print(f"  tau       [N m]        = {tau}")
        print(f"  lambda_a  [N, N, N m]  = {ctrl.lambda_a}")
        print(f"  lambda_b  [N, N, N m]  = {ctrl.lambda_b}")
        print(f"  squeeze   [N, N, N m]  = {ctrl.lambda_s}")
    return 0


def _output_folder(path: str) -> Path:
    """The output folder, created; a path that cannot be one is a bad input, not a traceback."""
    from bimanual._core import InvalidArgumentError

    out = Path(path)
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".bimanual-write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as e:
        raise InvalidArgumentError(f"--out: expected a folder that can be written, got {str(out)!r} "
                                   f"({e.strerror or e})") from None
    return out


def _reproduce(args: argparse.Namespace) -> int:
    """Simulate the study of [Shahbazi] section IV and write figures, summary.json, report.md."""
    import time

    from tqdm import tqdm

    from bimanual.report import paper as report
    from bimanual.study import paper

    wall0 = time.perf_counter()
    settings = paper.variant_settings(args.variant, fast=args.fast)
    out = _output_folder(args.out)
    with tqdm(total=paper.plant_steps_of(settings), desc=f"simulate ({args.variant})", unit="step",
              unit_scale=True, dynamic_ncols=True) as bar:
        summary, logs = paper.run_variant(settings, progress=bar.update,
                                          on_run=lambda key: bar.set_postfix_str(key))
    with tqdm(total=len(report.OUTPUTS), desc="write", unit="file", dynamic_ncols=True) as bar:
        report.write_all(summary, logs, settings, out, started=wall0,
                         tick=lambda name: (bar.set_postfix_str(name), bar.update(1)))
    print(f"wrote {len(report.OUTPUTS)} files to {out}/ in {time.perf_counter() - wall0:.1f} s "
          f"(see {out / 'report.md'})")
    return 0


def _add_simulate_parser(sub) -> None:
    from bimanual.sim.settings import PLANTS
    from bimanual.study.schema import schema_text

    p = sub.add_parser(
        "simulate", help="run a scenario file (robot, object, trajectory, controller, plant); "
                         "write figures, summary.json, report.md and an animation",
        description="Run a scenario file. Its keys:\n\n" + schema_text(),
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scenario", help="scenario file (TOML), e.g. scenarios/baxter_box.toml")
    p.add_argument("--out", default=None, help="output folder (default: results/<scenario name>)")
    p.add_argument("--plant", choices=PLANTS, default=None, help="override the scenario's plant")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override a key of the file (TOML value, e.g. --set controller.rate_hz=1000 "
                        "--set plant.mujoco.weld_solref=[0.001,1.0]); repeatable, checked like the file")
    p.add_argument("--short", action="store_true",
                   help="test mode: the scenario's short horizon, small animation, no study")
    p.add_argument("--horizon", type=float, default=None, help="simulated time [s]")
    p.add_argument("--no-study", action="store_true",
                   help="skip the studies beside the run: MuJoCo's weld-stiffness / time-step "
                        "agreement (rigid grasps), the runs without limits or friction cones, the "
                        "creep of a static hold, the static mass analysis")
    p.add_argument("--no-video", action="store_true", help="skip the animation")
    p.set_defaults(func=_simulate)


def _simulate(args: argparse.Namespace) -> int:
    """``bimanual simulate``: one scenario through the one closed loop, then its report."""
    import math
    import os
    import time
    from pathlib import Path

    from tqdm import tqdm

    os.environ.setdefault("MUJOCO_GL", "osmesa")  # offscreen rendering without a display
    from bimanual._core import InvalidArgumentError
    from bimanual.report import scenario as report
    from bimanual.sim import metrics, plant_steps, run
    from bimanual.sim.plant import MAX_PLANT_STEPS
    from bimanual.study import scenario, weld_study

    wall0 = time.perf_counter()
    overrides = list(args.overrides) + ([f"plant.type={args.plant}"] if args.plant else [])
    s = scenario.load_scenario(args.scenario, overrides)
    setup = scenario.build(s, short=args.short)
    if args.horizon is not None:
        if not (math.isfinite(args.horizon) and args.horizon * setup.controller.rate_hz >= 1 - 1e-9):
            raise InvalidArgumentError(f"--horizon: expected at least one control period "
                                       f"({1 / setup.controller.rate_hz:g} s), got {args.horizon!r}")
        setup.horizon_s = args.horizon
        if plant_steps(setup) > MAX_PLANT_STEPS:
            raise InvalidArgumentError(f"--horizon: expected at most {MAX_PLANT_STEPS} plant steps "
                                       f"in a run, got {plant_steps(setup)} ({args.horizon:g} s at "
                                       f"a step of {setup.plant.step_s:g} s)")
    out = _output_folder(args.out if args.out else str(Path("results") / s.name))
    with tqdm(total=plant_steps(setup), desc=f"{s.name} ({setup.plant.type})", unit="step",
              unit_scale=True, dynamic_ncols=True) as bar:
        log = run(setup, progress=bar.update)
    facts = scenario.facts(s)
    summary = {"schema": 2, "scenario": s.name, "scenario_file": str(args.scenario),
               "overrides": overrides, "unused_tables": facts["unused_tables"],
               "short": bool(args.short), "horizon_s": setup.horizon_s,
               "run": metrics.run_summary(log)}
    if not args.no_study:
        from bimanual.study.limits_study import limits_studies

        studies = limits_studies(args.scenario, overrides, setup, summary, short=args.short)
        if studies:
            summary["limits_studies"] = studies
        from bimanual.study import fusion_study, identification_study

        if setup.identification.enabled:
            with tqdm(total=len(identification_study.VARIANTS), desc="identification study",
                      unit="run") as bar:
                study = identification_study.identification_study(
                    args.scenario, overrides, setup, log, summary, args.short, progress=bar.update)
            if study:
                summary["identification_study"] = study
        if setup.monitor.enabled and not args.short:
            with tqdm(total=len(fusion_study.grid()), desc="fusion sweep", unit="run") as bar:
                sweep = fusion_study.fusion_sweep(args.scenario, overrides, setup,
                                                  progress=bar.update)
            if sweep:
                summary["fusion_sweep"] = sweep
    horizon = min(setup.horizon_s, 2.0)
    # the weld study compares MuJoCo with the Pinocchio plant, which has no sensors, friction or
    # events: it runs for the ideal plant only
    if setup.plant.type == "mujoco" and not args.short and not args.no_study \
            and setup.grasp.contact == "rigid" and not setup.sensors.enabled \
            and horizon > metrics.SETTLE_S + 1.0 / setup.controller.rate_hz:
        grid = weld_study.grid(setup.controller.rate_hz)
        with tqdm(total=len(grid), desc="weld stiffness / step study", unit="run") as bar:
            rows = weld_study.agreement_study(setup, horizon, progress=bar.update)
        summary["agreement_study"] = {"horizon_s": horizon, "rows": rows}
    files = report.write_all(summary, log, setup, facts, out, short=args.short,
                             video=not args.no_video, frames=s.run.gif_frames,
                             weld_grid={"dmax": weld_study.DMAX, "steps_s": weld_study.STEPS_S},
                             started=wall0)
    print(f"wrote {len(files)} files to {out}/ in {summary['wall_time_s']:.1f} s "
          f"(see {out / 'report.md'})")
    return 0


# --- bimanual sweep ------------------------------------------------------------------------------
def _add_sweep_parser(sub) -> None:
    import textwrap

    from bimanual.study.sweep_file import sweep_schema_text

    p = sub.add_parser(
        "sweep", help="run a sweep file (a base scenario, axes to vary, metrics) on Dask; write "
                      "results.parquet, figures, summary.json and report.md",
        description=textwrap.fill(
            "Run the scenarios of a sweep file on a Dask cluster (by default a LocalCluster of "
            "one worker process per core), each in its own process with a time limit; one "
            "Parquet fragment per run, so an interrupted sweep resumes (--resume). Examples: "
            "sweeps/*.toml; more in docs/sweeps.md. The sweep file's keys:", 100)
        + "\n\n" + sweep_schema_text(),
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("sweep", help="sweep file (TOML), e.g. sweeps/rate.toml")
    p.add_argument("--out", default=None, help="output folder (default: results/sweeps/<name>)")
    p.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                   help="run on this Dask scheduler (started with `dask scheduler`, its workers "
                        "with `dask worker tcp://HOST:PORT --nthreads 1`) instead of a LocalCluster")
    p.add_argument("--workers", type=_count(1024), default=None,
                   help="LocalCluster worker processes (default: the number of cores)")
    p.add_argument("--resume", action="store_true",
                   help="continue the sweep in --out: the runs recorded there are kept")
    p.add_argument("--short", action="store_true",
                   help="test mode: each run with its scenario's short horizon")
    p.add_argument("--limit", type=_count(10 ** 6), default=None,
                   help="only the first N runs of the plan")
    p.add_argument("--timeout", type=float, default=None,
                   help="time limit of one run [s] (default: the sweep file's timeout_s)")
    p.add_argument("--scaling", type=_count(10 ** 4), default=None, metavar="N",
                   help="also time the first N runs on a LocalCluster of 1 and 2 workers and on "
                        "separate scheduler and worker processes (TCP); the table goes in the report")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_sweep)


def _sweep(args: argparse.Namespace) -> int:
    """``bimanual sweep``: plan, run on Dask, gather, report."""
    import json
    import math
    import os
    import time
    from dataclasses import replace

    from tqdm import tqdm

    os.environ.setdefault("MUJOCO_GL", "osmesa")
    from bimanual._core import InvalidArgumentError
    from bimanual.report import sweep_figures, sweep_report
    from bimanual.study import sweep_file, sweep_plan, sweep_run

    wall0 = time.perf_counter()
    if args.scheduler is not None and args.workers is not None:
        raise InvalidArgumentError(f"--workers: sets the LocalCluster's workers, not those of "
                                   f"--scheduler {args.scheduler} (start them with `dask worker`); "
                                   f"got --workers {args.workers}")
    sweep = sweep_file.read_sweep(args.sweep, short=args.short)
    tasks = sweep_plan.plan(sweep, short=args.short)
    if args.limit:
        tasks = tasks[:args.limit]
    if args.timeout is not None:
        if not (math.isfinite(args.timeout) and 1 <= args.timeout <= 86400):
            raise InvalidArgumentError(f"--timeout: expected seconds in [1, 86400], got "
                                       f"{args.timeout!r}")
        tasks = [replace(t, timeout_s=float(args.timeout)) for t in tasks]
    out = _output_folder(args.out if args.out else str(Path("results") / "sweeps" / sweep.name))
    scaling = None
    scaling_file = out / "scaling.json"
    if args.scaling:
        from bimanual.study.sweep_cluster import scaling as measure

        n = min(args.scaling, len(tasks))
        with tqdm(total=3 * n, desc="scaling (1, 2 workers, processes)", unit="run",
                  disable=args.no_progress) as bar:
            scaling = measure(sweep, tasks, n, progress=lambda r: bar.update(1))
        scaling_file.write_text(json.dumps(scaling, indent=2))
    elif scaling_file.exists():
        scaling = json.loads(scaling_file.read_text())
    counts = {"ok": 0, "failed": 0}
    bar = tqdm(total=len(tasks), desc=f"sweep {sweep.name}", unit="run", dynamic_ncols=True,
               disable=args.no_progress)

    def started(todo: int, before: int, where: str) -> None:
        bar.reset(total=len(tasks))  # the clock starts with the cluster, the runs done before
        bar.initial = bar.n = before  # count as done but not in the rate (nor the time left)
        bar.set_postfix_str(f"{where}; {before} done before" if before else where)

    def progress(record: dict) -> None:
        counts["ok" if record.get("status") == "ok" else "failed"] += 1
        bar.update(1)
        bar.set_postfix_str(f"ok {counts['ok']}, failed {counts['failed']}")

    import signal

    def stop(signum, frame):  # SIGTERM (a batch system's stop) ends the sweep as Ctrl-C does
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, stop)
    try:
        stats = sweep_run.run_sweep(sweep, tasks, out, scheduler=args.scheduler,
                                    workers=args.workers, resume=args.resume, progress=progress,
                                    on_start=started)
    except sweep_run.SweepInterrupted as e:
        bar.close()
        print(f"bimanual: {e} (bimanual sweep {args.sweep} --out {out} --resume)", file=sys.stderr)
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous)
        bar.close()
    rows = sweep_run.gather(sweep, tasks, out)
    by_id = {t.run_id: t for t in tasks}
    worst_files = {}
    for r in sweep_report.worst_rows(sweep, rows) + sweep_report.failed_rows(rows):
        path = out / "worst" / f"{r['run_id']}.toml"
        sweep_run.write_scenario(by_id[r["run_id"]], path, f"{sweep.name}_{r['run_id']}",
                                 note=f"run {r['run_id']} of the sweep {sweep.name} "
                                      f"({args.sweep}), status {r['status']}")
        worst_files[r["run_id"]] = (str(path), f"bimanual simulate {path}"
                                    + (" --short" if args.short else ""))
    figures = sweep_figures.write_figures(sweep, rows, out)
    execution = {**stats, "run_time_s_total": float(sum(r["wall_time_s"] or 0 for r in rows)),
                 "busy_wall_time_s": sweep_run.busy_time(rows),
                 "clusters": {c: sum(1 for r in rows if r.get("cluster") == c)
                              for c in sorted({r.get("cluster") or "" for r in rows}) if c},
                 "invocation_wall_time_s": time.perf_counter() - wall0, "short": bool(args.short)}
    summary = sweep_report.write_all(sweep, rows, len(tasks), execution, out, worst_files,
                                     figures, scaling)
    st = summary["statuses"]
    print(f"{summary['recorded']} of {len(tasks)} runs recorded ({st['ok']} ok, "
          f"{summary['recorded'] - st['ok']} not); wrote {out}/ in "
          f"{time.perf_counter() - wall0:.1f} s (see {out / 'report.md'})")
    return 0


# --- bimanual bench: its arguments; the run is bimanual.bench.runner.main ----------------------


def _count(high: int):
    """An argparse type: an integer in [1, high] (argparse turns the error into exit code 2)."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = 0
        if not 1 <= value <= high:
            raise argparse.ArgumentTypeError(f"expected an integer in [1, {high}], got {text!r}")
        return value
    return parse


def _add_bench_parser(sub) -> None:
    """Registers ``bimanual bench`` (also ``python -m bimanual.bench``) on the subparsers."""
    import os

    import bimanual.bench
    from bimanual.bench.workloads import ROBOTS

    p = sub.add_parser(
        "bench",
        help="time one control step against QP whole-body control (C++ and Python); print the table",
        description=bimanual.bench.__doc__.split("\n\n")[0],
    )
    p.add_argument("--json", metavar="FILE", help="write the table (and the scaling study) as JSON")
    p.add_argument("--fast", action="store_true",
                   help="CI mode: few states and repeats, two chain sizes; checks that every "
                        "method runs and that tau agrees, not the speed")
    # Bounds: a benchmark of at most 10^4 states and 10^3 passes (minutes, not days).
    p.add_argument("--repeats", type=_count(1000), default=None,
                   help="passes through the states per method (default 10, --fast 2)")
    p.add_argument("--states", type=_count(10000), default=None,
                   help="states per robot (default 300, --fast 20)")
    p.add_argument("--robots", default=",".join(ROBOTS),
                   help=f"comma-separated workloads (default {','.join(ROBOTS)})")
    p.add_argument("--no-scaling", action="store_true", help="skip the scaling study")
    p.add_argument("--plot", metavar="PNG", default=None,
                   help="scaling plot (default bench_scaling.png next to --json, or here)")
    p.add_argument("--no-cpp", action="store_true", help="time the Python rows only")
    p.add_argument("--binary", metavar="PATH", default=os.environ.get("BIMANUAL_BENCH_BINARY"),
                   help="a bimanual_bench binary to run (default: BIMANUAL_BENCH_BINARY, else "
                        "the one installed with the package in bimanual/bin/)")
    p.add_argument("--jobs", type=int, default=None,
                   help="no effect, kept so that existing command lines run: the benchmark "
                        "binary ships with the package, nothing is compiled")
    p.add_argument("--tsid-python", metavar="PYTHON", default=None,
                   help="interpreter of a separate environment with TSID (default: "
                        "BIMANUAL_TSID_PYTHON, else the one --setup-tsid made)")
    p.add_argument("--setup-tsid", action="store_true",
                   help="first create or update a separate virtual environment with TSID's "
                        "binary wheels in the cache folder (downloads ~150 MB from PyPI)")
    p.set_defaults(func=_bench)


def _bench(args: argparse.Namespace) -> int:
    from bimanual.bench import runner

    return runner.main(args)


# --- end of bimanual bench ----------------------------------------------------------------------


class _Parser(argparse.ArgumentParser):
    """argparse with one error format for every command: the usage, then one line
    ``bimanual: error: message``, exit status 2 (as for a bad input file or value)."""

    def error(self, message: str):
        self.print_usage(sys.stderr)
        self.exit(2, f"bimanual: error: {message}\n")


def main(argv: list[str] | None = None) -> int:
    parser = _Parser(
        prog="bimanual",
        description="Analytic inverse dynamics and contact forces for two arms holding one object.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    ex = sub.add_parser("example", help="print tau and lambda for the paper's system at q0")
    ex.add_argument("--variant", choices=("paper", "authors"), default="paper")
    ex.set_defaults(func=_example)
    rp = sub.add_parser(
        "reproduce",
        help="simulate the paper's study (section IV); write figures, summary.json and report.md",
    )
    rp.add_argument("--variant", choices=("paper", "authors"), default="paper",
                    help="paper: the printed text; authors: what appear to be the authors' settings")
    rp.add_argument("--out", default="results", help="output folder (default: results/)")
    rp.add_argument("--fast", action="store_true",
                    help="test mode: shorter horizon, fewer sweep points, smaller GIF")
    rp.set_defaults(func=_reproduce)
    _add_simulate_parser(sub)
    _add_sweep_parser(sub)
    _add_bench_parser(sub)
    args = parser.parse_args(argv)
    from bimanual._core import BimanualError
    from bimanual.sim import SimulationDiverged

    try:
        return args.func(args)
    except BimanualError as e:  # a bad input or setting: the message says which; no traceback
        print(f"bimanual: error: {e}", file=sys.stderr)
        return 2
    except SimulationDiverged as e:  # a run that failed physically
        print(f"bimanual: error: the simulation diverged: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
