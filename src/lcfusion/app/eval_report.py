"""Writing an evaluation's report: ``metrics.json``, ``report.md``, plots and the worst frames.

Files, in the output folder:

* ``metrics.json`` — ``{"command", "catalogue", "match", "scenes": [{"name", "kind", "frames"}],
  "wall_seconds", "workers", "presets": {name: {<headline figures>, "per_class": {label:
  {"precision", "recall", "f1", "objects", "detections"}}, "confusion": {"truth",
  "predicted", "counts"}, "config": <detector settings>}}}`` (figures as in
  :mod:`lcfusion.core.detection_metrics`, the tracking ones as in
  :mod:`lcfusion.core.tracking_metrics`; ``null`` where undefined; ``wall_seconds`` and
  ``workers`` say how long the scenes took and how many ran at once);
* ``report.md`` — one line per preset, its tracks' figures, the per-class figures, the plots
  and the gallery;
* ``plots/`` — ``confusion_<preset>.png``, ``iou_histogram.png``, ``distance_error.png``,
  ``class_precision_recall.png``;
* ``gallery/`` — ``<preset>_<k>.png``: the worst frames with the ground-truth box (green) and
  the chosen box.
"""

from __future__ import annotations

import json
from pathlib import Path

from lcfusion.adapters.formats.image import save_image_rgb
from lcfusion.adapters.render.eval_plots import (
    draw_gallery_frame,
    plot_class_precision_recall,
    plot_confusion,
    plot_distance_error,
    plot_iou_histogram,
)
from lcfusion.app.evaluation import EvalResult
from lcfusion.core.detection_metrics import DetectionMetrics, MatchConfig

__all__ = ["metrics_document", "report_markdown", "write_eval_report"]


def metrics_document(
    result: EvalResult, match: MatchConfig, command: str, catalogue: str = ""
) -> dict[str, object]:
    """The ``metrics.json`` document (module docstring); ``catalogue`` names the photos used."""
    presets: dict[str, object] = {}
    configs = {p.name: p.config.model_dump(mode="json") for p in result.presets}
    headline = result.headline()
    for name, metrics in result.metrics.items():
        presets[name] = {
            **headline[name],
            "per_class": {
                label: {
                    "precision": c.precision,
                    "recall": c.recall,
                    "f1": c.f1,
                    "objects": c.objects,
                    "detections": c.detections,
                }
                for label, c in metrics.per_class.items()
            },
            "confusion": {
                "truth": list(metrics.confusion.truth),
                "predicted": list(metrics.confusion.predicted),
                "counts": metrics.confusion.counts.tolist(),
            },
            "config": configs.get(name),
        }
    return {
        "command": command,
        "catalogue": catalogue,
        "match": {
            "tolerance_m": match.tolerance_m,
            "min_visible_fraction": match.min_visible_fraction,
            "min_in_frame_fraction": match.min_in_frame_fraction,
        },
        "scenes": [{"name": n, "kind": k, "frames": f} for n, k, f in result.scenes],
        "wall_seconds": result.wall_s,
        "workers": result.workers,
        "presets": presets,
    }


def _fmt(value: float | None, digits: int = 3) -> str:
    return "–" if value is None else f"{value:.{digits}f}"


def _pct(value: float | None) -> str:
    return "–" if value is None else f"{100.0 * value:.1f} %"


def _row(name: str, m: DetectionMetrics) -> str:
    cells = [
        name,
        _fmt(m.precision),
        _fmt(m.recall),
        _fmt(m.f1),
        _fmt(m.label_accuracy),
        f"{_fmt(m.distance_error_m_median)} / {_fmt(m.distance_error_m_p95)}",
        f"{_fmt(m.bearing_error_deg_median, 2)} / {_fmt(m.bearing_error_deg_p95, 2)}",
        _fmt(m.box_iou_mean),
        _pct(m.box_iou_ge_0_5),
        _pct(m.box_iou_ge_0_7),
        _fmt(m.label_changes_per_min, 2),
        f"{_fmt(m.timing_ms_median, 1)} / {_fmt(m.timing_ms_p95, 1)}",
        f"{m.true_positives} / {m.false_positives} / {m.misses}",
    ]
    return "| " + " | ".join(cells) + " |"


_HEADER = (
    "| preset | precision | recall | F1 | label accuracy | distance error m (median / p95) "
    "| bearing error ° (median / p95) | box IoU mean | IoU ≥ 0.5 | IoU ≥ 0.7 "
    "| label changes / min | ms per frame (median / p95) | TP / FP / missed |\n"
    "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
)


