"""JSON Lines files: append-only, one object per line, safe to resume after a crash.

:class:`JsonLinesFile` writes one strict-JSON object per line and flushes it, so a crash or
Ctrl-C loses nothing already written; :meth:`JsonLinesFile.close` also ``fsync``\\s the file.
Opened to ``append`` (a resumed run), it first repairs what a crash leaves — a half-written or
garbled *last* line is cut off — and refuses anything else that is damaged (a line that is
not a record, with more lines after it) with an error naming the line, instead of dropping
it. The caller may also end the kept part at a valid line (``keep``: a resumed run's
warnings after its last record, which it writes again). :class:`JsonlDetectionSink` is the
:class:`~lcfusion.core.ports.DetectionSink` over such a file, writing each
:class:`~lcfusion.core.frames.FrameRecord` in the schema of
:mod:`lcfusion.adapters.formats.records`; :func:`read_json_lines` reads one back.
"""

from __future__ import annotations

import contextlib
import json
import os
from collections import Counter
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import IO, Any, Literal

from lcfusion.adapters.formats.records import record_document
from lcfusion.core.frames import FrameRecord
from lcfusion.errors import FormatError

__all__ = [
    "JsonLinesFile",
    "JsonlDetectionSink",
    "LineCheck",
    "OpenMode",
    "WarningLog",
    "read_json_lines",
]

#: How a :class:`JsonLinesFile` opens: ``replace`` starts an empty file, ``append`` keeps the
#: file's complete lines (see :class:`JsonLinesFile`) and adds after them.
OpenMode = Literal["replace", "append"]

#: A test of one line's object on ``append``: ``check`` (a line failing it is damage) or
#: ``keep`` (the first line failing it ends the kept part).
LineCheck = Callable[[dict[str, Any]], bool]


def _accept_any(_document: dict[str, Any]) -> bool:
    return True


def _line_object(line: bytes) -> dict[str, Any] | None:
    """The line's JSON object, or ``None`` when it is not one (or not a whole line)."""
    if not line.endswith(b"\n"):
        return None
    try:
        document = json.loads(line)
    except (ValueError, RecursionError):  # not JSON, or nested deeper than any record
        return None
    return document if isinstance(document, dict) else None


class JsonLinesFile:
    """An append-only JSON Lines file.

    Args:
        path: the file (its folder is created).
        mode: ``"replace"`` truncates (or creates) it; ``"append"`` keeps the complete
            records (see the module docstring) and appends after them.
        check: on ``append``, what a line must be to count as a record (default: any
            object); a line failing it, or not JSON, is damage.
        keep: on ``append``, the kept part ends before the first record failing this.

    Attributes:
        last: on ``append``, the last kept object, or ``None``.

    Raises:
        FormatError: the file cannot be opened or written; on ``append``, a damaged line
            that is not the last (naming it).
    """

    def __init__(
        self,
        path: Path,
        mode: OpenMode,
        check: LineCheck | None = None,
        keep: LineCheck | None = None,
    ) -> None:
        self.path = path
        self.last: dict[str, Any] | None = None
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            if mode == "append" and path.exists():
                self._keep_records(check or _accept_any, keep or _accept_any)
            self._handle: IO[str] | None = path.open(
                "a" if mode == "append" else "w", encoding="utf-8"
            )
        except OSError as err:
            raise FormatError(f"cannot open {path} for writing: {err.strerror}") from err

    def _keep_records(self, check: LineCheck, keep: LineCheck) -> None:
        data = self.path.read_bytes()
        lines = data.splitlines(keepends=True)
        good_end = 0
        for number, line in enumerate(lines, start=1):
            document = _line_object(line)
            if document is None or not check(document):
                if number < len(lines):
                    raise FormatError(
                        f"{self.path}: line {number} is damaged ({_damage(line, document)}) "
                        f"and {len(lines) - number} more lines follow it; --resume repairs "
                        "only a damaged last line: keep the lines before it (or move the "
                        "folder away) and run again"
                    )
                break  # a half-written or garbled last line: what a crash leaves
            if not keep(document):
                break
            good_end += len(line)
            self.last = document
        if good_end < len(data):
            with self.path.open("r+b") as handle:
                handle.truncate(good_end)

    def write(self, document: Mapping[str, object]) -> None:
        """Append one object as a line of strict JSON (no NaN) and flush it.

        Raises:
            FormatError: the file was closed, the object holds a non-finite number, or the
                line cannot be written (a full disk, a file size limit): the file is closed
                then, and holds the lines before, perhaps with a part of this one (which
                ``append`` repairs).
        """
        if self._handle is None:
            raise FormatError(f"{self.path} is closed")
        try:
            line = json.dumps(document, allow_nan=False)
        except ValueError as err:
            raise FormatError(f"cannot write a record to {self.path}: {err}") from err
        try:
            self._handle.write(line + "\n")
            self._handle.flush()
        except OSError as err:
            self._abandon()
            raise FormatError(f"cannot write {self.path}: {err.strerror or err}") from err

    def _abandon(self) -> None:
        """Close after a failed write, dropping what could not be written."""
        handle, self._handle = self._handle, None
        if handle is not None:
            with contextlib.suppress(OSError):  # its buffer fails to flush once more
                handle.close()

    def close(self) -> None:
        """Flush, ``fsync`` and close the file (idempotent).

        Raises:
            FormatError: the last lines cannot be written.
        """
        if self._handle is None:
            return
        handle = self._handle
        try:
            handle.flush()
            os.fsync(handle.fileno())
        except OSError as err:
            self._abandon()
            raise FormatError(f"cannot write {self.path}: {err.strerror or err}") from err
        self._handle = None
        handle.close()


