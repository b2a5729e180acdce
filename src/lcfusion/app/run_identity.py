"""Which input and settings an output folder holds (``run.json``), checked on resume.

A new run of ``detect-bag`` or ``demo`` writes ``run.json`` into its folder before anything
else: its input's identity (a bag's
:func:`~lcfusion.adapters.rosbag.fingerprint.bag_fingerprint`, a scenario's content hash)
and every setting that changes what the run writes (:func:`run_settings` for bags).
``--resume`` reads it back and refuses, naming what differs, a folder of another input, one
written with other settings, or one that holds records but no ``run.json`` (so nothing that
cannot be checked is continued). The one setting that may change is a bag run's ``--end``,
to a later time or none: a run stopped at its end can be carried on to the bag's end (the
records before are the same either way). Inference threads, ``--video`` and ``--mcap`` are
left out: they do not change the records.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping
from pathlib import Path

from lcfusion import __version__
from lcfusion.app.bag_run import DETECTIONS_FILE, RUN_FILE, BagRunOptions, IndexWindow
from lcfusion.app.config import DetectorConfig
from lcfusion.errors import ConfigError

__all__ = ["claim_out_dir", "run_settings", "verify_run"]

#: The fields of an input's identity that must agree (a file that moved is the same input).
_IDENTITY_FIELDS = ("size", "sha256")


def run_settings(
    options: BagRunOptions, config: DetectorConfig | None, window: IndexWindow | None
) -> dict[str, object]:
    """The settings of a run that change its records, as JSON-ready values."""
    extrinsic = options.extrinsic
    camera = options.camera
    detector = config if config is not None else DetectorConfig()
    return {
        "every": options.every,
        "start_s": options.start_s,
        "end_s": options.end_s,
        "no_camera": options.no_camera,
        "scan_topic": options.scan_topic,
        "image_topic": options.image_topic,
        "camera_info_topic": options.camera_info_topic,
        "write_frames": options.write_frames,
        "extrinsic": None
        if extrinsic is None
        else {
            "laser_to_camera": extrinsic.laser_to_camera.as_matrix().tolist(),
            "convention": str(extrinsic.convention.value),
        },
        "camera": None
        if camera is None
        else {
            "K": camera.K.tolist(),
            "distortion": camera.distortion.tolist(),
            "size_px": [camera.width_px, camera.height_px],
            "frame_id": camera.frame_id,
            "distortion_model": str(camera.distortion_model.value),
        },
        "sync": dataclasses.asdict(options.sync),
        "clustering": options.clustering.model_dump(mode="json"),
        "detector": detector.model_dump(
            mode="json", exclude={"model": {"threads"}, "tracking": True}
        ),
        "window": None if window is None else [window.first, window.stop],
        "tracks": options.tracks,
        "tracking": options.tracking.model_dump(mode="json") if options.tracks else None,
    }


def _flat(value: object, prefix: str = "") -> dict[str, object]:
    """Nested mappings as ``a.b.c`` keys (for naming what differs)."""
    if isinstance(value, Mapping) and value:
        out: dict[str, object] = {}
        for key, inner in value.items():
            out.update(_flat(inner, f"{prefix}{key}."))
        return out
    return {prefix.removesuffix("."): value}


def _read(path: Path) -> dict[str, object]:
    try:
        document = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError) as err:
        raise ConfigError(
            f"{path}: cannot be read ({err}); --resume cannot check which run the folder "
            "holds: run again into a new --out"
        ) from err
    if not isinstance(document, dict):
        raise ConfigError(f"{path}: not a JSON object; run again into a new --out")
    return document


def _seconds(value: object) -> float:
    if isinstance(value, int | float) and not isinstance(value, bool):
        return float(value)
    raise ConfigError(f"{RUN_FILE}: end_s is {value!r}, not a number of seconds")


def verify_run(
    out_dir: Path, kind: str, identity: Mapping[str, object], settings: Mapping[str, object]
) -> None:
    """Check that ``out_dir`` holds a run of the input ``identity`` with ``settings``.

    ``kind`` names the input (``bag``, ``scenario``); ``identity`` has its ``path`` and
    ``sha256`` (and ``size``), as ``run.json`` keeps them under ``kind``. A folder without
    ``run.json`` passes only if it holds no records either.

    Raises:
        ConfigError: records without ``run.json``, an unreadable one, another input (by size
            and hash: a file that moved is the same input), or other settings (each differing
            setting named, with both values).
    """
    path = out_dir / RUN_FILE
    if not path.exists():
        detections = out_dir / DETECTIONS_FILE
        if detections.exists() and detections.stat().st_size > 0:
            raise ConfigError(
                f"{out_dir} holds records but no {RUN_FILE} naming the {kind} and settings "
                "they came from (an older lcfusion's folder, or another command's): --resume "
                "cannot check it; run again into a new --out"
            )
        return
    document = _read(path)
    was = document.get(kind)
    if not isinstance(was, dict) or any(
        was.get(field) != identity[field] for field in _IDENTITY_FIELDS if field in identity
    ):
        named = was.get("path") if isinstance(was, dict) else None
        raise ConfigError(
            f"--resume into {out_dir}: it holds a run of another {kind} ({named}) than "
            f"{identity.get('path')}; run this {kind} into a new --out"
        )
    before = _flat(document.get("settings", {}))
    now = _flat(json.loads(json.dumps(dict(settings))))  # as it reads back
    old_end, new_end = before.pop("end_s", None), now.pop("end_s", None)
    if new_end is not None and (old_end is None or _seconds(new_end) < _seconds(old_end)):
        earlier = "the bag's end" if old_end is None else f"--end {old_end}"
        raise ConfigError(
            f"--resume into {out_dir} with --end {new_end}, before the earlier run's end "
            f"({earlier}): its records after that would stay; pass no --end or a later one"
        )
    differing = [
        f"{key}: {before.get(key)!r} then, {now.get(key)!r} now"
        for key in sorted(set(before) | set(now))
        if before.get(key) != now.get(key)
    ]
    if differing:
        raise ConfigError(
            f"--resume into {out_dir} with other settings than its run ("
            + "; ".join(differing)
            + "): pass the same options again, or run into a new --out"
        )


def claim_out_dir(
    out_dir: Path,
    kind: str,
    identity: Mapping[str, object],
    settings: Mapping[str, object],
    resume: bool,
) -> None:
    """Before a run writes into ``out_dir``: verify it (``resume``) or record the new run.

    Raises:
        ConfigError: see :func:`verify_run`; or ``run.json`` cannot be written.
    """
    if resume:
        verify_run(out_dir, kind, identity, settings)
        if (out_dir / RUN_FILE).exists():
            return
    document = {"lcfusion": __version__, kind: dict(identity), "settings": dict(settings)}
    path = out_dir / RUN_FILE
    partial = path.with_name(RUN_FILE + ".partial")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        partial.write_text(json.dumps(document, indent=2) + "\n", encoding="utf-8")
        partial.replace(path)
    except OSError as err:
        raise ConfigError(f"cannot write {path}: {err.strerror or err}") from err
