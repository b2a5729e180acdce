"""Which engine localises (``ClusteringConfig.engine``): compiled numba or numpy.

Both give the same clusters (tested on every real scan of the shared data and on random
ones); the compiled engine (:mod:`lcfusion.adapters.numba_localise`, extra ``[numba]``) is
about 2.8× faster on a 361-beam scan (0.100 against 0.275 ms, scan to boxes, in
``bench/run.py``) and costs ≈ 0.3 s to load in a new process (and, once per machine, ≈ 10 s to
compile). ``"auto"`` takes it when numba is installed.
"""

from __future__ import annotations

import logging
from functools import lru_cache

from lcfusion.core.clustering import DEFAULT_CLUSTERING, ClusteringConfig
from lcfusion.core.clustering import localise as numpy_localise
from lcfusion.core.ports import Localiser
from lcfusion.core.types import CameraModel, Cluster, Extrinsic, LaserScan
from lcfusion.errors import ClusteringError

__all__ = ["ENGINES", "localise", "localiser_for"]

_LOG = logging.getLogger(__name__)

#: The engines ``ClusteringConfig.engine`` names.
ENGINES = ("auto", "numpy", "numba")


@lru_cache(maxsize=4)
def localiser_for(engine: str = "auto") -> Localiser:
    """The localiser of an engine: ``"numba"``, ``"numpy"`` or ``"auto"`` (numba if installed).

    Raises:
        ClusteringError: for ``"numba"`` without numba installed, or an unknown engine.
    """
    if engine not in ENGINES:
        raise ClusteringError(f"unknown localisation engine '{engine}', expected one of {ENGINES}")
    if engine == "numpy":
        return numpy_localise
    try:
        from lcfusion.adapters.numba_localise import compiled_localise
    except ImportError as error:
        if engine == "numba":
            raise ClusteringError(
                "the 'numba' localisation engine needs numba: pip install 'lcfusion[numba]'"
            ) from error
        _LOG.debug("numba is not installed: localising with numpy")
        return numpy_localise
    return compiled_localise


def localise(
    scan: LaserScan,
    extrinsic: Extrinsic | None = None,
    camera: CameraModel | None = None,
    config: ClusteringConfig | None = None,
    z_m: float = 0.0,
) -> list[Cluster]:
    """Scan → clusters (nearest first) with ``config.engine``'s localiser.

    The arguments are those of :func:`lcfusion.core.clustering.localise`.

    Raises:
        ClusteringError: for invalid parameters, or an engine that is not installed.
    """
    config = config if config is not None else DEFAULT_CLUSTERING
    return localiser_for(config.engine)(scan, extrinsic, camera, config, z_m)
