"""Which engine localises (``ClusteringConfig.engine``): compiled numba or numpy.

Both give the same clusters (tested on every real scan of the shared data and on random
ones); the compiled engine (:mod:`lcfusion.adapters.numba_localise`, extra ``[numba]``) is
about 3× faster on a 361-beam scan (scan to boxes, in ``bench/run.py``) but costs ≈ 0.5 s to
load in a new process and, once per machine (numba's cache empty), 6–12 s to compile.
``"auto"`` therefore never waits for it: where numba is installed it is a
:class:`WarmingLocaliser`, numpy's engine until the compiled one has been loaded (or
compiled) on a background thread, the compiled one from then on. ``"numba"`` is the compiled
engine itself (its first scan waits for the load or compilation).
"""

from __future__ import annotations

import importlib.util
import logging
import threading
from collections.abc import Callable
from functools import lru_cache

from lcfusion.core.clustering import DEFAULT_CLUSTERING, ClusteringConfig
from lcfusion.core.clustering import localise as numpy_localise
from lcfusion.core.ports import Localiser
from lcfusion.core.types import CameraModel, Cluster, Extrinsic, LaserScan
from lcfusion.errors import ClusteringError

__all__ = ["ENGINES", "WarmingLocaliser", "localise", "localiser_for"]

_LOG = logging.getLogger(__name__)

#: The engines ``ClusteringConfig.engine`` names.
ENGINES = ("auto", "numpy", "numba")


class WarmingLocaliser:
    """A localiser that answers with numpy's engine until the compiled one is ready.

    ``load`` runs once, on a daemon thread that the first localisation starts once it has
    its clusters (or :meth:`start`, or :meth:`wait_ready`): so nothing competes with a
    process's start-up for the interpreter before its first frame is out. It returns the
    compiled localiser after compiling or loading its kernels
    (:func:`lcfusion.adapters.numba_localise.warm_up`). Every call before it returns, or after
    it failed (logged as a warning), is :func:`lcfusion.core.clustering.localise`'s; every call
    after, the compiled one's. Both give the same clusters, so a frame's result never depends
    on when the switch happens, only its time does.
    """

    def __init__(self, load: Callable[[], Localiser]) -> None:
        self._load = load
        self._compiled: Localiser | None = None
        self._done = threading.Event()
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()

    def start(self) -> None:
        """Start the warm-up thread unless it has been started."""
        with self._lock:
            if self._thread is None:
                self._thread = threading.Thread(
                    target=self._warm, name="lcfusion-localiser-warm-up", daemon=True
                )
                self._thread.start()

    def _warm(self) -> None:
        try:
            self._compiled = self._load()
        except Exception as error:  # any failure leaves numpy's engine, which works
            _LOG.warning("the compiled localiser is unusable (%s): localising with numpy", error)
        finally:
            self._done.set()

    @property
    def engine(self) -> Localiser:
        """The localiser that answers now: the compiled one once ready, else numpy's."""
        compiled = self._compiled
        return compiled if compiled is not None else numpy_localise

    def wait_ready(self, timeout_s: float | None = None) -> bool:
        """Start the warm-up if needed and wait up to ``timeout_s`` seconds (``None``: as long
        as it takes) for the compiled localiser; whether it now answers."""
        self.start()
        self._done.wait(timeout_s)
        return self._compiled is not None

    def __call__(
        self,
        scan: LaserScan,
        extrinsic: Extrinsic | None = None,
        camera: CameraModel | None = None,
        config: ClusteringConfig | None = None,
        z_m: float = 0.0,
    ) -> list[Cluster]:
        """The clusters of ``scan``, nearest first (see :class:`~lcfusion.core.ports.Localiser`)."""
        clusters = self.engine(scan, extrinsic, camera, config, z_m)
        if self._thread is None:  # after the first scan's clusters, not before
            self.start()
        return clusters


def _warmed_compiled_localiser() -> Localiser:
    """The compiled localiser with its kernels compiled or loaded (imports numba)."""
    from lcfusion.adapters.numba_localise import compiled_localise, warm_up

    warm_up()
    return compiled_localise


@lru_cache(maxsize=4)
def localiser_for(engine: str = "auto") -> Localiser:
    """The localiser of an engine: ``"numba"``, ``"numpy"`` or ``"auto"``.

    ``"auto"`` is a :class:`WarmingLocaliser` (one per process, warming up from its first
    scan on) where numba is installed, else numpy's engine.

    Raises:
        ClusteringError: for ``"numba"`` without numba installed, or an unknown engine.
    """
    if engine not in ENGINES:
        raise ClusteringError(f"unknown localisation engine '{engine}', expected one of {ENGINES}")
    if engine == "numpy":
        return numpy_localise
    if engine == "auto":
        if importlib.util.find_spec("numba") is None:
            _LOG.debug("numba is not installed: localising with numpy")
            return numpy_localise
        return WarmingLocaliser(_warmed_compiled_localiser)
    try:
        from lcfusion.adapters.numba_localise import compiled_localise
    except ImportError as error:
        raise ClusteringError(
            "the 'numba' localisation engine needs numba: pip install 'lcfusion[numba]'"
        ) from error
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
