"""The TF tree: edge bookkeeping and lookups along chains of parent→child transforms."""

from __future__ import annotations

import numpy as np
import pytest

from lcfusion.core.tf_tree import TfTree, normalise_frame
from lcfusion.core.types import Transform3D
from lcfusion.errors import TransformError


def _shift(x: float, y: float, z: float, child: str, parent: str) -> Transform3D:
    return Transform3D(np.eye(3), np.array([x, y, z]), child, parent)


def test_lookup_chains_edges_through_a_common_parent() -> None:
    tree = TfTree()
    # base_link → laser: laser 0.2 m ahead; base_link → camera: camera 0.5 m up, yawed 90°.
    tree.set_transform("base_link", "laser", _shift(0.2, 0, 0, "laser", "base_link"), 0.0, True)
    yaw = Transform3D.from_rpy(0.0, 0.0, np.pi / 2, [0.0, 0.0, 0.5], "camera", "base_link")
    tree.set_transform("/base_link", "/camera", yaw, 0.0, True)
    laser_to_camera = tree.lookup("laser", "camera")
    assert (laser_to_camera.source, laser_to_camera.target) == ("laser", "camera")
    # The laser origin is at base (0.2, 0, 0): in the camera frame (rotated +90°) that is
    # x' = 0, y' = −0.2, z' = −0.5.
    np.testing.assert_allclose(
        laser_to_camera.apply(np.zeros((1, 3)))[0], [0, -0.2, -0.5], atol=1e-12
    )
    back = tree.lookup("camera", "laser")
    np.testing.assert_allclose(
        back.as_matrix() @ laser_to_camera.as_matrix(), np.eye(4), atol=1e-12
    )


def test_lookup_of_a_frame_to_itself_is_identity() -> None:
    np.testing.assert_allclose(TfTree().lookup("a", "/a").as_matrix(), np.eye(4))


def test_unknown_path_names_the_known_frames() -> None:
    tree = TfTree()
    tree.set_transform("map", "odom", _shift(1, 0, 0, "odom", "map"), 0.0, False)
    with pytest.raises(TransformError, match=r"no TF path from 'laser' to 'map'.*'map', 'odom'"):
        tree.lookup("laser", "map")


def test_newer_dynamic_transform_replaces_older_but_not_static() -> None:
    tree = TfTree()
    tree.set_transform("odom", "base", _shift(1, 0, 0, "base", "odom"), 2.0, False)
    tree.set_transform("odom", "base", _shift(5, 0, 0, "base", "odom"), 1.0, False)  # older
    assert tree.lookup("base", "odom").translation_m[0] == 1.0
    tree.set_transform("odom", "base", _shift(3, 0, 0, "base", "odom"), 3.0, False)
    assert tree.lookup("base", "odom").translation_m[0] == 3.0
    tree.set_transform("odom", "base", _shift(7, 0, 0, "base", "odom"), 0.0, True)
    tree.set_transform("odom", "base", _shift(9, 0, 0, "base", "odom"), 9.0, False)
    assert tree.lookup("base", "odom").translation_m[0] == 7.0
    assert len(tree) == 1


def test_self_edge_is_rejected() -> None:
    with pytest.raises(TransformError, match="'laser' twice"):
        TfTree().set_transform("laser", "/laser", _shift(0, 0, 0, "laser", "laser"), 0.0, True)


def test_normalise_frame_strips_leading_slash() -> None:
    assert normalise_frame(" /laser ") == "laser"
