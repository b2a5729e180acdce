"""Writing a demo run's report (the third part of the demo): JSON, Markdown, CSV and figures.

Files, in the output folder:

* ``report.json`` — the interface contract: ``{"goal_reached": bool, "final_pose": [x, y,
  theta], "stops": [{"label", "t_start", "t_end", "distance_m", "image"}], "collisions": int,
  "sim_seconds": float, "wall_seconds": float}`` (metres, radians, sim seconds; ``image`` is
  relative to the folder);
* ``report.md`` — one page: the checks of :mod:`lcfusion.app.demo.scoring` and every figure;
* ``trajectory.csv`` — ``t_s,x_m,y_m,theta_rad,v_mps,omega_radps,mode`` per control step;
* ``trajectory.png``, ``pose.png``, ``velocity.png`` — the thesis' Figs. 4.7, 4.9-4.11.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from lcfusion.adapters.render.plots import plot_mission
from lcfusion.adapters.sim.maps import scenario_map
from lcfusion.adapters.sim.scenario import Scenario
from lcfusion.app.demo.run import DemoRun
from lcfusion.app.demo.scoring import Score
from lcfusion.app.mission import MissionResult, write_trajectory_csv
from lcfusion.core.types import Pose2D
from lcfusion.core.world_map import MapMarker

__all__ = ["FIGURES", "DemoResult", "report_json", "report_markdown", "write_report"]

#: The demo's figure files: the map with the path, x/y/θ and v/ω over time.
FIGURES = ("trajectory.png", "pose.png", "velocity.png")
_MAP_PNG, _POSE_PNG, _VELOCITY_PNG = FIGURES


@dataclass
class DemoResult:
    """The outcome of a demo run.

    Attributes:
        report: the ``report.json`` document.
        run: what the run produced (mission result, detections seen, stop positions).
        score: every check, and the per-object and accuracy figures.
        files: every file written, relative to the output folder.
    """

    report: dict[str, object]
    run: DemoRun
    score: Score
    files: list[str] = field(default_factory=list)

    @property
    def mission(self) -> MissionResult:
        """The mission's own result (trajectory, stops, end reason)."""
        return self.run.mission

    @property
    def passed(self) -> bool:
        """Whether every check of the report passed."""
        return self.score.passed


def report_json(mission: MissionResult, wall_s: float) -> dict[str, object]:
    """The ``report.json`` document of a mission (see the module docstring)."""
    pose = mission.final_pose
    return {
        "goal_reached": mission.goal_reached,
        "final_pose": [pose.x_m, pose.y_m, pose.theta_rad] if pose is not None else None,
        "stops": [
            {
                "label": stop.label,
                "t_start": stop.t_start,
                "t_end": stop.t_end,
                "distance_m": stop.distance_m,
                "image": stop.image,
            }
            for stop in mission.stops
        ],
        "collisions": mission.collisions,
        "sim_seconds": mission.sim_seconds,
        "wall_seconds": wall_s,
    }


def _mark(ok: bool) -> str:
    return "PASS" if ok else "FAIL"


def report_markdown(scenario: Scenario, result: DemoResult, video: bool) -> str:
    """``report.md``: the checks as a table, the stops, and the figures."""
    report, run = result.report, result.run
    mission = run.mission
    lines = [f"# lcfusion demo: {scenario.name}", "", scenario.description, ""]
    lines += ["| check | result | detail |", "|---|---|---|"]
    lines += [
        f"| {check.name} | **{_mark(check.passed)}** | {check.detail} |"
        for check in result.score.checks
    ]
    lines += [
        "",
        f"Overall: **{_mark(result.passed)}**. Sim time {report['sim_seconds']:.1f} s, wall time "
        f"{report['wall_seconds']:.1f} s; {run.frames} camera frames processed, "
        f"{run.classifier_calls} classifier forward passes.",
        "",
        "## Stops",
        "",
    ]
    for index, stop in enumerate(mission.stops):
        lines.append(
            f"{index}. **{stop.label}** (score {stop.score:.2f}) at {stop.distance_m:.2f} m, "
            f"t = {stop.t_start:.1f}–{stop.t_end:.1f} s"
        )
        if stop.image:
            lines += [
                "",
                f"![stop {index}]({stop.image}) ![clusters {index}](clusters/stop_{index:02d}.png)",
                "",
            ]
    if not mission.stops:
        lines.append("No stop.")
    lines += [
        "",
        "## Trajectory",
        "",
        f"![trajectory]({_MAP_PNG})",
        "",
        f"![x, y, θ over time]({_POSE_PNG})",
        "",
        f"![v, ω over time]({_VELOCITY_PNG})",
        "",
        "Data: `trajectory.csv`, `detections.jsonl`, `report.json`"
        + (", camera video `camera.mp4`." if video else "."),
        "",
    ]
    return "\n".join(lines)


def write_report(out: Path, scenario: Scenario, result: DemoResult, video: bool) -> list[str]:
    """Write ``trajectory.csv``, the figures, ``report.json`` and ``report.md`` into ``out``.

    Returns the files written, relative to ``out``.
    """
    mission = result.run.mission
    write_trajectory_csv(out / "trajectory.csv", mission.trajectory)
    seen = [MapMarker(*item.world_xy_m, item.detection.label) for item in result.run.seen]
    start, goal = scenario.robot.start, scenario.mission.goal
    plot_mission(
        out,
        FIGURES,
        scenario_map(scenario),
        mission.trajectory,
        start=Pose2D(start.x_m, start.y_m, start.theta_rad),
        goal=Pose2D(goal.x_m, goal.y_m, goal.theta_rad),
        goal_tolerance_m=goal.position_tolerance_m,
        stops=mission.stops,
        detections=seen,
        title=f"{scenario.name}: trajectory",
    )
    (out / "report.json").write_text(json.dumps(result.report, indent=2) + "\n")
    (out / "report.md").write_text(report_markdown(scenario, result, video))
    return ["trajectory.csv", *FIGURES, "report.json", "report.md"]
