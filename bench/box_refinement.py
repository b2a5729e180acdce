"""Cost of a refined box per object, beside the default proposals, on rendered simulator frames.

    MUJOCO_GL=egl .venv/bin/python bench/box_refinement.py [--scenes 6] [--seed 1]
        [--repeat 5] [--json]

Frames: the generated evaluation scenes of ``--seed`` (their first pose each for static
scenes, every tenth camera frame of a drive), rendered once; objects: every cluster in view
(localisation of lcfusion's defaults). For each object the default proposals
(:func:`lcfusion.core.proposals.propose_boxes`, the baseline) and the refined box
(:func:`lcfusion.core.box_refinement.refine_box`) are timed in the same process, interleaved,
``--repeat`` times; the medians per object are reported, and the last line is JSON:
``{"objects", "frames", "proposals_ms", "refined_ms", "refined_ms_p95", "cpus"}``.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from lcfusion.adapters.sim import scene_generator
from lcfusion.adapters.sim.truth_frames import truth_frames
from lcfusion.app.localisation import localiser_for
from lcfusion.core.box_refinement import refine_box
from lcfusion.core.clustering import ClusteringConfig
from lcfusion.core.proposals import ProposalConfig, propose_boxes


def main() -> None:
    """Run the benchmark and print its figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=6)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--repeat", type=int, default=5)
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
        "cpus": os.cpu_count(),
    }
    if not args.json:
        print(
            f"{result['objects']} objects in {frames} frames: default proposals "
            f"{result['proposals_ms']:.3f} ms, refined box {result['refined_ms']:.2f} ms "
            f"(p95 {result['refined_ms_p95']:.2f} ms) per object"
        )
    print(json.dumps(result))


if __name__ == "__main__":
    main()
