"""The recorder's writer thread writes the bag the recorder wrote in its callbacks: byte for byte."""

import errno
from pathlib import Path

import pytest

from heli_bag_recorder.recording import QueuedRecording
from heli_bag_recorder.writer import BagWriteError, McapBagWriter
from heli_common.ros import messages, topics
from heli_common.ros.scene import SceneDeriver

PERIOD_NS = 2_000_000
FLUSH_NS = 100_000_000  # ten flushes over the 2 s below: chunk boundaries are part of the bytes compared


def _stream(ticks: int = 1000) -> list[tuple[str, bytes, int | None]]:
    """A flight's messages as the recorder takes them: per tick the clock, the state, a command;
    now and then an unstamped message (stamped by the writer with the newest sim time) and a
    pose that is not a PoseStamped (recorded, no scene)."""
    out = []
    for k in range(ticks):
        ns = k * PERIOD_NS
        out += [(topics.CLOCK, messages.clock(ns), ns),
                (topics.POSE, messages.pose(ns, (0.01 * k, 0.0, 1.0), (0.0, 0.0, 0.001 * k)), ns),
                (topics.TWIST, messages.twist(ns, (0.1, 0.0, 0.0), (0.0, 0.0, 0.0)), ns),
                (topics.ACTUATORS, messages.joint(ns, (0.8, 0.0, 0.01, -0.01)), ns)]
        if k % 300 == 7:
            out.append((topics.NODE_CONFIG, b"\x00\x01\x00\x00" + bytes(8), None))
        if k == 500:
            out.append((topics.POSE, messages.clock(ns), ns))
    return out


def _bag(path: Path) -> McapBagWriter:
    bag = McapBagWriter(path)
    bag.add_flight_info("controller: afsmc\n")
    for topic, type_name in topics.TYPES.items():
        bag.add_topic(topic, type_name)
    bag.add_scene_topics()
    return bag


def _reference(path: Path, stream) -> None:
    """What the recorder did in its callbacks: write, the scene after each pose, a flush every FLUSH_NS."""
    bag, scene, next_flush = _bag(path), SceneDeriver(), FLUSH_NS
    for topic, data, ns in stream:
        ns = bag.last_ns if ns is None else ns
        bag.write(topic, data, ns)
        if topic == topics.POSE:
            try:
                for item in scene.from_pose(data):
                    bag.write(*item)
            except ValueError:
                pass
        if ns >= next_flush:
            bag.flush()
            next_flush = ns + FLUSH_NS
    bag.close()


@pytest.mark.parametrize("threaded", [True, False], ids=["writer thread", "inline"])
def test_queued_recording_writes_the_same_bytes_as_the_callbacks_did(tmp_path, threaded):
    stream = _stream()
    _reference(tmp_path / "reference.mcap", stream)
    heard = []
    rec = QueuedRecording(_bag(tmp_path / "queued.mcap"), FLUSH_NS, [lambda *m: heard.append(m)], batch=64, threaded=threaded)
    for item in stream:
        rec.put(*item)
    rec.close()
    assert (tmp_path / "queued.mcap").read_bytes() == (tmp_path / "reference.mcap").read_bytes()
    # The listeners heard every message written, scene included, in the bag's order.
    assert len(heard) == len(stream) + 1000 + 10 and heard[0][0] == topics.CLOCK and heard[2][0] == topics.TF


def test_a_queue_at_its_bound_waits_for_the_writer_and_loses_nothing(tmp_path):
    stream = _stream(300)
    _reference(tmp_path / "reference.mcap", stream)
    rec = QueuedRecording(_bag(tmp_path / "queued.mcap"), FLUSH_NS, [], batch=8, max_queued=16)
    for item in stream:
        rec.put(*item)
        assert len(rec._queue) <= 16 + 1  # the one just put, before its put waited
    rec.close()
    assert (tmp_path / "queued.mcap").read_bytes() == (tmp_path / "reference.mcap").read_bytes()


class _FullDisk:
    """A bag file on a medium that takes nothing more."""

    def tell(self) -> int:
        return 0

    def write(self, _data) -> int:
        raise OSError(errno.ENOSPC, "No space left on device")

    def flush(self) -> None:
        pass


@pytest.mark.parametrize("threaded", [True, False], ids=["writer thread", "inline"])
def test_a_failed_write_is_kept_for_the_recorder_and_ends_the_writing(tmp_path, threaded):
    bag = _bag(tmp_path / "f.mcap")
    rec = QueuedRecording(bag, FLUSH_NS, [], batch=1, threaded=threaded)
    rec.put(topics.CLOCK, messages.clock(0), 0)  # in the open chunk: nothing reaches the file yet
    bag._w._stream = _FullDisk()
    expected = f"flushing bag {tmp_path / 'f.mcap'} failed: No space left on device"
    if threaded:
        rec.put(topics.CLOCK, messages.clock(FLUSH_NS), FLUSH_NS)  # the flush due at FLUSH_NS fails
        rec._thread.join(timeout=10)  # the writer ends at its first failure
        assert not rec._thread.is_alive() and rec.error == expected
        rec.put(topics.CLOCK, messages.clock(FLUSH_NS + PERIOD_NS), FLUSH_NS + PERIOD_NS)  # dropped: the queue has no writer any more
    else:
        with pytest.raises(BagWriteError) as failed:  # inline the caller, the recorder's callback, keeps it
            rec.writer(topics.CLOCK)(messages.clock(FLUSH_NS), FLUSH_NS)
        assert str(failed.value) == expected
    with pytest.raises(BagWriteError, match="finishing bag"):
        rec.close()


