"""Batch work on Ray: a :class:`~lcfusion.core.ports.WorkerPool` of Ray actors.

The only package of lcfusion that imports ``ray`` (the ``[ray]`` extra), inside
:class:`RayWorkerPool`: importing this package does not import Ray.
"""

from __future__ import annotations

from lcfusion.adapters.ray_cluster.pool import RayWorkerPool, ray_available

__all__ = ["RayWorkerPool", "ray_available"]
