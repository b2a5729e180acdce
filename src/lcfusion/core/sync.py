"""Pairing laser scans with camera images by header stamp.

The rule, shared by the batch function :func:`pair_by_stamp` and the streaming
:class:`StreamSynchronizer` (the batch function *is* the streaming one fed in stamp order):

* An image's stamp is first moved onto the scan clock: ``t_image + offset_s``.
* Scans are decided in stamp order. A scan takes the nearest unused image whose corrected stamp
  is within ``slop_s`` of its own (ties: the earlier image), except that it leaves alone the
  image that the *next* scan (if that one lies within ``2·slop_s``) would take and is strictly
  nearer to — a one-scan look-ahead, so a 40 Hz laser does not steal the image of the scan that
  was really taken with it.
* Each image is used at most once. A second message with exactly the stamp of a pending one
  of the same stream is dropped as a ``duplicate``.
* The streaming synchroniser tolerates messages arriving out of stamp order by up to
  ``max_delay_s``; an older message is dropped as ``late``. It decides a scan once every
  message that could change the decision has arrived, so its latency is about
  ``3·slop_s + max_delay_s``, and it holds at most ``max_pending`` messages per stream (the
  oldest pending message is dropped as ``overflow`` beyond that), so memory stays bounded when
  one stream stops.

Everything is in seconds on the scan's clock; payloads are opaque (a decoded scan, a raw
message, anything).
"""

from __future__ import annotations

import bisect
import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import Enum
from typing import Generic, TypeVar

from lcfusion.errors import SyncError

__all__ = [
    "DropReason",
    "Pair",
    "StreamSynchronizer",
    "SyncConfig",
    "SyncReport",
    "SyncResult",
    "pair_by_stamp",
]

ScanT = TypeVar("ScanT")
ImageT = TypeVar("ImageT")
T = TypeVar("T")


class DropReason(str, Enum):
    """Why a scan or an image was not paired."""

    NO_MATCH = "no_match"
    """Scan: no unused image within the slop. Image: no scan took it."""
    DUPLICATE = "duplicate"
    """A pending message of the same stream already has exactly this stamp."""
    LATE = "late"
    """Arrived more than ``max_delay_s`` behind the newest message of its stream."""
    OVERFLOW = "overflow"
    """Pushed out of a full pending buffer (the other stream stalled)."""
    NOT_FINITE = "not_finite"
    """The stamp is NaN or infinite."""


@dataclass(frozen=True)
class SyncConfig:
    """Parameters of scan/image pairing.

    Attributes:
        slop_s: largest allowed |t_scan − (t_image + offset_s)|, seconds, > 0 (default 50 ms).
        offset_s: fixed offset added to every image stamp to bring it onto the scan clock,
            seconds (e.g. −0.03 if the camera stamps 30 ms late).
        max_delay_s: how far behind its stream's newest message a message may arrive and still
            be used (streaming only), seconds, ≥ 0.
        max_pending: most messages held per stream while waiting, ≥ 2.
    """

    slop_s: float = 0.05
    offset_s: float = 0.0
    max_delay_s: float = 0.0
    max_pending: int = 256

    def __post_init__(self) -> None:
        if not (math.isfinite(self.slop_s) and self.slop_s > 0.0):
            raise SyncError(f"slop_s must be a positive finite number, got {self.slop_s}")
        if not math.isfinite(self.offset_s):
            raise SyncError(f"offset_s must be finite, got {self.offset_s}")
        if not (math.isfinite(self.max_delay_s) and self.max_delay_s >= 0.0):
            raise SyncError(f"max_delay_s must be finite and >= 0, got {self.max_delay_s}")
        if self.max_pending < 2:
            raise SyncError(f"max_pending must be >= 2, got {self.max_pending}")


@dataclass(frozen=True)
class Pair(Generic[ScanT, ImageT]):
    """A scan and the image paired with it.

    Attributes:
        scan_stamp_s: the scan's stamp, seconds.
        image_stamp_s: the image's own stamp (before the offset), seconds.
        dt_s: ``image_stamp_s + offset_s − scan_stamp_s``, seconds, ``|dt_s| ≤ slop_s``.
        scan: the scan payload pushed with it.
        image: the image payload pushed with it.
    """

    scan_stamp_s: float
    image_stamp_s: float
    dt_s: float
    scan: ScanT
    image: ImageT


