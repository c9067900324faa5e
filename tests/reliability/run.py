"""Run the reliability cases and report: ``python tests/reliability/run.py [options]``.

    python tests/reliability/run.py --all --jobs 2 --write docs/reliability.md --update-baseline
    python tests/reliability/run.py --subset 400 --skip-baseline hang --check   # as the test suite

Generates the cases from the seed (``cases.generate``), runs each in its own worker process
(``runner.run_cases``), prints the table of categories x outcomes and the comparison with
``baseline.json`` (better, worse, unchanged), and optionally writes docs/reliability.md, the
baseline, or every result as JSON. ``--check`` exits with status 1 if a case is worse than its
baseline. The package under test is whichever ``import bimanual`` finds (installed, or on
PYTHONPATH); nothing here is part of it. Linux (fork, /proc, resource limits).
"""

from __future__ import annotations

import os

# One thread per worker: the workers are forked, and a BLAS pool would multiply the load.
for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections import Counter  # noqa: E402
from pathlib import Path  # noqa: E402

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import cases as case_set  # noqa: E402
import report  # noqa: E402
import runner  # noqa: E402

BASELINE = HERE / "baseline.json"


def parse(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="tests/reliability/run.py", description=__doc__.split("\n\n")[0])
    which = p.add_mutually_exclusive_group()
    which.add_argument("--all", action="store_true", help="every generated case (the default)")
    which.add_argument("--subset", type=int, metavar="N",
                       help="N cases chosen by the seed, proportionally to each category")
    p.add_argument("--generated", type=int, default=0, metavar="N",
                   help="also run N inputs drawn by hypothesis (generated_cases.py); not in the "
                        "baseline, whose ids must not depend on the hypothesis version")
    p.add_argument("--seed", type=int, default=None,
                   help="seed of the generated inputs and of the subset (default: the baseline's, else 0)")
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="worker processes at once")
    p.add_argument("--match", metavar="TEXT", help="only the cases whose call contains TEXT")
    p.add_argument("--id", dest="ids", metavar="ID", action="append", default=[],
                   help="only the case with this id (repeatable), e.g. to run a failing case again")
    p.add_argument("--skip-baseline", metavar="OUTCOME", action="append", default=[],
                   help="skip the cases whose baseline outcome is OUTCOME (e.g. hang: they cost the "
                        "whole time limit); repeatable")
    p.add_argument("--baseline", type=Path, default=BASELINE, help="baseline file (case id -> outcome)")
    p.add_argument("--update-baseline", action="store_true",
                   help="write the outcomes of this run into the baseline (the cases not run keep theirs)")
    p.add_argument("--keep-worst", action="store_true",
                   help="with --update-baseline: keep the more severe of the old and the new outcome "
                        "(a case whose outcome varies from run to run, e.g. reading freed memory, "
                        "is recorded at its worst)")
    p.add_argument("--check", action="store_true", help="exit with status 1 if a case is worse than its baseline")
    p.add_argument("--write", type=Path, metavar="MARKDOWN", help="write the report, e.g. docs/reliability.md")
    p.add_argument("--json", type=Path, metavar="FILE", help="write every result as JSON")
    p.add_argument("--list", action="store_true", help="list the selected cases and exit")
    return p.parse_args(argv)


def command_line(args: argparse.Namespace, seed: int) -> str:
    """The command, as it would be typed from the repository's root (no machine paths)."""
    parts = ["python tests/reliability/run.py", f"--subset {args.subset}" if args.subset else "--all",
             f"--seed {seed}", f"--jobs {args.jobs}"]
    if args.generated:
        parts.append(f"--generated {args.generated}")
    if args.match:
        parts.append(f"--match {args.match!r}")
    if args.write:
        parts.append(f"--write {os.path.relpath(args.write.resolve(), runner.REPO)}")
    parts += [flag for flag, on in (("--update-baseline", args.update_baseline),
                                    ("--keep-worst", args.keep_worst)) if on]
    return " ".join(parts)


def main(argv=None) -> int:
    args = parse(argv)
    baseline = report.read_baseline(args.baseline) if args.baseline.is_file() else None
    seed = args.seed if args.seed is not None else (baseline["seed"] if baseline else 0)
    all_cases = case_set.generate(seed)
    selected = case_set.subset(all_cases, args.subset, seed) if args.subset else all_cases
    if args.match:
        selected = [c for c in selected if args.match in c.call]
    if args.ids:
        selected = [c for c in selected if c.id in set(args.ids)]
    drawn = []
    if args.generated:
        import generated_cases

        drawn = generated_cases.draw_cases(args.generated, seed)
        if args.match:
            drawn = [c for c in drawn if args.match in c.call]
    known = baseline["outcomes"] if baseline else {}
    skipped = [c for c in selected if known.get(c.id) in args.skip_baseline]
    selected = [c for c in selected if known.get(c.id) not in args.skip_baseline]
    selected += [c for c in drawn if c.id not in {s.id for s in selected}]
    if args.list:
        for c in selected:
            print(f"{c.id} [{c.category}] {c.call}  valid={c.valid} expect={list(c.expect)}")
        return 0
    print(f"{len(selected) - len(drawn)} of {len(all_cases)} cases (seed {seed})"
          + (f" and {len(drawn)} drawn by hypothesis" if drawn else "") + f", {args.jobs} jobs"
          + (f"; skipped {len(skipped)} whose baseline is {'/'.join(args.skip_baseline)}" if skipped else ""),
          flush=True)

    import fixtures
    from tqdm import tqdm

    tqdm.monitor_interval = 0  # no monitor thread in a process that forks
    fixtures.warm()
    tally = Counter()
    t0 = time.monotonic()
    # a log file (not a terminal) gets a line every 30 s, not every redraw
    with tqdm(total=len(selected), unit="case", dynamic_ncols=True,
              mininterval=0.1 if sys.stderr.isatty() else 30.0) as bar:
        def done(r: runner.Result) -> None:
            tally[r.outcome] += 1
            bar.update(1)
            bar.set_postfix_str(" ".join(f"{o}={n}" for o, n in tally.items() if o != "ok"), refresh=False)

        results = runner.run_cases(selected, args.jobs, on_result=done)
    seconds = time.monotonic() - t0
    print("\n".join(report.table_lines(results, "category", case_set.CATEGORIES)))
    print(f"\n{len(results)} cases in {seconds:.0f} s")
    worse = []
    if baseline:
        drawn_ids = {c.id for c in drawn}
        diff = report.compare([r for r in results if r.id not in drawn_ids], known)
        worse = diff["worse"]
        print(report.comparison_text(diff))
    if args.json:
        args.json.write_text(json.dumps([runner.as_dict(r) for r in results], indent=1) + "\n")
    if args.write:
        args.write.write_text(report.markdown(results, command_line(args, seed), seed, args.jobs, seconds,
                                             frozenset(c.id for c in drawn)))
        print(f"wrote {args.write}")
    if args.update_baseline:
        merged = dict(known)
        for r in (r for r in results if r.id not in {c.id for c in drawn}):
            old = merged.get(r.id)
            keep = args.keep_worst and old is not None and runner.SEVERITY[old] > runner.SEVERITY[r.outcome]
            merged[r.id] = old if keep else r.outcome
        valid_ids = {c.id for c in all_cases}
        kept = [runner.Result(i, "", "", "", None, o, "", 0.0) for i, o in merged.items() if i in valid_ids]
        report.write_baseline(args.baseline, kept, seed, command_line(args, seed))
        print(f"wrote {args.baseline} ({len(kept)} cases)")
    return 1 if args.check and worse else 0


if __name__ == "__main__":
    sys.exit(main())
