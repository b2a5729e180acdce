"""A small TF tree: the latest transform of every parent→child edge, and lookups along it.

ROS ``/tf`` and ``/tf_static`` messages describe edges ``parent → child`` by the pose of the
child frame in the parent frame, i.e. the transform that maps child-frame points into the
parent frame (``p_parent = R · p_child + t``). :class:`TfTree` stores exactly that as a
:class:`~lcfusion.core.types.Transform3D` with ``source=child`` and ``target=parent`` and
chains edges (both directions) to answer "map points from frame A into frame B".

It keeps only the newest transform per child frame (no interpolation in time): enough for the
fixed laser→camera mount lcfusion needs, not for a moving arm. Frame names are normalised by
stripping a leading ``/`` (ROS 1's old ``/laser`` style).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

from lcfusion.core.types import Transform3D
from lcfusion.errors import TransformError

__all__ = ["TfTree", "normalise_frame"]


def normalise_frame(frame_id: str) -> str:
    """The frame name without a leading ``/`` and surrounding spaces."""
    return frame_id.strip().lstrip("/")


@dataclass(frozen=True)
class _Edge:
    transform: Transform3D  # child (source) → parent (target)
    stamp_s: float
    static: bool


class TfTree:
    """The latest parent→child transforms, with path lookups between any two frames."""

    def __init__(self) -> None:
        """Start with an empty tree."""
        self._edges: dict[str, _Edge] = {}  # keyed by child frame: a child has one parent

    def __len__(self) -> int:
        """Number of edges (child frames) known."""
        return len(self._edges)

    @property
    def frames(self) -> set[str]:
        """Every frame named by an edge."""
        names = set(self._edges)
        names.update(e.transform.target for e in self._edges.values())
        return names

    def set_transform(
        self, parent: str, child: str, child_to_parent: Transform3D, stamp_s: float, static: bool
    ) -> None:
        """Record the edge ``parent → child`` (the transform maps child points into parent).

        A newer dynamic transform replaces an older one; a dynamic transform never replaces a
        static one, and an older stamp never replaces a newer one. Raises
        :class:`~lcfusion.errors.TransformError` when ``parent == child``.
        """
        parent, child = normalise_frame(parent), normalise_frame(child)
        if parent == child:
            raise TransformError(f"a transform must join two frames, got '{parent}' twice")
        current = self._edges.get(child)
        if current is not None and current.static and not static:
            return
        if current is not None and current.static == static and current.stamp_s > stamp_s:
            return
        edge = Transform3D(child_to_parent.rotation, child_to_parent.translation_m, child, parent)
        self._edges[child] = _Edge(edge, stamp_s, static)

    def lookup(self, source: str, target: str) -> Transform3D:
        """The transform mapping ``source``-frame points into the ``target`` frame.

        Raises :class:`~lcfusion.errors.TransformError` naming the known frames when no chain
        of edges joins the two frames.
        """
        source, target = normalise_frame(source), normalise_frame(target)
        if source == target:
            return Transform3D.identity(source, target)
        neighbours: dict[str, list[Transform3D]] = {}
        for edge in self._edges.values():
            up = edge.transform
            neighbours.setdefault(up.source, []).append(up)
            neighbours.setdefault(up.target, []).append(up.inverse())
        # Breadth-first search from source; each hop is a transform out of the current frame.
        reached: dict[str, Transform3D] = {source: Transform3D.identity(source, source)}
        queue = deque([source])
        while queue:
            frame = queue.popleft()
            for hop in neighbours.get(frame, []):
                if hop.target in reached:
                    continue
                reached[hop.target] = hop.compose(reached[frame])
                if hop.target == target:
                    return reached[target]
                queue.append(hop.target)
        raise TransformError(
            f"no TF path from '{source}' to '{target}'; known frames: {sorted(self.frames)}"
        )
