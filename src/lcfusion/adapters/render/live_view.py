"""The demo's live window: a matplotlib figure showing each annotated camera frame."""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

from lcfusion.core.types import UInt8Image

__all__ = ["open_live_view"]

#: matplotlib backends that draw no window.
_NON_INTERACTIVE = ("agg", "pdf", "svg", "ps", "cairo", "template")


def open_live_view(title: str = "lcfusion demo") -> Callable[[UInt8Image], None] | None:
    """A function that shows an RGB frame in a matplotlib window titled ``title``, or ``None``
    when there is no display (``DISPLAY``/``WAYLAND_DISPLAY`` unset) or no GUI backend."""
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return None
    import matplotlib

    if matplotlib.get_backend().lower() in _NON_INTERACTIVE:
        return None
    import matplotlib.pyplot as plt

    plt.ion()
    figure, axes = plt.subplots(num=title)
    axes.set_axis_off()
    shown: list[Any] = []

    def show(image: UInt8Image) -> None:
        if shown:
            shown[0].set_data(image)
        else:
            shown.append(axes.imshow(image))
        figure.canvas.draw_idle()
        plt.pause(0.001)

    return show
