"""The lcfusion exception tree: one base class and one subclass per concern.

Every error raised deliberately by lcfusion derives from :class:`LcfusionError`, so a
caller can catch the whole family at once while tests and the CLI can tell them apart.
Messages carry the offending values (``"angle_increment_rad must be non-zero, got 0.0"``);
:func:`describe_validation_error` is the one wording of what pydantic rejected.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from pydantic import ValidationError

__all__ = [
    "BagError",
    "CalibrationError",
    "CameraModelError",
    "ClassifierError",
    "ClusteringError",
    "ConfigError",
    "DatasetError",
    "EvaluationError",
    "FormatError",
    "ImageError",
    "LcfusionError",
    "NavigationError",
    "ProposalError",
    "ResumeError",
    "RosError",
    "ScanError",
    "ScenarioError",
    "SimulationError",
    "SyncError",
    "TrackingError",
    "TransformError",
    "VotingError",
    "WorkerError",
    "describe_validation_error",
    "describe_yaml_error",
]

#: A rejected value's ``repr`` is cut to this many characters in messages (a model-level
#: check is handed the whole mapping).
_MAX_VALUE_CHARS = 80


class LcfusionError(Exception):
    """Base class of every error lcfusion raises on purpose."""


class ScanError(LcfusionError):
    """A laser scan is malformed (mismatched lengths, bad increments, non-finite limits)."""


class TransformError(LcfusionError):
    """A rigid transform is malformed (non-orthonormal rotation, non-finite values)."""


class CameraModelError(LcfusionError):
    """A camera model is malformed (non-finite K, non-positive focal length or size)."""


class ClusteringError(LcfusionError):
    """Clustering parameters or inputs are invalid (eps ≤ 0, unknown feature set)."""


class ProposalError(LcfusionError):
    """Box-proposal parameters are invalid (no heights, non-positive heights)."""


class VotingError(LcfusionError):
    """Voting inputs are invalid (no boxes, unknown scheme, negative probabilities)."""


class ImageError(LcfusionError):
    """An image is unreadable, has an unsupported encoding, or disagrees with its camera."""


class FormatError(LcfusionError):
    """A file in one of lcfusion's input formats (scan JSON, PCD, YAML, CARMEN) is malformed."""


class ConfigError(LcfusionError):
    """A configuration file or option is invalid."""


class ClassifierError(LcfusionError):
    """A classifier could not be built or run (missing or mismatched weights, bad backend)."""


class CalibrationError(LcfusionError):
    """A calibration could not be computed (too few or degenerate inputs, no board found)."""


class SyncError(LcfusionError):
    """Scan/image synchronisation parameters are invalid or nothing could be paired."""


class BagError(LcfusionError):
    """A ROS bag is unreadable, truncated, or lacks a required topic."""


class NavigationError(LcfusionError):
    """Navigation parameters or states are invalid."""


class ScenarioError(LcfusionError):
    """A simulator scenario file is invalid."""


class SimulationError(LcfusionError):
    """The simulator failed to build or step a world."""


class RosError(LcfusionError):
    """ROS 1 is unavailable or a ROS interaction failed."""


class EvaluationError(LcfusionError):
    """Ground truth or an evaluation's inputs are invalid."""


class ResumeError(LcfusionError):
    """A resumed run does not reproduce what the interrupted run already wrote."""


class TrackingError(LcfusionError):
    """A tracker was fed frames it cannot order (a stamp not finite, or going backwards)."""


class WorkerError(LcfusionError):
    """A pool of workers cannot start (no Ray, an unreachable cluster) or lost its workers."""


class DatasetError(LcfusionError):
    """A training image folder is unusable (no classes, a class with too few images)."""


def describe_validation_error(err: ValidationError) -> str:
    """Every problem pydantic found, as ``field 'a.b': message (got value)``, joined by ``"; "``.

    A key the model does not know (``extra_forbidden``) reads ``unknown key``; a missing field
    has no value to show; the top level is ``<root>``. Callers prefix the source (a file, the
    command-line options) and raise their own :class:`LcfusionError` subclass.
    """
    parts = []
    for item in err.errors():
        where = ".".join(str(part) for part in item["loc"]) or "<root>"
        message = "unknown key" if item["type"] == "extra_forbidden" else item["msg"]
        got = ""
        if item["type"] != "missing" and "input" in item:
            value = repr(item["input"])
            if len(value) > _MAX_VALUE_CHARS:
                value = value[: _MAX_VALUE_CHARS - 3] + "..."
            got = f" (got {value})"
        parts.append(f"field '{where}': {message}{got}")
    return "; ".join(parts)


def describe_yaml_error(err: Exception) -> str:
    """A YAML parser's error on one line: ``line L, column C: problem`` (PyYAML's own
    message spans several lines, with a copy of the offending text)."""
    problem = getattr(err, "problem", None)
    mark = getattr(err, "problem_mark", None)
    if problem is None:
        return " ".join(str(err).split())
    where = "" if mark is None else f"line {mark.line + 1}, column {mark.column + 1}: "
    context = getattr(err, "context", None)
    return f"{where}{problem}" + (f" ({context})" if context else "")
