"""Which bag an output folder came from: a fingerprint of its files, cheap to compute.

A ROS 1 bag keeps its header at the start and its index (connections, chunk infos) at the
end; an MCAP file its summary at the end; a rosbag2 folder its ``metadata.yaml``. The
fingerprint hashes each file's size with its first and last :data:`SPAN_BYTES` (so all of a
``metadata.yaml``), and the names of a folder's files, so it reads at most a few MiB whatever
the bag's size, yet changes when a bag is re-recorded, cut short, appended to or swapped for
another. It does not see a
change confined to the middle of a large file with the size unchanged (a bit flip in one
message), which no resume check short of reading the whole bag would.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

from lcfusion.adapters.rosbag.reader import resolve_bag_path
from lcfusion.errors import BagError

__all__ = ["SPAN_BYTES", "BagFingerprint", "bag_fingerprint"]

#: Bytes hashed at each end of every file of a bag.
SPAN_BYTES = 1 << 20


@dataclass(frozen=True)
class BagFingerprint:
    """A bag's identity for ``--resume``.

    Attributes:
        path: the bag's resolved path (informative: a bag that moved is the same bag).
        size: its files' total size, bytes.
        sha256: the hash of its files' sizes, names within a folder, and ends.
    """

    path: str
    size: int
    sha256: str

    def as_dict(self) -> dict[str, object]:
        """JSON-ready view."""
        return {"path": self.path, "size": self.size, "sha256": self.sha256}


def _file_digest(path: Path, name: str) -> tuple[int, bytes]:
    """A file's size and the hash of ``name``, its size and its ends."""
    size = path.stat().st_size
    digest = hashlib.sha256(f"{name}\0{size}\0".encode())
    with path.open("rb") as handle:
        digest.update(handle.read(SPAN_BYTES))
        if size > SPAN_BYTES:
            handle.seek(max(SPAN_BYTES, size - SPAN_BYTES))
            digest.update(handle.read(SPAN_BYTES))
    return size, digest.digest()


def bag_fingerprint(path: str | Path) -> BagFingerprint:
    """The fingerprint of the bag at ``path`` (any path :class:`BagReader` opens).

    Raises:
        BagError: nothing at ``path``, a folder that is not a rosbag2 bag, or a file that
            cannot be read.
    """
    bag, _format = resolve_bag_path(path)
    files = sorted(p for p in bag.iterdir() if p.is_file()) if bag.is_dir() else [bag]
    digest = hashlib.sha256()
    size = 0
    try:
        for file in files:
            # a folder's member names matter; a single file's name does not (it may move)
            file_size, file_digest = _file_digest(file, file.name if bag.is_dir() else "")
            size += file_size
            digest.update(file_digest)
    except OSError as err:
        raise BagError(f"cannot read bag {bag}: {err.strerror or err}") from err
    return BagFingerprint(str(bag.resolve()), size, digest.hexdigest())
