"""A chunked MCAP writer whose per-message cost is one struct pack and two appends (pure).

It writes what ``mcap.writer.Writer`` (mcap 1.6) writes with its defaults: the header; schemas,
channels and messages in chunks (zstd or uncompressed), each chunk followed by its message
indexes; metadata records between chunks; then the data end, a summary (schemas, channels,
statistics, chunk, attachment and metadata indexes), summary offsets and a footer with the
summary's CRC (tests/test_mcap_writer.py compares the bytes). The MCAP library's writer builds
a record object and packs each field of every message and of every message-index entry
separately: about 4 us per message in the in-process graph, whose recorder writes 14 messages a
control tick (58 us of its tick, measured against a recorder that writes nothing). Here a
message is one pack of its fixed fields, and a chunk's message index is an array of (log time,
offset) pairs written in one piece (18 us a tick, the same measurement). The rare records
(header, schemas, channels, metadata, summary) are ``mcap.records``' own. Messages may come in
any order of log time: the indexes keep them as given, and readers sort by log time.
"""

from __future__ import annotations

import struct
import sys
import zlib
from array import array
from typing import BinaryIO

import numpy as np
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

MAGIC = b"\x89MCAP0\r\n"
COMPRESSIONS = ("zstd", "")
_MESSAGE = struct.Struct("<BQHIQQ")  # opcode, record length, channel id, sequence, log time, publish time
_MESSAGE_OPCODE = int(Opcode.MESSAGE)  # an int: struct takes the IntEnum member at about four times the cost
_MESSAGE_FIELDS = 2 + 4 + 8 + 8  # the record's length without its data
_CHUNK_HEAD = struct.Struct("<BQQQQII")  # opcode, length, start, end, uncompressed size, its CRC, name length
_MESSAGE_INDEX_HEAD = struct.Struct("<BQHI")  # opcode, length, channel id, entries' byte length
_U64 = struct.Struct("<Q")


def _record_bytes(record) -> bytes:
    builder = RecordBuilder()
    record.write(builder)
    return builder.end()