@dataclass
class SyncReport:
    """Running counts of a synchronisation: what was seen, paired and dropped, and why.

    ``scans_seen == pairs + sum(scans_dropped.values()) + scans_pending`` and likewise for
    images (``images_seen == pairs + sum(images_dropped.values()) + images_pending``).
    """

    scans_seen: int = 0
    images_seen: int = 0
    pairs: int = 0
    scans_dropped: Counter[DropReason] = field(default_factory=Counter)
    images_dropped: Counter[DropReason] = field(default_factory=Counter)
    scans_pending: int = 0
    images_pending: int = 0
    max_abs_dt_s: float = 0.0

    def as_dict(self) -> dict[str, object]:
        """A JSON-ready view (reason names as keys)."""
        return {
            "scans_seen": self.scans_seen,
            "images_seen": self.images_seen,
            "pairs": self.pairs,
            "scans_dropped": {r.value: n for r, n in sorted(self.scans_dropped.items())},
            "images_dropped": {r.value: n for r, n in sorted(self.images_dropped.items())},
            "scans_pending": self.scans_pending,
            "images_pending": self.images_pending,
            "max_abs_dt_s": self.max_abs_dt_s,
        }


@dataclass(frozen=True)
class SyncResult:
    """Result of :func:`pair_by_stamp`: ``(scan_index, image_index)`` pairs and the report.

    ``pairs`` is sorted by scan stamp; indices refer to the input sequences.
    """

    pairs: list[tuple[int, int]]
    report: SyncReport


@dataclass(order=True)
class _Pending(Generic[T]):
    stamp_s: float
    seq: int
    payload: T = field(compare=False)


class StreamSynchronizer(Generic[ScanT, ImageT]):
    """Online scan/image pairing with bounded memory (see the module docstring for the rule).

    Push messages as they arrive; every push returns the pairs it made final, oldest first.
    Call :meth:`flush` at the end of the stream to decide what is still pending. Typical use
    in a ROS node::

        sync: StreamSynchronizer[LaserScan, Image] = StreamSynchronizer(SyncConfig(slop_s=0.05))
        def on_scan(msg): handle(sync.push_scan(stamp_of(msg), msg))
        def on_image(msg): handle(sync.push_image(stamp_of(msg), msg))

    Not thread-safe: serialise the pushes (one callback queue, or a lock).
    """

    def __init__(self, config: SyncConfig | None = None) -> None:
        """Start an empty synchroniser with ``config`` (default :class:`SyncConfig`)."""
        self.config = config if config is not None else SyncConfig()
        self._report = SyncReport()
        self._scans: list[_Pending[ScanT]] = []
        self._images: list[_Pending[ImageT]] = []
        self._newest_scan_s = -math.inf
        self._newest_image_s = -math.inf
        self._seq = 0

    @property
    def report(self) -> SyncReport:
        """The counts so far (a live object; pending counts are current)."""
        self._report.scans_pending = len(self._scans)
        self._report.images_pending = len(self._images)
        return self._report

    def push_scan(self, stamp_s: float, scan: ScanT) -> list[Pair[ScanT, ImageT]]:
        """Add a scan stamped ``stamp_s`` (seconds); returns the pairs now final."""
        self._report.scans_seen += 1
        reason = self._admit(stamp_s, self._scans, self._newest_scan_s)
        if reason is not None:
            self._report.scans_dropped[reason] += 1
            return self._decide(final=False)
        self._newest_scan_s = max(self._newest_scan_s, stamp_s)
        self._insert(self._scans, stamp_s, scan, self._report.scans_dropped)
        return self._decide(final=False)

    def push_image(self, stamp_s: float, image: ImageT) -> list[Pair[ScanT, ImageT]]:
        """Add an image stamped ``stamp_s`` (camera clock, seconds); returns pairs now final."""
        self._report.images_seen += 1
        corrected = stamp_s + self.config.offset_s
        reason = self._admit(corrected, self._images, self._newest_image_s)
        if reason is not None:
            self._report.images_dropped[reason] += 1
            return self._decide(final=False)
        self._newest_image_s = max(self._newest_image_s, corrected)
        self._insert(self._images, corrected, image, self._report.images_dropped)
        return self._decide(final=False)

    def flush(self) -> list[Pair[ScanT, ImageT]]:
        """Decide every pending scan as if both streams had ended; drops leftover images."""
        pairs = self._decide(final=True)
        if self._images:
            self._report.images_dropped[DropReason.NO_MATCH] += len(self._images)
            self._images.clear()
        return pairs

    def _admit(
        self, stamp_s: float, pending: Sequence[_Pending[T]], newest: float
    ) -> DropReason | None:
        if not math.isfinite(stamp_s):
            return DropReason.NOT_FINITE
        if stamp_s < newest - self.config.max_delay_s:
            return DropReason.LATE
        index = bisect.bisect_left([p.stamp_s for p in pending], stamp_s)
        if index < len(pending) and pending[index].stamp_s == stamp_s:
            return DropReason.DUPLICATE
        return None

    def _insert(
        self,
        pending: list[_Pending[T]],
        stamp_s: float,
        payload: T,
        dropped: Counter[DropReason],
    ) -> None:
        self._seq += 1
        bisect.insort(pending, _Pending(stamp_s, self._seq, payload))
        if len(pending) > self.config.max_pending:
            del pending[0]
            dropped[DropReason.OVERFLOW] += 1

    def _nearest_image(self, stamp_s: float) -> int | None:
        """Index of the pending image nearest to ``stamp_s`` within the slop (ties: earlier)."""
        stamps = [p.stamp_s for p in self._images]
        lo = bisect.bisect_left(stamps, stamp_s - self.config.slop_s)
        hi = bisect.bisect_right(stamps, stamp_s + self.config.slop_s)
        best: int | None = None
        for index in range(lo, hi):
            if best is None or abs(stamps[index] - stamp_s) < abs(stamps[best] - stamp_s):
                best = index
        return best

    def _ready(self, stamp_s: float) -> bool:
        """Whether every message that can change this scan's decision has arrived."""
        slop = self.config.slop_s
        scan_watermark = self._newest_scan_s - self.config.max_delay_s
        image_watermark = self._newest_image_s - self.config.max_delay_s
        # The next scan (within 2·slop) and every image that it or this scan may take
        # (up to 3·slop ahead) must be in before the look-ahead rule can be applied.
        return scan_watermark > stamp_s + 2.0 * slop and image_watermark > stamp_s + 3.0 * slop

    def _decide(self, *, final: bool) -> list[Pair[ScanT, ImageT]]:
        pairs: list[Pair[ScanT, ImageT]] = []
        slop = self.config.slop_s
        while self._scans and (final or self._ready(self._scans[0].stamp_s)):
            scan = self._scans.pop(0)
            reserved: int | None = None
            if self._scans and self._scans[0].stamp_s - scan.stamp_s <= 2.0 * slop:
                following = self._scans[0].stamp_s
                reserved = self._nearest_image(following)
                if reserved is not None and abs(self._images[reserved].stamp_s - following) >= abs(
                    self._images[reserved].stamp_s - scan.stamp_s
                ):
                    reserved = None
            chosen = self._choose(scan.stamp_s, reserved)
            if chosen is None:
                self._report.scans_dropped[DropReason.NO_MATCH] += 1
            else:
                image = self._images.pop(chosen)
                dt = image.stamp_s - scan.stamp_s
                self._report.pairs += 1
                self._report.max_abs_dt_s = max(self._report.max_abs_dt_s, abs(dt))
                pairs.append(
                    Pair(
                        scan.stamp_s,
                        image.stamp_s - self.config.offset_s,
                        dt,
                        scan.payload,
                        image.payload,
                    )
                )
            self._prune_images(scan.stamp_s)
        return pairs

    def _choose(self, stamp_s: float, reserved: int | None) -> int | None:
        stamps = [p.stamp_s for p in self._images]
        lo = bisect.bisect_left(stamps, stamp_s - self.config.slop_s)
        hi = bisect.bisect_right(stamps, stamp_s + self.config.slop_s)
        best: int | None = None
        for index in range(lo, hi):
            if index == reserved:
                continue
            if best is None or abs(stamps[index] - stamp_s) < abs(stamps[best] - stamp_s):
                best = index
        return best

    def _prune_images(self, decided_scan_s: float) -> None:
        """Drop images that no scan still to come can take."""
        horizon = decided_scan_s - self.config.slop_s
        while self._images and self._images[0].stamp_s < horizon:
            self._images.pop(0)
            self._report.images_dropped[DropReason.NO_MATCH] += 1


