"""File helpers shared by the text formats: text in and out, YAML mappings."""

from __future__ import annotations

from pathlib import Path

import yaml

from lcfusion.errors import FormatError, describe_yaml_error


def read_text(file: Path, what: str) -> str:
    """The UTF-8 text of ``file``, a ``what`` file (e.g. ``"extrinsic"``) in error messages.

    Raises:
        FormatError: the file cannot be read; the message names it and the OS reason.
    """
    try:
        return file.read_text(encoding="utf-8")
    except OSError as err:
        raise FormatError(f"cannot read {what} file {file}: {err.strerror}") from err


def write_text(file: Path, text: str, what: str) -> None:
    """Write ``text`` (UTF-8) to ``file``, creating its parent folders.

    Raises:
        FormatError: the file cannot be written; the message names the ``what`` file and the
            OS reason.
    """
    try:
        file.parent.mkdir(parents=True, exist_ok=True)
        file.write_text(text, encoding="utf-8")
    except OSError as err:
        raise FormatError(f"cannot write {what} file {file}: {err.strerror}") from err


def load_yaml_mapping(file: Path, what: str, expected: str) -> dict[object, object]:
    """The top-level mapping of the YAML file ``file``, a ``what`` file in error messages.

    ``expected`` says what the mapping should hold (``"a mapping of …"``), for the message
    raised when the document is not a mapping.

    Raises:
        FormatError: the file cannot be read, is not valid YAML or is not a mapping.
    """
    text = read_text(file, what)
    try:
        raw = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise FormatError(
            f"{what} file {file} is not valid YAML: {describe_yaml_error(err)}"
        ) from err
    if not isinstance(raw, dict):
        raise FormatError(f"{what} file {file} must hold {expected}, got {type(raw).__name__}")
    return raw