class ChunkedMcapWriter:
    """Writes an MCAP file into ``stream`` (a binary file open for writing, positioned at 0).

    Parameters
    ----------
    stream : BinaryIO
        Where the file goes; :meth:`finish` does not close it.
    chunk_size : int
        A chunk is ended once its uncompressed records exceed this many bytes.
    compression : str
        ``"zstd"`` or ``""`` (none), per chunk.
    """

    def __init__(self, stream: BinaryIO, chunk_size: int = 1024 * 1024, compression: str = "zstd") -> None:
        if compression not in COMPRESSIONS:
            raise ValueError(f"MCAP chunk compression must be one of {COMPRESSIONS}, got {compression!r}")
        self._stream, self._chunk_size, self._compression = stream, chunk_size, compression
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        self._chunk = bytearray()
        self._chunk_index: dict[int, array] = {}  # channel id -> flat (log time, offset) pairs of the open chunk (none: no message)
        self._chunk_indexes: list[ChunkIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self.message_counts: dict[int, int] = {}  # channel id -> messages written, in the order channels first had one
        self._start_ns: int | None = None
        self._end_ns = 0

    def start(self, profile: str, library: str) -> None:
        self._stream.write(MAGIC + _record_bytes(Header(profile=profile, library=library)))

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema = Schema(id=len(self._schemas) + 1, name=name, encoding=encoding, data=data)
        self._schemas.append(schema)
        self._chunk += _record_bytes(schema)
        return schema.id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int, metadata: dict[str, str]) -> int:
        channel = Channel(id=len(self._channels) + 1, topic=topic, message_encoding=message_encoding, schema_id=schema_id,
                          metadata=dict(metadata))
        self._channels.append(channel)
        self._chunk += _record_bytes(channel)
        return channel.id

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int | None = None, sequence: int | None = None) -> None:
        """A message on ``channel_id``; ``publish_time`` None: its ``log_time``; ``sequence`` None:
        the channel's messages so far (rosbag2's numbering)."""
        counts = self.message_counts
        n = counts.get(channel_id, 0)
        counts[channel_id] = n + 1
        chunk = self._chunk
        offset = len(chunk)
        index = self._chunk_index.get(channel_id)
        if index is None:
            index = self._chunk_index[channel_id] = array("Q")
        index.append(log_time)
        index.append(offset)
        chunk += _MESSAGE.pack(_MESSAGE_OPCODE, _MESSAGE_FIELDS + len(data), channel_id, n if sequence is None else sequence, log_time,
                               log_time if publish_time is None else publish_time)
        chunk += data
        if len(chunk) > self._chunk_size:
            self._end_chunk()

    def _chunk_span(self) -> tuple[int, int]:
        """The earliest and the latest log time of the open chunk's messages (it has one at least),
        from its message indexes: the messages themselves do not keep them."""
        times = [np.frombuffer(pairs, dtype=np.uint64)[0::2] for pairs in self._chunk_index.values()]
        return int(min(t.min() for t in times)), int(max(t.max() for t in times))

    @property
    def log_time_span(self) -> tuple[int | None, int]:
        """The earliest and the latest log time written, ns (None and 0 before the first message)."""
        first, last = self._start_ns, self._end_ns
        if self._chunk_index:
            start, end = self._chunk_span()
            first = start if first is None else min(first, start)
            last = max(last, end)
        return first, last

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        record = _record_bytes(Metadata(name=name, metadata=dict(data)))
        self._metadata_indexes.append(MetadataIndex(offset=self._stream.tell(), length=len(record), name=name))
        self._stream.write(record)

    def flush(self) -> None:
        """End the open chunk, if it holds a message, and flush the stream."""
        self._end_chunk()
        self._stream.flush()

    def _end_chunk(self) -> None:
        if not self._chunk_index:
            return  # schemas and channels stay for the next chunk, as mcap's writer keeps them
        chunk_start, chunk_end = self._chunk_span()
        records = bytes(self._chunk)
        packed = zstandard.compress(records) if self._compression == "zstd" else records
        name = self._compression.encode()
        body = 8 + 8 + 8 + 4 + 4 + len(name) + 8 + len(packed)
        stream = self._stream
        chunk_offset = stream.tell()
        stream.write(_CHUNK_HEAD.pack(Opcode.CHUNK, body, chunk_start, chunk_end, len(records), zlib.crc32(records), len(name))
                     + name + _U64.pack(len(packed)))
        stream.write(packed)
        index_offset = chunk_offset + 9 + body
        offsets, length = {}, 0
        for channel_id, pairs in self._chunk_index.items():
            if sys.byteorder != "little":
                pairs.byteswap()
            entries = pairs.tobytes()
            offsets[channel_id] = index_offset + length
            stream.write(_MESSAGE_INDEX_HEAD.pack(Opcode.MESSAGE_INDEX, 2 + 4 + len(entries), channel_id, len(entries)) + entries)
            length += 9 + 2 + 4 + len(entries)
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=chunk_start, message_end_time=chunk_end, chunk_start_offset=chunk_offset,
            chunk_length=9 + body, message_index_offsets=offsets, message_index_length=length, compression=self._compression,
            compressed_size=len(packed), uncompressed_size=len(records)))
        self._start_ns = chunk_start if self._start_ns is None else min(self._start_ns, chunk_start)
        self._end_ns = max(self._end_ns, chunk_end)
        self._chunk = bytearray()
        self._chunk_index = {}

    def finish(self) -> None:
        """End the open chunk and write the data end, the summary and the footer (the stream stays open)."""
        self._end_chunk()
        stream = self._stream
        stream.write(_record_bytes(DataEnd(data_section_crc=0)))
        summary_start = stream.tell()
        summary = RecordBuilder()
        offsets = []
        groups = ((Opcode.SCHEMA, self._schemas), (Opcode.CHANNEL, self._channels), (Opcode.STATISTICS, [self._statistics()]),
                  (Opcode.CHUNK_INDEX, self._chunk_indexes), (Opcode.ATTACHMENT_INDEX, []), (Opcode.METADATA_INDEX, self._metadata_indexes))
        for opcode, records in groups:
            group_start = summary.count
            for record in records:
                record.write(summary)
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + group_start,
                                         group_length=summary.count - group_start))
        summary_offset_start = summary_start + summary.count
        for offset in offsets:
            offset.write(summary)
        data = summary.end()
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 8 + 8 + 4, summary_start, summary_offset_start), zlib.crc32(data))
        stream.write(data)
        stream.write(_record_bytes(Footer(summary_start=summary_start, summary_offset_start=summary_offset_start, summary_crc=crc)))
        stream.write(MAGIC)

    def _statistics(self) -> Statistics:
        return Statistics(message_count=sum(self.message_counts.values()), schema_count=len(self._schemas),
                          channel_count=len(self._channels), attachment_count=0, metadata_count=len(self._metadata_indexes),
                          chunk_count=len(self._chunk_indexes), message_start_time=self._start_ns or 0,
                          message_end_time=self._end_ns, channel_message_counts=dict(self.message_counts))
