"""Figures of a detector evaluation that compares presets on the same frames, and its gallery.

The inputs are plain data, one entry per preset (e.g. ``"thesis"`` and ``"lcfusion"``), in the
order the mapping gives, which is also the order of the colours (matplotlib's ``C0``, ``C1``…):

* :func:`plot_confusion` — a confusion-matrix heat map of one preset (truth × predicted).
* :func:`plot_iou_histogram` — box IoU histograms, with the 0.5 and 0.7 thresholds marked.
* :func:`plot_distance_error` — distance error (m) against true range (m).
* :func:`plot_class_precision_recall` — precision and recall per class.
* :func:`draw_gallery_frame` — a camera frame with its ground-truth and chosen boxes.

The plots are PNG files drawn like :mod:`~lcfusion.adapters.render.plots` (matplotlib's Agg
canvas, no window, no global backend); empty inputs give a figure that says ``no data``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from itertools import pairwise
from pathlib import Path
from typing import TYPE_CHECKING

import cv2
import numpy as np

from lcfusion.adapters.render.overlay import CAPTION_HEIGHT_PX, draw_caption
from lcfusion.adapters.render.plots import _new_figure, _save
from lcfusion.adapters.render.style import FONT, PALETTE, RGB
from lcfusion.core.types import FloatArray, IntArray, UInt8Image, rgb_image
from lcfusion.errors import EvaluationError

if TYPE_CHECKING:
    from matplotlib.artist import Artist
    from matplotlib.axes import Axes

__all__ = [
    "CHOSEN_BOX_COLOUR",
    "GALLERY_BAND_PX",
    "TRUTH_BOX_COLOUR",
    "draw_gallery_frame",
    "plot_class_precision_recall",
    "plot_confusion",
    "plot_distance_error",
    "plot_iou_histogram",
]

#: Colour (RGB) of the ground-truth box in a gallery frame (solid).
TRUTH_BOX_COLOUR: RGB = PALETTE[1]
#: Colour (RGB) of the detector's chosen box in a gallery frame (dashed).
CHOSEN_BOX_COLOUR: RGB = PALETTE[3]
#: Height of the caption band a gallery frame adds above the image, pixels
#: (:func:`~lcfusion.adapters.render.overlay.draw_caption` fills rows 0 to
#: ``CAPTION_HEIGHT_PX`` inclusive).
GALLERY_BAND_PX = CAPTION_HEIGHT_PX + 1

#: IoU histogram bins: 0.05 wide over [0, 1].
_IOU_BINS = tuple(round(0.05 * k, 2) for k in range(21))
_IOU_THRESHOLDS = (0.5, 0.7)
#: More classes than this turn the precision/recall bars horizontal.
_MAX_VERTICAL_CLASSES = 8
_DASH_PX = 8
_GAP_PX = 6
#: OpenCV line thickness of the gallery boxes: 3 px wide, centred on the box's edge pixels.
_BOX_THICKNESS = 2


def _preset_colour(index: int) -> str:
    return f"C{index % 10}"


def _no_data(path: Path, title: str) -> Path:
    """A small figure titled ``title`` that says ``no data``."""
    figure = _new_figure(5, 3)
    ax = figure.add_subplot()
    ax.set_axis_off()
    ax.text(0.5, 0.5, "no data", ha="center", va="center", fontsize=14, transform=ax.transAxes)
    ax.set_title(title)
    return _save(figure, path)


def _values(
    values: Sequence[float], what: str, low: float = -np.inf, high: float = np.inf
) -> FloatArray:
    """``values`` as a 1-D float array, checked to be finite and within [low, high].

    Raises:
        EvaluationError: they are not; the message names them as ``what``.
    """
    array = np.asarray(values, dtype=np.float64)
    if array.ndim != 1:
        raise EvaluationError(f"{what} must be a flat sequence of numbers, got shape {array.shape}")
    bad = ~np.isfinite(array) | (array < low) | (array > high)
    if bad.any():
        bounds = f" in [{low:g}, {high:g}]" if np.isfinite([low, high]).all() else ""
        raise EvaluationError(f"{what} must be finite numbers{bounds}, got {float(array[bad][0])}")
    return array


def plot_confusion(
    path: Path,
    truth_labels: Sequence[str],
    predicted_labels: Sequence[str],
    counts: IntArray,
    title: str,
) -> Path:
    """A confusion-matrix heat map of one preset; returns ``path`` (PNG).

    Rows are the truth labels (top to bottom), columns the predicted labels (left to right,
    their names rotated); each non-zero cell shows its count, zero cells stay blank. The
    figure grows with the number of classes (about 0.4 inch a class), so that some 30 of
    them stay readable.

    Args:
        path: the PNG to write (parents created).
        truth_labels: the R row labels.
        predicted_labels: the C column labels.
        counts: (R, C) non-negative integers: how often each truth label got each prediction.
        title: the figure's title.

    Raises:
        EvaluationError: ``counts`` is not (R, C), not integers, or negative.
    """
    matrix = np.asarray(counts)
    rows, columns = len(truth_labels), len(predicted_labels)
    if matrix.shape != (rows, columns):
        raise EvaluationError(
            f"confusion counts must have shape ({rows}, {columns}) (truth × predicted labels), "
            f"got {matrix.shape}"
        )
    if not np.issubdtype(matrix.dtype, np.integer):
        raise EvaluationError(f"confusion counts must be integers, got dtype {matrix.dtype}")
    if matrix.size == 0:
        return _no_data(path, title)
    if matrix.min() < 0:
        raise EvaluationError(f"confusion counts must be non-negative, got {matrix.min()}")
    figure = _new_figure(max(4.0, 1.8 + 0.42 * columns), max(3.0, 1.4 + 0.36 * rows))
    ax = figure.add_subplot()
    top = max(int(matrix.max()), 1)
    heat = ax.imshow(matrix, cmap="Blues", vmin=0, vmax=top, aspect="auto")
    classes = max(rows, columns)
    fontsize = 9 if classes <= 12 else 7 if classes <= 20 else 6
    for row, column in zip(*np.nonzero(matrix), strict=True):
        value = int(matrix[row, column])
        ax.text(
            column,
            row,
            str(value),
            ha="center",
            va="center",
            fontsize=fontsize,
            color="white" if value > top / 2 else "black",
        )
    ax.set_xticks(
        range(columns),
        labels=list(predicted_labels),
        rotation=45,
        ha="right",
        rotation_mode="anchor",
        fontsize=8,
    )
    ax.set_yticks(range(rows), labels=list(truth_labels), fontsize=8)
    ax.set_xlabel("predicted")
    ax.set_ylabel("truth")
    ax.set_title(title)
    figure.colorbar(heat, ax=ax, label="count")
    return _save(figure, path)


def plot_iou_histogram(path: Path, ious_by_preset: Mapping[str, Sequence[float]]) -> Path:
    """Histograms of box IoU (truth vs chosen box), one per preset, overlaid; returns ``path``.

    Bins are 0.05 wide over [0, 1]; dashed lines mark IoU 0.5 and 0.7; the legend gives each
    preset's number of boxes.

    Args:
        path: the PNG to write (parents created).
        ious_by_preset: each preset's IoUs (unitless, in [0, 1]).

    Raises:
        EvaluationError: an IoU is not a finite number in [0, 1].
    """
    title = "box IoU by preset"
    ious = {
        name: _values(v, f"IoUs of preset {name!r}", 0.0, 1.0) for name, v in ious_by_preset.items()
    }
    if not any(v.size for v in ious.values()):
        return _no_data(path, title)
    from matplotlib.colors import to_rgba

    figure = _new_figure(7, 4)
    ax = figure.add_subplot()
    for index, (name, values) in enumerate(ious.items()):
        colour = _preset_colour(index)
        ax.hist(
            values,
            bins=_IOU_BINS,
            histtype="stepfilled",
            facecolor=to_rgba(colour, 0.25),
            edgecolor=colour,
            linewidth=1.6,
            label=f"{name} (n = {values.size})",
        )
    for threshold in _IOU_THRESHOLDS:
        ax.axvline(threshold, color="0.3", linestyle="--", linewidth=1.0)
        ax.text(
            threshold,
            0.98,
            f" {threshold:g}",
            transform=ax.get_xaxis_transform(),
            va="top",
            fontsize=8,
            color="0.3",
        )
    ax.set_xlim(0.0, 1.0)
    ax.set_xlabel("IoU of the chosen box with the ground truth")
    ax.set_ylabel("boxes")
    ax.grid(True, alpha=0.3)
    ax.set_axisbelow(True)
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(title)
    return _save(figure, path)


def plot_distance_error(
    path: Path, by_preset: Mapping[str, tuple[Sequence[float], Sequence[float]]]
) -> Path:
    """Distance error against true range, one colour per preset, with the zero line; returns
    ``path`` (PNG). The legend gives each preset's number of points and median |error|.

    Args:
        path: the PNG to write (parents created).
        by_preset: each preset's ``(true ranges, errors)``, metres, one pair per detection;
            an error is the reported distance minus the true range.

    Raises:
        EvaluationError: a value is not finite, or a preset's two sequences differ in length.
    """
    title = "distance error by preset"
    points: dict[str, tuple[FloatArray, FloatArray]] = {}
    for name, (true_m, error_m) in by_preset.items():
        ranges = _values(true_m, f"true ranges of preset {name!r}")
        errors = _values(error_m, f"distance errors of preset {name!r}")
        if ranges.size != errors.size:
            raise EvaluationError(
                f"preset {name!r} has {ranges.size} true ranges but {errors.size} distance errors"
            )
        points[name] = (ranges, errors)
    if not any(ranges.size for ranges, _ in points.values()):
        return _no_data(path, title)
    figure = _new_figure(7, 4.5)
    ax = figure.add_subplot()
    ax.axhline(0.0, color="black", linewidth=0.8)
    for index, (name, (ranges, errors)) in enumerate(points.items()):
        label = f"{name} (n = {errors.size}"
        if errors.size:
            label += f", median |error| = {np.median(np.abs(errors)):.3f} m"
        ax.scatter(ranges, errors, s=14, alpha=0.7, color=_preset_colour(index), label=label + ")")
    ax.set_xlabel("true range (m)")
    ax.set_ylabel("distance error: reported − true (m)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title(title)
    return _save(figure, path)


def _bars(
    ax: Axes,
    horizontal: bool,
    positions: FloatArray,
    values: Sequence[float | None],
    thickness: float,
    colour: str,
) -> None:
    """Bars of ``values`` at ``positions``; an undefined value (``None``) is a cross at 0."""
    defined = np.array([v is not None for v in values], dtype=bool)
    heights = np.array([0.0 if v is None else v for v in values], dtype=np.float64)
    undefined = positions[~defined]
    zeros = np.zeros(undefined.size)
    if horizontal:
        ax.barh(positions[defined], heights[defined], height=thickness, color=colour)
        ax.plot(zeros, undefined, "x", color=colour, clip_on=False)
    else:
        ax.bar(positions[defined], heights[defined], width=thickness, color=colour)
        ax.plot(undefined, zeros, "x", color=colour, clip_on=False)


def plot_class_precision_recall(
    path: Path,
    by_preset: Mapping[str, Mapping[str, tuple[float | None, float | None]]],
) -> Path:
    """Precision and recall per class, one bar per preset in each class's group; returns
    ``path`` (PNG).

    The classes are the union over the presets, sorted; precision and recall get a panel each.
    An undefined value (``None``, e.g. the precision of a class never predicted), or a class a
    preset lacks, is a cross at 0 instead of a bar. With more than 8 classes the bars are
    horizontal, classes top to bottom, and the figure grows with their number.

    Args:
        path: the PNG to write (parents created).
        by_preset: each preset's ``(precision, recall)`` by class, unitless fractions in
            [0, 1] or ``None``.

    Raises:
        EvaluationError: a value is neither ``None`` nor a finite number in [0, 1].
    """
    title = "precision and recall by class"
    for name, scores in by_preset.items():
        for label, pair in scores.items():
            defined = [v for v in pair if v is not None]
            _values(defined, f"precision/recall of class {label!r} in preset {name!r}", 0.0, 1.0)
    classes = sorted({label for scores in by_preset.values() for label in scores})
    if not classes:
        return _no_data(path, title)
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    horizontal = len(classes) > _MAX_VERTICAL_CLASSES
    presets = len(by_preset)
    thickness = 0.8 / presets
    if horizontal:
        figure = _new_figure(10, max(3.5, 1.5 + 0.12 * len(classes) * (presets + 1)))
        axes = figure.subplots(1, 2, sharey=True)
    else:
        figure = _new_figure(max(6.0, 2.0 + 0.25 * len(classes) * (presets + 1)), 6.5)
        axes = figure.subplots(2, 1, sharex=True)
    centres = np.arange(len(classes), dtype=np.float64)
    for index, scores in enumerate(by_preset.values()):
        positions = centres + (index - (presets - 1) / 2) * thickness
        pairs = [scores.get(label, (None, None)) for label in classes]
        for metric, ax in enumerate(axes):
            values = [pair[metric] for pair in pairs]
            _bars(ax, horizontal, positions, values, thickness, _preset_colour(index))
    for name, ax in zip(("precision", "recall"), axes, strict=True):
        if horizontal:
            ax.set_xlim(0.0, 1.05)
            ax.set_xlabel(name)
            ax.grid(True, axis="x", alpha=0.3)
        else:
            ax.set_ylim(0.0, 1.05)
            ax.set_ylabel(name)
            ax.grid(True, axis="y", alpha=0.3)
        ax.set_axisbelow(True)
    if horizontal:
        axes[0].set_yticks(centres, labels=classes, fontsize=8)
        axes[0].invert_yaxis()
    else:
        axes[-1].set_xticks(
            centres, labels=classes, rotation=45, ha="right", rotation_mode="anchor", fontsize=8
        )
    handles: list[Artist] = [
        Patch(color=_preset_colour(index), label=name) for index, name in enumerate(by_preset)
    ]
    handles.append(Line2D([], [], marker="x", linestyle="none", color="0.3", label="undefined"))
    axes[0].legend(handles=handles, loc="best", fontsize=8)
    figure.suptitle(title)
    return _save(figure, path)


def _clamped(
    box: tuple[int, int, int, int], width: int, height: int, what: str
) -> tuple[int, int, int, int] | None:
    """``box`` (x0, y0, x1, y1 exclusive) clamped to a width × height image, as inclusive
    corners (x0, y0, x1 − 1, y1 − 1); ``None`` when nothing of it is in the image.

    Raises:
        EvaluationError: the box is empty (``x1 <= x0`` or ``y1 <= y0``).
    """
    x0, y0, x1, y1 = box
    if x1 <= x0 or y1 <= y0:
        raise EvaluationError(
            f"{what} box {box} must have x1 > x0 and y1 > y0 (x0, y0, x1, y1 with x1, y1 exclusive)"
        )
    x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, width), min(y1, height)
    if x1 <= x0 or y1 <= y0:
        return None
    return x0, y0, x1 - 1, y1 - 1


def _dashed_rectangle(canvas: UInt8Image, corners: tuple[int, int, int, int], colour: RGB) -> None:
    """A dashed rectangle through the inclusive corners (x0, y0, x1, y1); every edge starts
    with a dash at a corner."""
    x0, y0, x1, y1 = corners
    path = [(x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)]
    for (ax, ay), (bx, by) in pairwise(path):
        dx, dy = int(np.sign(bx - ax)), int(np.sign(by - ay))
        length = max(abs(bx - ax), abs(by - ay))
        for start in range(0, length + 1, _DASH_PX + _GAP_PX):
            end = min(start + _DASH_PX, length)
            cv2.line(
                canvas,
                (ax + dx * start, ay + dy * start),
                (ax + dx * end, ay + dy * end),
                colour,
                _BOX_THICKNESS,
            )


def draw_gallery_frame(
    image: UInt8Image,
    truth_box: tuple[int, int, int, int] | None,
    chosen_box: tuple[int, int, int, int] | None,
    caption: str,
) -> UInt8Image:
    """A gallery picture of one frame: ``caption`` on a black band above a copy of ``image``
    with its ground-truth box and the detector's chosen box.

    The truth box is solid (:data:`TRUTH_BOX_COLOUR`), the chosen box dashed
    (:data:`CHOSEN_BOX_COLOUR`, drawn on top, so that the truth shows through its gaps where
    the two coincide), both with lines 3 px wide centred on the boxes' edge pixels. A box is
    ``(x0, y0, x1, y1)``, pixels of ``image``, ``x1``/``y1`` exclusive, clamped to the image
    (one wholly outside is not drawn); ``None`` draws nothing. ``GT`` and ``chosen``, in their
    colours at the right of the band, name the boxes drawn where the caption leaves room.

    Args:
        image: H×W×3 uint8 RGB camera image (not modified).
        truth_box: the ground-truth box, or ``None``.
        chosen_box: the detector's chosen box, or ``None``.
        caption: one line of text (white, 0.5-scale Hershey font).

    Returns:
        An (H + :data:`GALLERY_BAND_PX`) × W × 3 uint8 RGB image: the band, then the frame.

    Raises:
        ImageError: ``image`` is not uint8 H×W×3.
        EvaluationError: a box is empty (``x1 <= x0`` or ``y1 <= y0``).
    """
    frame = rgb_image(image, "a gallery frame")
    height, width = frame.shape[:2]
    truth = None if truth_box is None else _clamped(truth_box, width, height, "truth")
    chosen = None if chosen_box is None else _clamped(chosen_box, width, height, "chosen")
    padded = np.zeros((GALLERY_BAND_PX + height, width, 3), dtype=np.uint8)
    padded[GALLERY_BAND_PX:] = frame
    canvas = draw_caption(padded, caption)
    view = canvas[GALLERY_BAND_PX:]
    legend: list[tuple[str, RGB]] = []
    if truth is not None:
        x0, y0, x1, y1 = truth
        cv2.rectangle(view, (x0, y0), (x1, y1), TRUTH_BOX_COLOUR, _BOX_THICKNESS)
        legend.append(("GT", TRUTH_BOX_COLOUR))
    if chosen is not None:
        _dashed_rectangle(view, chosen, CHOSEN_BOX_COLOUR)
        legend.append(("chosen", CHOSEN_BOX_COLOUR))
    _draw_legend(canvas, caption, legend)
    return canvas


def _draw_legend(canvas: UInt8Image, caption: str, entries: Sequence[tuple[str, RGB]]) -> None:
    """``entries`` (text, colour) right-aligned in the caption band, if they fit beside the
    caption."""
    if not entries:
        return
    widths = [cv2.getTextSize(text, FONT, 0.5, 1)[0][0] for text, _ in entries]
    spacing = 10
    left = canvas.shape[1] - 6 - sum(widths) - spacing * (len(entries) - 1)
    if left < 6 + cv2.getTextSize(caption, FONT, 0.5, 1)[0][0] + 2 * spacing:
        return
    for (text, colour), text_w in zip(entries, widths, strict=True):
        cv2.putText(canvas, text, (left, 16), FONT, 0.5, colour, 1, cv2.LINE_AA)
        left += text_w + spacing
