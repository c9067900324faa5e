"""The outputs of the paper's study (``bimanual reproduce``): the figures of
``paper_figures``, motion.gif, summary.json and report.md."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Callable

from bimanual.report import animation, paper_figures, paper_markdown
from bimanual.report.io import write_summary, write_text

FIGURES = paper_figures.FIGURES
OUTPUTS = FIGURES + ("motion.gif", "summary.json", "report.md")


def write_motion(logs: dict, settings, out: Path) -> str:
    """motion.gif: case 1's arms and object along the triangle."""
    title = f"case 1, variant '{settings.name}': the arms carry the object along the triangle"
    animation.planar_motion(logs["case1"], settings.system(), settings.reference(),
                            Path(out) / "motion.gif", settings.gif_frames, settings.gif_dpi, title)
    return "motion.gif"


def write_figures(summary: dict, logs: dict, settings, out: Path,
                  tick: Callable[[str], None] | None = None) -> list[str]:
    """Every figure and motion.gif; ``tick(name)`` after each."""
    files = paper_figures.write(summary, logs, Path(out), settings.figure_dpi, tick)
    files.append(write_motion(logs, settings, out))
    if tick is not None:
        tick("motion.gif")
    return files


def write_report(summary: dict, logs: dict, settings, out: Path, wall_time_s: float | None = None) -> Path:
    return write_text(paper_markdown.build(summary, logs, settings, wall_time_s), Path(out) / "report.md")


def write_all(summary: dict, logs: dict, settings, out: Path, tick: Callable[[str], None] | None = None,
              started: float | None = None) -> list[str]:
    """``OUTPUTS`` into ``out``: figures, motion.gif, summary.json, report.md (``tick(name)`` after
    each). ``started``: a ``time.perf_counter()`` reading; summary["wall_time_s"] is then the time
    since, recorded before summary.json is written."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files = write_figures(summary, logs, settings, out, tick)
    wall = None
    if started is not None:
        wall = summary["wall_time_s"] = time.perf_counter() - started
    write_summary(summary, out)
    if tick is not None:
        tick("summary.json")
    write_report(summary, logs, settings, out, wall)
    if tick is not None:
        tick("report.md")
    return files + ["summary.json", "report.md"]