def test_a_full_chunk_that_cannot_be_written_fails_as_a_write(tmp_path):
    """The write that fills a chunk writes it to the file; on a full disk it raises what a write raises."""
    bag = McapBagWriter(tmp_path / "f.mcap", chunk_size=16 * 1024)
    bag.add_topic(topics.CLOCK, topics.TYPES[topics.CLOCK])
    rec = QueuedRecording(bag, 10**18, [], threaded=False)
    bag._w._stream = _FullDisk()
    write = rec.writer(topics.CLOCK)
    with pytest.raises(BagWriteError) as failed:
        for k in range(1000):  # 43 bytes a message record: the chunk (its schema and channel first) fills within them
            write(messages.clock(k * PERIOD_NS), k * PERIOD_NS)
    assert str(failed.value) == f"writing bag {tmp_path / 'f.mcap'} failed: No space left on device"
    assert k > 0  # not the first message: the one that filled the chunk


def test_a_listener_that_raises_stops_the_writing_as_a_failed_write_does(tmp_path):
    def broken(*_):
        raise KeyError("channel")

    rec = QueuedRecording(_bag(tmp_path / "f.mcap"), FLUSH_NS, [broken], batch=1)
    rec.put(topics.CLOCK, messages.clock(0), 0)
    rec._thread.join(timeout=10)
    assert not rec._thread.is_alive() and rec.error.startswith("writing bag") and "KeyError" in rec.error
    rec.close()


def test_the_recorder_keeps_no_command_for_the_final_state(tmp_path, domain_id):
    """A flight of n ticks: its commands are those of ticks 0..n-1, however the end races (the chain
    may or may not answer the final state before the flight stops); the final state itself is kept."""
    import rclpy
    from rclpy.context import Context
    from rclpy.parameter import Parameter

    from heli_bag_recorder.node import HeliBagRecorder
    from heli_common.ros import messages

    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    end_ns = 3_000_000_000
    node = HeliBagRecorder(context=ctx, parameter_overrides=[Parameter("output", value=str(tmp_path / "b.mcap")),
                                                             Parameter("end_s", value=end_ns / 1e9)])
    try:
        command, state = node._receiver(topics.ACTUATORS), node._receiver(topics.POSE)
        for ns in (end_ns - 2_000_000, end_ns, end_ns + 2_000_000):
            command(messages.joint(ns, (0.9, 2.9, 0.0, 0.0)))
            state(messages.pose(ns, (0.0, 0.0, 9.0), (0.0, 0.0, 0.0)))
        assert node.last_stamp[topics.ACTUATORS] == end_ns - 2_000_000
        assert node.last_stamp[topics.POSE] == end_ns + 2_000_000  # only commands are cut
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)


@pytest.mark.parametrize("topic, final", [
    (topics.POSE, 3_000_000_000), (topics.DIAGNOSTICS, 3_000_000_000), (topics.ESTIMATE_POSE, 3_000_000_000),
    (topics.ACTUATORS, 2_998_000_000), (topics.ACTUATORS_APPLIED, 2_998_000_000),  # the last stepped tick at 500 Hz
    (topics.IMU, None), (topics.GNSS_ODOMETRY, None), (topics.NODE_CONFIG, None),  # not fixed by the flight's end
])
def test_a_topics_last_stamp_in_a_flight(topic, final):
    from heli_bag_recorder.node import final_stamp_ns

    assert final_stamp_ns(topic, 3_000_000_000, 2_000_000) == final
    assert final_stamp_ns(topic, None, 2_000_000) is None  # a graph started by hand: no end


def test_the_recorder_says_it_has_the_flights_end_once_every_topic_has_its_last_message(tmp_path, domain_id):
    """The done file comes after the final state of every state topic and the last tick of every
    command topic (or the chain's answer to the final state, which is dropped), not before."""
    import rclpy
    from rclpy.context import Context
    from rclpy.parameter import Parameter

    from heli_bag_recorder.node import HeliBagRecorder, final_stamp_ns

    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    end_ns, period_ns = 1_000_000_000, 2_000_000
    done = tmp_path / "recorder.done"
    node = HeliBagRecorder(context=ctx, parameter_overrides=[Parameter("output", value=str(tmp_path / "b.mcap")),
                                                             Parameter("end_s", value=end_ns / 1e9),
                                                             Parameter("done_file", value=str(done))])
    try:
        recorded = {t: node._receiver(t) for t in node.topics}

        def stamped(t, ns):  # the recorder reads only the header's stamp (the same CDR offset in every stamped type)
            return messages.clock(ns) if t == topics.CLOCK else messages.pose(ns, (0.0, 0.0, 9.0), (0.0, 0.0, 0.0))

        waited = {t: final_stamp_ns(t, end_ns, period_ns) for t in recorded}
        waited = {t: ns for t, ns in waited.items() if ns is not None}
        assert topics.ACTUATORS in waited and topics.POSE in waited
        for t, final in waited.items():
            if t != topics.ACTUATORS:
                recorded[t](stamped(t, final - period_ns))
        node._check_done()
        assert not done.exists() and not node.complete  # one tick short everywhere
        for t, final in waited.items():
            if t != topics.ACTUATORS:
                recorded[t](stamped(t, final))
        node._check_done()
        assert not done.exists()  # /heli/actuators: nothing yet
        recorded[topics.ACTUATORS](messages.joint(end_ns, (0.9, 2.9, 0.0, 0.0)))  # the answer to the final state (a failsafe tick before)
        node._check_done()
        assert done.read_text() == "complete\n"
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
