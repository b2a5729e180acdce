"""Every picture lcfusion draws, one implementation each.

* :mod:`.overlay` — on camera images (OpenCV): the projected scan coloured by range, the
  detections (boxes, proposals, label, probability, distance, cluster spans), a caption band.
* :mod:`.topdown` — the top-down view of a clustered scan (OpenCV raster, a few ms a picture).
* :mod:`.plots` — navigation figures as PNG (matplotlib): the map with paths, stops and
  detected objects, x/y/θ and v/ω over time.
* :mod:`.eval_plots` — an evaluation's figures (matplotlib): confusion matrix, box-IoU
  histogram, distance error against range, precision/recall per class; and the gallery
  frame (ground-truth and chosen boxes on the image, OpenCV).
* :mod:`.video` — the MP4 writer (OpenCV ``mp4v``).
* :mod:`.live_view` — the demo's live matplotlib window.
* :mod:`.style` — the colours and text they share.

Images are RGB uint8 H×W×3 in and out. This package is the only one that imports matplotlib
(inside the functions that draw with it, so importing the package stays light). It depends on
``lcfusion.core`` only: worlds arrive as :class:`~lcfusion.core.world_map.WorldMap` (the
simulators convert theirs in :mod:`lcfusion.adapters.sim.maps`) with
:class:`~lcfusion.core.world_map.MapMarker` points on them. Everything here is a function (or
the :class:`VideoWriter` the composition root builds), so services call it directly. The app
layer (and benchmarks and examples) import it; no other adapter does.
"""

from __future__ import annotations

from lcfusion.adapters.render.eval_plots import (
    CHOSEN_BOX_COLOUR,
    GALLERY_BAND_PX,
    TRUTH_BOX_COLOUR,
    draw_gallery_frame,
    plot_class_precision_recall,
    plot_confusion,
    plot_distance_error,
    plot_iou_histogram,
)
from lcfusion.adapters.render.live_view import open_live_view
from lcfusion.adapters.render.overlay import (
    CAPTION_HEIGHT_PX,
    annotate_detections,
    draw_caption,
    draw_projected_scan,
    draw_scan_overlay,
    project_scan,
)
from lcfusion.adapters.render.plots import (
    StopLike,
    plot_map,
    plot_mission,
    plot_pose,
    plot_success_by_difficulty,
    plot_velocity,
)
from lcfusion.adapters.render.style import PALETTE, cluster_colour, range_colours
from lcfusion.adapters.render.topdown import draw_topdown
from lcfusion.adapters.render.video import VideoWriter

__all__ = [
    "CAPTION_HEIGHT_PX",
    "CHOSEN_BOX_COLOUR",
    "GALLERY_BAND_PX",
    "PALETTE",
    "TRUTH_BOX_COLOUR",
    "StopLike",
    "VideoWriter",
    "annotate_detections",
    "cluster_colour",
    "draw_caption",
    "draw_gallery_frame",
    "draw_projected_scan",
    "draw_scan_overlay",
    "draw_topdown",
    "open_live_view",
    "plot_class_precision_recall",
    "plot_confusion",
    "plot_distance_error",
    "plot_iou_histogram",
    "plot_map",
    "plot_mission",
    "plot_pose",
    "plot_success_by_difficulty",
    "plot_velocity",
    "project_scan",
    "range_colours",
]