def pair_by_stamp(
    scan_stamps_s: Sequence[float],
    image_stamps_s: Sequence[float],
    config: SyncConfig | None = None,
) -> SyncResult:
    """Pair scans with images by stamp (seconds), each image at most once.

    The inputs may be in any order and contain duplicates; they are sorted first, so nothing
    is ``late``. Returns ``(scan_index, image_index)`` pairs sorted by scan stamp and a
    :class:`SyncReport`. ``max_delay_s`` and ``max_pending`` of ``config`` are ignored.
    """
    cfg = config if config is not None else SyncConfig()
    batch_cfg = SyncConfig(
        slop_s=cfg.slop_s,
        offset_s=cfg.offset_s,
        max_delay_s=0.0,
        max_pending=max(2, len(scan_stamps_s) + len(image_stamps_s) + 2),
    )
    sync: StreamSynchronizer[int, int] = StreamSynchronizer(batch_cfg)
    events: list[tuple[float, int, int]] = [
        (float(t), 0, i) for i, t in enumerate(scan_stamps_s)
    ] + [(float(t) + cfg.offset_s, 1, i) for i, t in enumerate(image_stamps_s)]
    # NaN stamps sort unpredictably: push them first so they are counted and dropped.
    events.sort(
        key=lambda e: (math.isfinite(e[0]), e[0] if math.isfinite(e[0]) else 0.0, e[1], e[2])
    )
    pairs: list[Pair[int, int]] = []
    for _, kind, index in events:
        if kind == 0:
            pairs.extend(sync.push_scan(float(scan_stamps_s[index]), index))
        else:
            pairs.extend(sync.push_image(float(image_stamps_s[index]), index))
    pairs.extend(sync.flush())
    return SyncResult([(p.scan, p.image) for p in pairs], sync.report)
