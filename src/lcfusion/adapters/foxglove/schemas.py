"""Foxglove's JSON schemas, vendored as package data (``lcfusion/data/foxglove``, see its
``SOURCE.md``): the schema of every channel :class:`McapResultWriter` writes.

:data:`SCHEMA_NAMES` lists them by their ``title`` (``foxglove.SceneUpdate``, …), the name
Foxglove recognises a channel's message type by.
"""

from __future__ import annotations

import json
from functools import cache
from importlib import resources

from lcfusion.errors import FormatError

__all__ = ["SCHEMA_NAMES", "schema_bytes", "schema_document"]

SCHEMA_NAMES = (
    "foxglove.SceneUpdate",
    "foxglove.ImageAnnotations",
    "foxglove.LaserScan",
    "foxglove.CompressedImage",
    "foxglove.PoseInFrame",
    "foxglove.FrameTransform",
)


@cache
def schema_bytes(name: str) -> bytes:
    """The vendored JSON schema of the Foxglove message type ``name`` (e.g.
    ``"foxglove.SceneUpdate"``), as the file's bytes.

    Raises:
        FormatError: ``name`` is not one of :data:`SCHEMA_NAMES`.
    """
    if name not in SCHEMA_NAMES:
        raise FormatError(f"no vendored Foxglove schema {name!r}; known: {list(SCHEMA_NAMES)}")
    folder = resources.files("lcfusion").joinpath("data/foxglove")
    return folder.joinpath(name.removeprefix("foxglove.") + ".json").read_bytes()


def schema_document(name: str) -> dict[str, object]:
    """The vendored JSON schema of ``name``, parsed (see :func:`schema_bytes`).

    Raises:
        FormatError: ``name`` is not one of :data:`SCHEMA_NAMES`.
    """
    document: dict[str, object] = json.loads(schema_bytes(name))
    return document
