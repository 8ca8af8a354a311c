"""The chunked MCAP writer writes the MCAP library's file byte for byte, and every reader reads it."""

from __future__ import annotations

import io

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from heli_bag_recorder.mcap_writer import ChunkedMcapWriter


def _calls(rng: np.random.Generator, n: int) -> list[tuple]:
    """Schemas, channels, messages (log times out of order now and then, sizes from 0 to 300
    bytes) and metadata between them, as a recorder sends them."""
    calls = [("schema", "a/msg/A", "ros2msg", b"float64 x"), ("schema", "b/msg/B", "ros2msg", b"string s"),
             ("channel", "/a", "cdr", 1, {"offered_qos_profiles": "- depth: 1\n"}), ("channel", "/b", "cdr", 2, {}),
             ("channel", "/c", "cdr", 1, {"k": "v"})]
    seq = {1: 0, 2: 0, 3: 0}
    for k in range(n):
        channel = int(rng.integers(1, 4))
        t = (k + 1) * 2_000_000 - int(rng.integers(0, 3)) * 1_000_000  # now and then older than the one before
        calls.append(("message", channel, t, rng.bytes(int(rng.integers(0, 300))), t, seq[channel]))
        seq[channel] += 1
        if k == n // 3:
            calls.append(("metadata", "heli_afsmc", {"flight": "test"}))
        if k == n // 2:
            calls.append(("flush",))
    calls.append(("metadata", "rosbag2", {"serialized_metadata": "x: 1\n"}))
    return calls


def _write(writer, calls) -> None:
    writer.start(profile="ros2", library="heli-afsmc")
    for name, *args in calls:
        if name == "schema":
            writer.register_schema(*args)
        elif name == "channel":
            writer.register_channel(*args)
        elif name == "message":
            writer.add_message(*args)
        elif name == "metadata":
            writer.add_metadata(*args)
        else:
            writer.flush()
    writer.finish()


@pytest.mark.parametrize("n", [0, 1, 5000])
@pytest.mark.parametrize("compression", ["zstd", ""])
@pytest.mark.parametrize("chunk_size", [1024, 256 * 1024])
def test_the_file_is_the_mcap_library_writers_byte_for_byte(n, compression, chunk_size):
    calls = _calls(np.random.default_rng(n), n)
    ours, theirs = io.BytesIO(), io.BytesIO()
    _write(ChunkedMcapWriter(ours, chunk_size=chunk_size, compression=compression), calls)
    _write(Writer(theirs, chunk_size=chunk_size, compression=CompressionType.ZSTD if compression else CompressionType.NONE), calls)
    assert ours.getvalue() == theirs.getvalue()


def test_every_reader_reads_it_with_its_crcs_checked():
    calls = _calls(np.random.default_rng(3), 2000)
    f = io.BytesIO()
    _write(ChunkedMcapWriter(f, chunk_size=4096), calls)
    sent = [(c[1], c[2], c[3], c[5]) for c in calls if c[0] == "message"]
    reader = make_reader(io.BytesIO(f.getvalue()), validate_crcs=True)
    summary = reader.get_summary()
    assert summary.statistics.message_count == len(sent) and len(summary.chunk_indexes) > 1
    got = [(ch.id, m.log_time, m.data, m.sequence) for _, ch, m in reader.iter_messages(log_time_order=False)]
    assert got == sent  # in the file's order
    by_time = [m.log_time for _, _, m in make_reader(io.BytesIO(f.getvalue())).iter_messages(log_time_order=True)]
    assert by_time == sorted(t for _, t, _, _ in sent)  # the message indexes place every message
    streamed = [r for r in StreamReader(io.BytesIO(f.getvalue()), emit_chunks=False, validate_crcs=True).records
                if type(r).__name__ == "Message"]
    assert [(m.channel_id, m.log_time, m.data, m.sequence) for m in streamed] == sent  # what recovery reads


def test_an_unknown_compression_is_refused():
    with pytest.raises(ValueError, match="compression"):
        ChunkedMcapWriter(io.BytesIO(), compression="lz4")
