"""Reports of runs: figures, animations, summary.json and report.md (one function per section).

- ``paper``: the study of [Shahbazi] section IV (``bimanual reproduce``): ``paper.write_all``;
  its pieces ``paper_figures``, ``paper_markdown`` and ``animation.planar_motion``.
- ``scenario``: one scenario run (``bimanual simulate``): ``scenario.write_all``; its pieces
  ``scenario_figures``, ``scenario_markdown`` and ``animation.scenario_motion``.
- ``style``: the one matplotlib setup, number formatters and labels; ``io``: text files.

The reports read ``bimanual.sim`` logs and ``bimanual.study`` summaries; nothing below imports
this package.
"""

from bimanual.report.paper import FIGURES, OUTPUTS  # noqa: E402  (the paper study's file names)

__all__ = ["FIGURES", "OUTPUTS"]