class JsonlDetectionSink:
    """The JSON Lines :class:`~lcfusion.core.ports.DetectionSink`: one record per line.

    Args:
        path: the ``detections.jsonl`` file.
        mode: ``"replace"`` or ``"append"`` (resume: keeps the complete records; see
            :class:`JsonLinesFile`).
        check: on ``append``, what a line must be to count as a record (default: any
            object; a line failing it is damage, see :class:`JsonLinesFile`).
    """

    def __init__(self, path: Path, mode: OpenMode = "replace", check: LineCheck | None = None):
        self._file = JsonLinesFile(path, mode, check)

    @property
    def path(self) -> Path:
        """The file written."""
        return self._file.path

    @property
    def last_kept(self) -> dict[str, Any] | None:
        """On ``append``: the last record kept from the earlier run, or ``None``."""
        return self._file.last

    def write(self, record: FrameRecord) -> None:
        """Append ``record`` (the :mod:`~lcfusion.adapters.formats.records` schema), flushed."""
        self._file.write(record_document(record))

    def close(self) -> None:
        """Flush, ``fsync`` and close the file."""
        self._file.close()


def _is_warning(document: dict[str, Any]) -> bool:
    return isinstance(document.get("kind"), str) and "message" in document


class WarningLog:
    """``warnings.jsonl``: one line per message or frame a run could not use, and why.

    Each line is ``{"kind", "message", "stamp", "topic", "index"}`` (``stamp`` in seconds or
    ``null``; ``index`` the candidate frame the warning belongs to, or ``null``):
    :attr:`counts` tallies this run's warnings by kind.

    Args:
        path: the file.
        mode: ``"replace"``, or ``"append"`` (a resumed run: see ``through_index``).
        through_index: on ``append``, keep the earlier run's lines up to the first whose
            ``index`` is above this (those the resumed run writes again); ``None`` keeps
            every complete line.
    """

    def __init__(
        self, path: Path, mode: OpenMode = "replace", through_index: int | None = None
    ) -> None:
        keep: LineCheck | None = None
        if through_index is not None:
            last = through_index

            def keep(document: dict[str, Any]) -> bool:
                index = document.get("index")
                return isinstance(index, int) and index <= last

        self._file = JsonLinesFile(path, mode, _is_warning, keep)
        self.counts: Counter[str] = Counter()

    @property
    def path(self) -> Path:
        """The file written."""
        return self._file.path

    def warn(
        self,
        kind: str,
        message: str,
        stamp_s: float | None,
        topic: str | None,
        index: int | None = None,
    ) -> None:
        """Write one warning line and count it."""
        self.counts[kind] += 1
        self._file.write(
            {"kind": kind, "message": message, "stamp": stamp_s, "topic": topic, "index": index}
        )

    def close(self) -> None:
        """Flush, ``fsync`` and close the file."""
        self._file.close()


def _damage(line: bytes, document: dict[str, Any] | None) -> str:
    if not line.endswith(b"\n"):
        return "no newline"
    if document is None:
        return "not a JSON object"
    return "not a record of this file"


def read_json_lines(path: Path) -> Iterator[dict[str, Any]]:
    """Every complete, parseable object line of ``path`` (none when it does not exist)."""
    if not path.exists():
        return
    with path.open("rb") as handle:
        for line in handle:
            document = _line_object(line)
            if document is not None:
                yield document
