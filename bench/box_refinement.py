"""Cost of a refined box per object, beside the default proposals, on rendered simulator frames.

    MUJOCO_GL=egl .venv/bin/python bench/box_refinement.py [--scenes 6] [--seed 1]
        [--repeat 5] [--frames 150] [--json]

Frames: the generated evaluation scenes of ``--seed`` (their first pose each for static
scenes, every tenth camera frame of a drive), rendered once; objects: every cluster in view
(localisation of lcfusion's defaults). For each object the default proposals
(:func:`lcfusion.core.proposals.propose_boxes`, the baseline) and the refined box
(:func:`lcfusion.core.box_refinement.refine_box`) are timed in the same process, interleaved,
``--repeat`` times; the medians per object are reported.

End to end (``--frames``, 0 to skip): ``bench/run.py``'s frame (640×480 photo, LMS200 scan,
the thesis rig) through two pipelines that share one classifier, the default (refined box)
and ``proposals.mode: thesis`` (the voted box), interleaved frame by frame; their median
frame times give the rates and the refined default's share of the voted one's rate.

The last line is JSON: ``{"objects", "frames", "proposals_ms", "refined_ms",
"refined_ms_p95", "end_to_end_hz": {"refined", "voted", "ratio"}, "cpus"}``.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np
from run import CAMERAS, EXTRINSIC, frame_image, lms200_scan

from lcfusion.adapters.sim import scene_generator
from lcfusion.adapters.sim.truth_frames import truth_frames
from lcfusion.app.bootstrap import build_classifier
from lcfusion.app.config import ModelConfig
from lcfusion.app.localisation import localiser_for
from lcfusion.app.pipeline import DetectionPipeline, PipelineConfig
from lcfusion.core.box_refinement import refine_box
from lcfusion.core.clustering import ClusteringConfig
from lcfusion.core.proposals import ProposalConfig, propose_boxes


def end_to_end_hz(frames: int) -> dict[str, float]:
    """Rates (Hz) of the refined default and the voted box on one frame, interleaved."""
    camera = CAMERAS["640x480"]
    image, scan = frame_image(camera), lms200_scan()
    classifier = build_classifier(ModelConfig(threads=2))
    pipelines = {
        mode: DetectionPipeline(
            classifier,
            camera,
            EXTRINSIC,
            PipelineConfig.model_validate({"proposals": {"mode": mode}}),
        )
        for mode in ("refined", "thesis")
    }
    totals: dict[str, list[float]] = {mode: [] for mode in pipelines}
    for index in range(frames + 3):
        for mode, pipeline in pipelines.items():
            total = pipeline.detect(scan, image).timing_ms["total"]
            if index >= 3:  # the first frames warm up
                totals[mode].append(total)
    refined = 1e3 / float(np.median(totals["refined"]))
    voted = 1e3 / float(np.median(totals["thesis"]))
    return {"refined": refined, "voted": voted, "ratio": refined / voted}


def main() -> None:
    """Run the benchmark and print its figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=6)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--frames", type=int, default=150, help="end-to-end frames (150)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()

    catalogue = scene_generator.default_catalogue()
    localise = localiser_for("auto")
    proposals = ProposalConfig()
    objects = []
    frames = 0
    for index in range(args.scenes):
        scene = scene_generator.generate_scene(index, args.seed, catalogue)
        period = 1.0 / scene.scenario.camera.rate_hz
        poses = (
            scene.poses
            if scene.mode == "static"
            else scene_generator.drive_path(scene.poses[0], scene.drive, period)[::10]
        )
        for item in truth_frames(scene.scenario, poses):
            frame = item.frame
            assert frame.image is not None
            assert frame.camera is not None
            assert frame.extrinsic is not None
            frames += 1
            clusters = localise(frame.scan, frame.extrinsic, frame.camera, ClusteringConfig())
            objects += [
                (cluster, frame.image, frame.camera, frame.extrinsic)
                for cluster in clusters
                if cluster.pixel_span_u is not None
            ]
    base_ms = np.zeros((args.repeat, len(objects)))
    refined_ms = np.zeros((args.repeat, len(objects)))
    for r in range(args.repeat):
        for i, (cluster, image, camera, extrinsic) in enumerate(objects):
            start = time.perf_counter()
            propose_boxes(cluster, camera, extrinsic, proposals)
            middle = time.perf_counter()
            refine_box(cluster, image, camera, extrinsic, proposals.laser_height_m)
            end = time.perf_counter()
            base_ms[r, i] = (middle - start) * 1e3
            refined_ms[r, i] = (end - middle) * 1e3
    per_object_base = np.median(base_ms, axis=0)
    per_object_refined = np.median(refined_ms, axis=0)
    result = {
        "objects": len(objects),
        "frames": frames,
        "proposals_ms": float(np.median(per_object_base)),
        "refined_ms": float(np.median(per_object_refined)),
        "refined_ms_p95": float(np.percentile(per_object_refined, 95)),
        "end_to_end_hz": end_to_end_hz(args.frames) if args.frames > 0 else None,
        "cpus": os.cpu_count(),
    }
    if not args.json:
        print(
            f"{result['objects']} objects in {frames} frames: default proposals "
            f"{result['proposals_ms']:.3f} ms, refined box {result['refined_ms']:.2f} ms "
            f"(p95 {result['refined_ms_p95']:.2f} ms) per object"
        )
        rates = result["end_to_end_hz"]
        if isinstance(rates, dict):
            print(
                f"end to end, closest object: refined {rates['refined']:.1f} Hz, voted box "
                f"{rates['voted']:.1f} Hz ({rates['ratio']:.3f} of its rate)"
            )
    print(json.dumps(result))


if __name__ == "__main__":
    main()
