"""Reading back the MCAP files of ``--mcap``: every message decoded and checked against its
vendored Foxglove schema (with ``jsonschema``, a dev dependency)."""

from __future__ import annotations

import json
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jsonschema
from mcap.reader import make_reader

from lcfusion.adapters.foxglove import schema_document

__all__ = ["McapMessage", "read_mcap"]


@dataclass(frozen=True)
class McapMessage:
    """One message of an MCAP file, decoded."""

    topic: str
    schema: str
    schema_encoding: str
    message_encoding: str
    log_time_ns: int
    data: dict[str, Any]


def read_mcap(path: Path) -> list[McapMessage]:
    """Every message of ``path`` in file order, each validated against its schema.

    Also asserts that the file has its summary (a finished file) and that each channel's
    schema is the vendored one.
    """
    messages = []
    with path.open("rb") as handle:
        reader = make_reader(handle)
        summary = reader.get_summary()
        assert summary is not None, f"{path} has no summary: it was not finished"
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            assert schema is not None, channel.topic
            document = json.loads(message.data)
            assert json.loads(schema.data) == schema_document(schema.name)
            jsonschema.validate(document, schema_document(schema.name))
            messages.append(
                McapMessage(
                    channel.topic,
                    schema.name,
                    schema.encoding,
                    channel.message_encoding,
                    message.log_time,
                    document,
                )
            )
        counts = Counter(m.topic for m in messages)
        by_id = {c.id: c.topic for c in summary.channels.values()}
        assert summary.statistics is not None
        assert {by_id[k]: v for k, v in summary.statistics.channel_message_counts.items()} == counts
    return messages
