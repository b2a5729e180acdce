"""Reading a scan from a file of any supported format, chosen by the file's suffix.

* ``.json`` — scan JSON with ROS ``sensor_msgs/LaserScan`` field names
  (:mod:`lcfusion.adapters.formats.scan_json`).
* ``.pcd`` — a PCD point cloud of one planar scan (x, y, z in the laser frame, metres; points
  at exactly 0 are invalid returns), binned into beams by bearing
  (:func:`lcfusion.adapters.formats.pcd.pcd_to_scan`).
"""

from __future__ import annotations

from pathlib import Path

from lcfusion.adapters.formats.pcd import load_pcd_points, pcd_to_scan
from lcfusion.adapters.formats.scan_json import load_scan_json
from lcfusion.core.types import LaserScan
from lcfusion.errors import FormatError

__all__ = ["SCAN_SUFFIXES", "load_scan"]

#: The file suffixes :func:`load_scan` understands.
SCAN_SUFFIXES: tuple[str, ...] = (".json", ".pcd")


def load_scan(path: str | Path, frame_id: str = "laser") -> LaserScan:
    """Load one laser scan from a ``.json`` or ``.pcd`` file.

    ``frame_id`` names the laser frame of a PCD scan (scan JSON carries its own
    ``header.frame_id``). A PCD file's stamp is 0.

    Raises:
        FormatError: an unknown suffix, a missing file, or a malformed file.
    """
    file = Path(path)
    suffix = file.suffix.lower()
    if suffix == ".json":
        return load_scan_json(file)
    if suffix == ".pcd":
        try:
            return pcd_to_scan(load_pcd_points(file), frame_id=frame_id)
        except FormatError as err:
            if str(file) in str(err):
                raise
            raise FormatError(f"PCD file {file}: {err}") from err
    raise FormatError(
        f"scan file {file} has suffix {suffix!r}; supported: {', '.join(SCAN_SUFFIXES)}"
    )
