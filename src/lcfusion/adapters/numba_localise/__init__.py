"""Compiled localisation with numba (the ``[numba]`` extra): core's clusters, ≈ 3× faster.

Importing this package imports numba; ``lcfusion.app.localisation`` does so only when the
compiled engine is chosen.

Who imports it: :mod:`lcfusion.app.localisation` (the engine choice) and the tests; it
imports only ``lcfusion.core``.
"""

from __future__ import annotations

from .localiser import compiled_labels, compiled_localise, warm_up

__all__ = ["compiled_labels", "compiled_localise", "warm_up"]
