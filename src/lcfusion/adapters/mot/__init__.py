"""CLEAR-MOT and identity counts through ``motmetrics`` (the ``eval`` extra).

:class:`MotAccumulator` is the :class:`~lcfusion.core.tracking_metrics.TrackingAccumulator`
of ``lcfusion eval sim --tracks``: one per scene and preset.
"""

from __future__ import annotations

from lcfusion.adapters.mot.accumulator import MOT_INSTALL_HINT, MotAccumulator

__all__ = ["MOT_INSTALL_HINT", "MotAccumulator"]
