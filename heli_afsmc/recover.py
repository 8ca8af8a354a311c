"""Rebuild a readable bag from one whose writer was killed (no footer, maybe a torn chunk).

Everything up to the last complete chunk is read sequentially with
:class:`mcap.stream_reader.StreamReader` and copied into a new, properly finished file:
header, schemas, channels, messages and metadata. The recorder flushes a chunk every
``flush_interval_s`` of sim time, so at most that much of the flight is lost. Chunks may be
compressed (the recorder writes zstd): the reader decompresses each one, and a chunk whose
compressed bytes are torn or corrupt ends the copy like a torn record. The new file is zstd too.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass
from pathlib import Path

from mcap.exceptions import McapError
from mcap.records import Channel, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from zstandard import ZstdError

from heli_bag_recorder.mcap_writer import ChunkedMcapWriter


@dataclass
class RecoveryReport:
    messages: int
    last_log_time_ns: int | None
    truncated: bool
    out: Path


def recover(src: Path, dst: Path) -> RecoveryReport:
    """Copy every intact record of ``src`` into a finished MCAP file ``dst``."""
    src, dst = Path(src), Path(dst)
    if src.resolve() == dst.resolve():
        raise ValueError("the recovered bag must be a new file (--out), not the damaged one")
    schemas: dict[int, int] = {}
    channels: dict[int, int] = {}
    pending_channels: list[Channel] = []
    count, last, truncated = 0, None, False
    with open(src, "rb") as fin, open(dst, "wb") as fout:
        writer = ChunkedMcapWriter(fout)
        started = False
        try:
            for record in StreamReader(fin, validate_crcs=True).records:
                if isinstance(record, Header):
                    writer.start(profile=record.profile, library=record.library or "heli-afsmc recover")
                    started = True
                elif isinstance(record, Schema):
                    if record.id not in schemas:
                        schemas[record.id] = writer.register_schema(record.name, record.encoding, record.data)
                elif isinstance(record, Channel):
                    if record.id in channels or any(c.id == record.id for c in pending_channels):
                        continue  # the summary section repeats the channels
                    pending_channels.append(record)
                    _register_channels(writer, pending_channels, schemas, channels)
                elif isinstance(record, Message):
                    _register_channels(writer, pending_channels, schemas, channels)
                    if record.channel_id in channels:
                        writer.add_message(channels[record.channel_id], record.log_time, record.data, record.publish_time,
                                           record.sequence)
                        count += 1
                        last = record.log_time if last is None else max(last, record.log_time)
                elif isinstance(record, Metadata):
                    writer.add_metadata(record.name, record.metadata)
        except (McapError, struct.error, zlib.error, ZstdError, EOFError, ValueError):
            truncated = True  # the torn end of a killed recording
        if started:
            writer.finish()
    if not started:
        dst.unlink(missing_ok=True)
        raise ValueError(f"{src} has no MCAP header: it is not a bag, nothing to recover")
    return RecoveryReport(count, last, truncated, dst)


def _register_channels(writer: ChunkedMcapWriter, pending: list[Channel], schemas: dict[int, int], channels: dict[int, int]) -> None:
    for ch in list(pending):
        if ch.schema_id == 0 or ch.schema_id in schemas:
            channels[ch.id] = writer.register_channel(ch.topic, ch.message_encoding, schemas.get(ch.schema_id, 0), ch.metadata)
            pending.remove(ch)
