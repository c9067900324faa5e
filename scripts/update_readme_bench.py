#!/usr/bin/env python3
"""Regenerate the README's performance section from `bimanual bench --json FILE`.

    bimanual bench --json results/bench.json        # (or python -m bimanual.bench --json ...)
    python scripts/update_readme_bench.py results/bench.json [--readme README.md]

Replaces the text between the markers <!-- bench:begin --> and <!-- bench:end --> in the README
with the machine, the versions and the table of that run (bimanual.bench.output.readme_section).
It loads python/bimanual/bench/output.py by path (that module imports only the standard library
and numpy), so it needs neither the compiled core nor an install.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def load_output():
    spec = importlib.util.spec_from_file_location(
        "bimanual_bench_output", ROOT / "python" / "bimanual" / "bench" / "output.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up while it executes
    spec.loader.exec_module(module)
    return module


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("json", help="output of `bimanual bench --json FILE`")
    parser.add_argument("--readme", default=str(ROOT / "README.md"),
                        help="the README to update (default: the repository's README.md)")
    parser.add_argument("--print", action="store_true",
                        help="print the section instead of writing the README")
    args = parser.parse_args(argv)
    output = load_output()
    doc = json.loads(Path(args.json).read_text())
    if args.print:
        print(output.readme_section(doc))
        return 0
    try:
        output.update_readme(Path(args.readme), doc)
    except ValueError as e:
        print(f"update_readme_bench: {e}", file=sys.stderr)
        return 1
    print(f"updated {args.readme} from {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