def _tracks_section(result: EvalResult) -> list[str]:
    """The tracks' figures per preset (nothing when the evaluation did not track)."""
    if not result.tracking:
        return []
    lines = [
        "## Tracks",
        "",
        "Each preset tracks its clusters in the odometry frame; a confirmed track matches an "
        "object the laser sees when it lies within 0.3 m of its footprint (tracks on the walls "
        "that match nothing are left out). Label figures: the detections' own (per frame) and "
        "their tracks' vote.",
        "",
        "| preset | MOTA | MOTP m | IDF1 | id switches | label accuracy (per frame → tracks) "
        "| label changes / min (per frame → tracks) |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for name, m in result.metrics.items():
        t = result.tracking.get(name)
        if t is None:
            continue
        lines.append(
            f"| {name} | {_fmt(t.mota)} | {_fmt(t.motp_m, 4)} | {_fmt(t.idf1)} | {t.switches} "
            f"| {_fmt(m.label_accuracy)} → {_fmt(m.track_label_accuracy)} "
            f"| {_fmt(m.label_changes_per_min, 2)} → {_fmt(m.track_label_changes_per_min, 2)} |"
        )
    return [*lines, ""]


def report_markdown(
    result: EvalResult,
    match: MatchConfig,
    command: str,
    gallery_files: dict[str, list[str]],
    catalogue: str = "",
) -> str:
    """The ``report.md`` page."""
    frames = sum(f for _, _, f in result.scenes)
    kinds = sorted({k for _, k, _ in result.scenes})
    first = next(iter(result.metrics.values()), None)
    lines = [
        "# Detection evaluation against ground truth",
        "",
        f"`{command}` — {len(result.scenes)} scenes ({', '.join(kinds) or 'none'}), "
        f"{frames} camera frames, {first.objects if first else 0} objects that count, "
        f"{result.wall_s:.1f} s wall on {result.workers} worker"
        + ("s." if result.workers > 1 else ".")
        + (f" Photos: {catalogue}." if catalogue else ""),
        "",
        "A detection matches an object when its cluster's centroid lies within "
        f"{match.tolerance_m} m of the object's footprint (one detection per object); an "
        f"object counts when ≥ {match.min_visible_fraction:.0%} of its in-image silhouette is "
        f"unoccluded and ≥ {match.min_in_frame_fraction:.0%} of it is in the image; detections on "
        "distractors (label `none`) are false positives. Definitions: `docs/evaluation.md`.",
        "",
        _HEADER,
        *(_row(name, m) for name, m in result.metrics.items()),
        "",
        *_tracks_section(result),
        "## Per class",
        "",
    ]
    for name, m in result.metrics.items():
        lines += [
            f"### {name}",
            "",
            "| class | object-frames | detections reporting it | precision | recall |",
            "|---|---:|---:|---:|---:|",
        ]
        lines += [
            f"| {label} | {c.objects} | {c.detections} | {_fmt(c.precision)} | {_fmt(c.recall)} |"
            for label, c in m.per_class.items()
        ]
        lines.append("")
    lines += ["## Plots", ""]
    lines += [f"![confusion {name}](plots/confusion_{name}.png)" for name in result.metrics]
    lines += [
        "![box IoU](plots/iou_histogram.png)",
        "![distance error](plots/distance_error.png)",
        "![precision and recall per class](plots/class_precision_recall.png)",
        "",
        "## Worst frames",
        "",
    ]
    for name, files in gallery_files.items():
        lines.append(f"### {name}")
        lines.append("")
        for item, file in zip(result.gallery[name], files, strict=True):
            lines.append(f"- `{item.scene}` t = {item.stamp_s:.2f} s: {item.caption} ({file})")
            lines.append(f"  ![{item.object_id}]({file})")
        lines.append("")
    return "\n".join(lines)


def write_eval_report(
    out_dir: Path, result: EvalResult, match: MatchConfig, command: str, catalogue: str = ""
) -> list[str]:
    """Write every report file into ``out_dir``; returns their paths relative to it.

    ``catalogue`` says which photos textured the generated scenes (empty: not stated).
    """
    plots = out_dir / "plots"
    gallery = out_dir / "gallery"
    plots.mkdir(parents=True, exist_ok=True)
    gallery.mkdir(parents=True, exist_ok=True)
    files: list[str] = []
    for name, metrics in result.metrics.items():
        confusion = metrics.confusion
        plot_confusion(
            plots / f"confusion_{name}.png",
            confusion.truth,
            confusion.predicted,
            confusion.counts,
            f"{name}: true label (rows) against reported label",
        )
        files.append(f"plots/confusion_{name}.png")
    plot_iou_histogram(
        plots / "iou_histogram.png",
        {n: [m.iou for m in ms if m.iou is not None] for n, ms in result.matched.items()},
    )
    plot_distance_error(
        plots / "distance_error.png",
        {
            n: ([m.true_range_m for m in ms], [m.distance_m - m.true_range_m for m in ms])
            for n, ms in result.matched.items()
        },
    )
    plot_class_precision_recall(
        plots / "class_precision_recall.png",
        {
            n: {label: (c.precision, c.recall) for label, c in m.per_class.items()}
            for n, m in result.metrics.items()
        },
    )
    files += ["plots/iou_histogram.png", "plots/distance_error.png"]
    files.append("plots/class_precision_recall.png")
    gallery_files: dict[str, list[str]] = {}
    for name, items in result.gallery.items():
        gallery_files[name] = []
        for k, item in enumerate(items):
            picture = draw_gallery_frame(item.image, item.truth_box, item.chosen_box, item.caption)
            relative = f"gallery/{name}_{k:02d}.png"
            save_image_rgb(picture, out_dir / relative)
            gallery_files[name].append(relative)
            files.append(relative)
    (out_dir / "metrics.json").write_text(
        json.dumps(metrics_document(result, match, command, catalogue), indent=2, allow_nan=False)
        + "\n",
        encoding="utf-8",
    )
    (out_dir / "report.md").write_text(
        report_markdown(result, match, command, gallery_files, catalogue) + "\n", encoding="utf-8"
    )
    return [*files, "metrics.json", "report.md"]
