"""Output folders: created for a command's files, or one clear error saying why not."""

from __future__ import annotations

from pathlib import Path

from lcfusion.errors import FormatError

__all__ = ["output_folder"]


def output_folder(folder: Path) -> Path:
    """Create ``folder`` (and its parents) for a command's outputs; return it.

    Raises:
        FormatError: it names a file, or it cannot be created (an unwritable place); the
            message names the folder and the reason.
    """
    if folder.exists() and not folder.is_dir():
        raise FormatError(f"the output folder {folder} is a file")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise FormatError(f"cannot create the output folder {folder}: {err.strerror}") from err
    return folder
