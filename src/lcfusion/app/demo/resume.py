"""``demo --resume``: completing a demo folder whose run was cut short (SIGKILL, power loss).

The simulator's state is not saved while it runs, so a resumed demo runs the scenario again
from its first step: the simulation, the renderer and the detector are deterministic, so
the run retraces the interrupted one. What resuming adds is that nothing already written is
lost or silently replaced: ``run.json`` (:mod:`lcfusion.app.run_identity`) names the
scenario (its content hash) and the settings, and a resume refuses another scenario or other
settings; the complete records of ``detections.jsonl`` are kept (a half-written last line is
repaired, damage before it refused), and each is checked against the record the new run
makes for that frame (:class:`ReproducingSink`) instead of being written again. The stop
captures, video, plots and report are written afresh, ending as an uninterrupted run's.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

from lcfusion.adapters.formats.jsonl import JsonlDetectionSink
from lcfusion.adapters.formats.records import record_document
from lcfusion.adapters.sim.scenario import Scenario
from lcfusion.app.config import DetectorConfig
from lcfusion.core.frames import FrameRecord
from lcfusion.errors import ResumeError

__all__ = ["ReproducingSink", "demo_settings", "is_record", "scenario_identity"]

#: Record fields that differ between two runs of the same frames (wall-clock timings).
_UNREPRODUCIBLE = frozenset({"timing_ms"})


def scenario_identity(source: str | Path, scenario: Scenario) -> dict[str, object]:
    """The scenario as ``run.json`` names it: where it came from and its content's hash.

    The hash covers the parsed scenario (every field, defaults filled in), so reformatting
    its YAML or moving it changes nothing, and any change of a value does.
    """
    canonical = json.dumps(scenario.model_dump(mode="json"), sort_keys=True)
    digest = hashlib.sha256(canonical.encode("utf-8")).hexdigest()
    return {"path": str(source), "name": scenario.name, "sha256": digest}


def demo_settings(
    seconds: float | None, parallel: bool, video: bool, tracks: bool, detector: DetectorConfig
) -> dict[str, object]:
    """The settings of a demo run that change what it writes, as JSON-ready values."""
    return {
        "seconds": seconds,
        "parallel": parallel,
        "video": video,
        "tracks": tracks,
        "detector": detector.model_dump(mode="json", exclude={"model": {"threads"}}),
    }


def is_record(document: dict[str, Any]) -> bool:
    """Whether a kept line of ``detections.jsonl`` is a record (what a resume keeps)."""
    return isinstance(document.get("stamp"), int | float) and "detections" in document


def _comparable(document: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in document.items() if k not in _UNREPRODUCIBLE}


class ReproducingSink:
    """A resumed demo's record sink: checks the kept records, appends the rest.

    The first ``len(kept)`` records the run makes must equal the kept ones (timings aside);
    they are not written again. The records after them are appended to ``sink``.

    Raises:
        ResumeError: (from :meth:`write`) a record differs from the kept one of its frame.
    """

    def __init__(self, kept: list[dict[str, Any]], sink: JsonlDetectionSink) -> None:
        self._kept = kept
        self._sink = sink
        self._next = 0

    @property
    def checked(self) -> int:
        """How many kept records the run has reproduced so far."""
        return self._next

    def write(self, record: FrameRecord) -> None:
        """Check ``record`` against the next kept one, or append it once they are used up."""
        if self._next >= len(self._kept):
            self._sink.write(record)
            return
        kept = self._kept[self._next]
        # As it would read back from the file (tuples as lists, floats as JSON keeps them).
        made = json.loads(json.dumps(record_document(record)))
        self._next += 1
        if _comparable(made) != _comparable(kept):
            msg = (
                f"{self._sink.path}: record {self._next} (stamp {kept.get('stamp')}) of the "
                f"interrupted run is not what this run makes for that frame (stamp "
                f"{made.get('stamp')}): the run does not reproduce here (another machine, "
                "library or model file); run the demo again into a new --out"
            )
            raise ResumeError(msg)

    def verify_complete(self) -> None:
        """After the run: it must have made every record the interrupted run kept.

        Raises:
            ResumeError: it ended with fewer records than were kept.
        """
        if self._next < len(self._kept):
            msg = (
                f"{self._sink.path}: the interrupted run wrote {len(self._kept)} records, this "
                f"run made only {self._next}: the run does not reproduce here; run the demo "
                "again into a new --out"
            )
            raise ResumeError(msg)

    def close(self) -> None:
        """Close the file."""
        self._sink.close()
