"""``lcfusion demo``: the thesis' proof of concept, run in the MuJoCo simulator, in three parts.

* :mod:`~lcfusion.app.demo.run` — running a scenario's mission and recording it (detections,
  stop captures, video, bag);
* :mod:`~lcfusion.app.demo.scoring` — the pass rules, each stated once, as pure functions over
  what was recorded;
* :mod:`~lcfusion.app.demo.report` — ``report.json``, ``report.md``, ``trajectory.csv`` and the
  figures.

:func:`lcfusion.app.bootstrap.run_demo` builds the parts (simulator, pipeline, recorders) and
runs the three in turn. Only ``lcfusion.app`` (bootstrap, CLI) imports this package.
"""

from __future__ import annotations

from lcfusion.app.demo.report import DemoResult, report_json, report_markdown, write_report
from lcfusion.app.demo.run import (
    DemoOptions,
    DemoParts,
    DemoRun,
    SeenDetection,
    detector_config_for,
    mission_config_for,
    run_scenario,
)
from lcfusion.app.demo.scoring import Check, ObjectCheck, Score, score_run

__all__ = [
    "Check",
    "DemoOptions",
    "DemoParts",
    "DemoResult",
    "DemoRun",
    "ObjectCheck",
    "Score",
    "SeenDetection",
    "detector_config_for",
    "mission_config_for",
    "report_json",
    "report_markdown",
    "run_scenario",
    "score_run",
    "write_report",
]
