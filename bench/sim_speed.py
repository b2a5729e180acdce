"""Simulator speed: 60 s of sim time with the laser at 30 Hz, the camera at 10 Hz and the
detector (EfficientNet-Lite0) on every camera frame, timed on the wall clock.

    MUJOCO_GL=egl .venv/bin/python bench/sim_speed.py [--seconds 60] [--parallel] [--json]
        [--repeat 3] [--scenario thesis_lab] [--out DIR]

The robot patrols the scenario — start → goal → start → … — with lcfusion's controller
(:func:`lcfusion.app.mission.run_mission`, one leg per goal) until the sim-time budget is
spent, so every second of the budget is driving and detecting. Stops at objects of interest
are disabled (a dwell skips detection); everything else is the demo's own machinery
(:class:`lcfusion.app.demo.run.SimRecorder`: rendering, laser, pipeline, classifier, logs; with
``--out`` also the MP4 video). ``--parallel`` runs the detector on a worker thread instead of
in the control loop. The machine may be shared, so the run is repeated (``--repeat``, 3) and
the fastest reported, with the load average before the first. The last line is JSON:
``{"sim_seconds", "wall_seconds", "wall_seconds_all", "frames", "classifier_calls", "scans",
"legs", "real_time_factor", "parallel", "cpus", "load_average_before"}``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

from lcfusion.adapters.classifiers import load_classifier
from lcfusion.adapters.formats.jsonl import JsonlDetectionSink
from lcfusion.adapters.render.video import VideoWriter
from lcfusion.adapters.sim import MujocoSimulator, load_scenario
from lcfusion.app.bootstrap import build_pipeline
from lcfusion.app.demo import DemoParts, detector_config_for, mission_config_for
from lcfusion.app.demo.run import SimRecorder
from lcfusion.app.mission import InterestConfig, run_mission


def patrol(
    scenario_name: str, seconds: float, parallel: bool, threads: int, out: Path | None
) -> dict[str, float | int]:
    """Patrol ``scenario_name`` for ``seconds`` of sim time; the run's figures."""
    scenario = load_scenario(scenario_name)
    classifier = load_classifier("efficientnet_lite0", threads=threads)
    config = detector_config_for(scenario)
    base = mission_config_for(scenario)
    no_stops = InterestConfig(labels=scenario.interest_labels, max_distance_m=1e-6)
    start, goal = scenario.robot.start, scenario.mission.goal
    legs = [(goal.x_m, goal.y_m, goal.theta_rad), (start.x_m, start.y_m, start.theta_rad)]
    with tempfile.TemporaryDirectory() as scratch:
        folder = out if out is not None else Path(scratch)
        wall_start = time.perf_counter()
        with MujocoSimulator(scenario, duration_s=seconds) as sim:
            camera = sim.camera_model
            parts = DemoParts(
                scenario=scenario,
                sim=sim,
                pipeline=build_pipeline(camera, sim.extrinsic, config, classifier),
                sink=JsonlDetectionSink(folder / "detections.jsonl"),
                video=(
                    VideoWriter(
                        folder / "camera.mp4",
                        scenario.camera.rate_hz,
                        (camera.width_px, camera.height_px),
                    )
                    if out is not None
                    else None
                ),
                out_dir=folder,
            )
            recorder = SimRecorder(parts, parallel)
            scans = leg = 0
            while sim.now() < seconds - sim.laser_period_s:
                mission = base.model_copy(
                    update={
                        "goal": legs[leg % 2],
                        "interest": no_stops,
                        "timeout_s": seconds - sim.now(),
                    }
                )
                result = run_mission(
                    recorder, sim, sim, mission, detector=recorder, on_step=recorder.on_step
                )
                scans += len(result.trajectory)
                leg += 1
            recorder.close()
            sim_seconds = sim.now()
        wall = time.perf_counter() - wall_start
    return {
        "sim_seconds": round(sim_seconds, 2),
        "wall_seconds": round(wall, 2),
        "frames": recorder.run.frames,
        "classifier_calls": recorder.run.classifier_calls,
        "scans": scans,
        "legs": leg,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="sim-time budget (60)")
    parser.add_argument("--scenario", default="thesis_lab", help="scenario to patrol")
    parser.add_argument("--parallel", action="store_true", help="detector on a worker thread")
    parser.add_argument("--threads", type=int, default=1, help="classifier threads (1)")
    parser.add_argument("--repeat", type=int, default=3, help="runs; the fastest is reported")
    parser.add_argument("--out", type=Path, help="also write logs and the video here")
    parser.add_argument("--json", action="store_true", help="print only the JSON line")
    args = parser.parse_args()

    load_before = os.getloadavg()[0]
    runs = [
        patrol(args.scenario, args.seconds, args.parallel, args.threads, args.out)
        for _ in range(args.repeat)
    ]
    walls = sorted(float(run["wall_seconds"]) for run in runs)
    best = min(runs, key=lambda run: run["wall_seconds"])
    figures = {
        **best,
        "wall_seconds_all": walls,
        "real_time_factor": round(float(best["sim_seconds"]) / float(best["wall_seconds"]), 2),
        "parallel": args.parallel,
        "cpus": len(os.sched_getaffinity(0)),
        "load_average_before": round(load_before, 2),
    }
    if not args.json:
        print(
            f"{best['sim_seconds']} s of sim ({best['scans']} scans at 30 Hz, {best['frames']} "
            f"camera frames detected, {best['classifier_calls']} forward passes, {best['legs']} "
            f"legs) in {best['wall_seconds']} s wall (fastest of {walls}) on {figures['cpus']} "
            f"CPUs, {'parallel' if args.parallel else 'serial'} detector, load average "
            f"{figures['load_average_before']} before: {figures['real_time_factor']}x real time",
            file=sys.stderr,
        )
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
