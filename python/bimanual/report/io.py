"""Writing a report's text files: summary.json and markdown."""

from __future__ import annotations

import json
from pathlib import Path


def write_text(text: str, path: Path) -> Path:
    """Write ``text`` to ``path`` with one final newline."""
    path = Path(path)
    path.write_text(text.rstrip("\n") + "\n")
    return path


def write_summary(summary: dict, out: Path) -> Path:
    """out/summary.json, indented."""
    return write_text(json.dumps(summary, indent=2), Path(out) / "summary.json")
