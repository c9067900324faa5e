"""The outputs of one scenario run (``bimanual simulate``): figures, the animation, summary.json
and report.md."""

from __future__ import annotations

import time
from pathlib import Path

from bimanual.report import animation, scenario_figures, scenario_markdown
from bimanual.report.io import write_summary, write_text
from bimanual.sim.log import Log
from bimanual.sim.metrics import SETTLE_S
from bimanual.sim.setup import Setup

#: Animation frames in the short (test) mode, and the MuJoCo image size [px] (short, normal).
SHORT_FRAMES = 8
IMAGE_SIZE = {True: (200, 150), False: (400, 300)}


def write_figures(summary: dict, log: Log, setup: Setup, out: Path, short: bool = False,
                  video: bool = True, frames: int = 60, weld_grid: dict | None = None) -> list[str]:
    """The figures and (``video``) the animation; sets summary["animation"] = {file, renderer}."""
    dpi = 60 if short else 110
    files = scenario_figures.write(summary, log, setup.system.joint_names, out, dpi, SETTLE_S,
                                   weld_grid)
    if video:
        written, which = animation.scenario_motion(
            log, setup, out, SHORT_FRAMES if short else frames, IMAGE_SIZE[bool(short)],
            dpi=60 if short else 100)
        summary["animation"] = {"file": written[0], "renderer": which}
        files += written
    return files


def write_all(summary: dict, log: Log, setup: Setup, facts: dict, out: Path, short: bool = False,
              video: bool = True, frames: int = 60, weld_grid: dict | None = None,
              started: float | None = None) -> list[str]:
    """Figures, animation, summary.json and report.md into ``out``. ``facts``: see
    ``scenario_markdown``; ``frames``: the scenario's gif_frames; ``weld_grid``: {"dmax",
    "steps_s"} of the weld study; ``started``: a ``time.perf_counter()`` reading, to record
    summary["wall_time_s"]. Returns the files written."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files = write_figures(summary, log, setup, out, short, video, frames, weld_grid)
    if started is not None:
        summary["wall_time_s"] = time.perf_counter() - started
    write_summary(summary, out)
    write_text(scenario_markdown.build(summary, log, setup, facts, files, SETTLE_S), out / "report.md")
    return files + ["summary.json", "report.md"]
