"""Reading bags back in bounded memory: the batch decoder and the streaming reader against a
message-by-message oracle (the nodes' own decoders, heli_common.ros.messages), on bags with the
odd messages a graph can carry: bad values, foreign frames and names order, malformed buffers,
repeated and out-of-order stamps, zstd and uncompressed chunks."""

import math

import numpy as np
import pytest

from heli_afsmc.bag import decode_batch, read_record
from heli_bag_recorder.writer import McapBagWriter
from heli_common.ros import cdr, messages, topics
from heli_common.signals import ACTUATOR_NAMES
from heli_common.validation import BadMessageError

PERIOD = 2_000_000


def _oracle(msgs):
    """The record as a dict keyed by stamp, message by message (a later message of a stamp wins)."""
    pose, ref, ua, u, skipped = {}, {}, {}, {}, 0
    for topic, data in msgs:
        try:
            if topic == topics.POSE:
                ns, (p, e) = messages.pose_values(data)
                pose[ns] = np.r_[p, e]
            elif topic == topics.REF_POSE:
                ns, (p, _) = messages.pose_values(data)
                ref[ns] = p
            elif topic == topics.ACTUATORS:
                ns, v = messages.joint_values(data)
                ua[ns] = v
            elif topic == topics.VIRTUAL_CONTROL:
                ns, v = messages.wrench_values(data)
                u[ns] = v
        except BadMessageError:
            skipped += 1
    stamps = sorted(set(pose) & set(ref))
    return stamps, pose, ref, ua, u, skipped


def _flight(rng, n, odd):
    msgs = []
    for k in range(n):
        ns = k * PERIOD
        euler = rng.normal(size=3) * 0.3
        msgs.append((topics.POSE, messages.pose(ns, rng.normal(size=3) * 10, euler)))
        msgs.append((topics.REF_POSE, messages.pose(ns, rng.normal(size=3) * 10, (0.0, 0.0, 0.0))))
        if k < n - 1:
            msgs.append((topics.VIRTUAL_CONTROL, messages.wrench(ns, rng.normal(size=4))))
            msgs.append((topics.ACTUATORS, messages.joint(ns, rng.normal(size=4) * 0.1)))
    if odd:
        q = (0.0, 0.0, 0.0, 1.0)
        ns = 5 * PERIOD
        msgs += [
            (topics.POSE, cdr.encode_stamped(7 * PERIOD, "world", (math.nan, 0.0, 0.0, *q))),  # bad value: skipped
            (topics.POSE, cdr.encode_stamped(ns, "elsewhere", (1.0, 2.0, 3.0, *q))),  # foreign frame, same stamp: wins
            (topics.POSE, cdr.encode_stamped(ns, "world", (1.0, 2.0, 3.0, 0.0, 0.0, 0.5, 0.5))),  # not a unit quaternion
            (topics.POSE, messages.pose(ns, (1.0, 2.0, 3.0), (0.0, 0.0, 0.0))[:-3]),  # malformed
            (topics.REF_POSE, messages.pose(3 * PERIOD, (9.0, 9.0, 9.0), (0.0, 0.0, 0.0))),  # repeated stamp: the later wins
            (topics.ACTUATORS, cdr.encode_joint_state(ns, "", list(reversed(ACTUATOR_NAMES)), [0.1, 0.2, 0.3, 0.4])),  # by name
            (topics.ACTUATORS, cdr.encode_joint_state(ns + PERIOD, "", ["theta_m"], [0.1])),  # an actuator missing
            (topics.ACTUATORS, messages.joint(ns + 2 * PERIOD, (0.0, math.inf, 0.0, 0.0))),
            (topics.VIRTUAL_CONTROL, messages.wrench(ns, (1e9, 0.0, 0.0, 0.0))),  # absurd thrust
            (topics.POSE, messages.pose(n * PERIOD + PERIOD, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))),  # a state with no reference
        ]
    return msgs


@pytest.mark.parametrize("probe_count", [("pose", 7), ("wrench", 6)])
def test_decode_batch_equals_the_probe_message_by_message(probe_count):
    from heli_afsmc.bag import _probe_stamped

    rng = np.random.default_rng(1)
    name, count = probe_count
    probe = _probe_stamped(count)
    datas = [cdr.encode_stamped(int(rng.integers(0, 10**15)), frame, tuple(rng.normal(size=count)))
             for frame in ("world", "w", "base_link", "") for _ in range(50)]
    datas += [b"", b"\x00\x01\x00\x00", datas[0][:-1], datas[3] + b"\x00" * 8]
    rng.shuffle(datas)
    ns, values, ok, like = decode_batch(datas, probe, count)
    for i, d in enumerate(datas):
        assert len(datas[like[i]]) == len(d) and cdr._read_header(datas[like[i]])[2] == cdr._read_header(d)[2] if ok[i] else True
        try:
            n_i, v_i, _s, _v = probe(d)
        except cdr.CdrError:
            assert not ok[i]
            continue
        assert ok[i] and ns[i] == n_i and tuple(values[i]) == v_i


@pytest.mark.parametrize("odd", [False, True], ids=["clean", "odd messages"])
@pytest.mark.parametrize("compression", ["zstd", ""], ids=["zstd", "none"])
@pytest.mark.parametrize("batch", [7, 65_536])
def test_streaming_reader_equals_the_message_by_message_oracle(tmp_path, monkeypatch, odd, compression, batch):
    import heli_afsmc.bag as bag_module

    monkeypatch.setattr(bag_module, "BATCH_MESSAGES", batch)  # several batches per topic, or one
    rng = np.random.default_rng(7)
    msgs = _flight(rng, 300, odd)
    order = rng.permutation(len(msgs)) if odd else np.arange(len(msgs))  # out of order in the file
    path = tmp_path / "b.mcap"
    w = McapBagWriter(path, chunk_size=4096, compression=compression)
    for t in (topics.POSE, topics.REF_POSE, topics.ACTUATORS, topics.VIRTUAL_CONTROL, topics.TWIST):
        w.add_topic(t, topics.TYPES[t])
    for k, i in enumerate(order):
        topic, data = msgs[i]
        w.write(topic, data, k)
    w.write(topics.TWIST, messages.twist(0, (1.0, 2.0, 3.0), (0.0, 0.0, 0.0)), 0)  # a topic the record does not read
    w.close()
    in_file_order = [msgs[i] for i in order]
    stamps, pose, ref, ua, u, skipped = _oracle(in_file_order)
    rec = read_record(path)
    np.testing.assert_array_equal(rec.t, np.array(stamps) / 1e9)
    np.testing.assert_array_equal(rec.position, [pose[s][0:3] for s in stamps])
    # Euler angles: numpy's arctan2/arcsin against math's, a few ulp apart at most.
    np.testing.assert_allclose(rec.attitude, [pose[s][3:6] for s in stamps], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(rec.reference, [ref[s] for s in stamps])
    cmd = [s for s in sorted(ua) if s < stamps[-1]]
    np.testing.assert_array_equal(rec.t_command, np.array(cmd) / 1e9)
    np.testing.assert_array_equal(rec.actuators, np.array([ua[s] for s in cmd]).reshape(-1, 4))
    np.testing.assert_array_equal(rec.virtual_control, np.array([u[s] for s in sorted(u) if s < stamps[-1]]).reshape(-1, 4))
    assert rec.skipped_messages == skipped and (skipped > 0) == odd


def test_a_bag_without_summary_is_refused_with_a_hint(tmp_path):
    path = tmp_path / "torn.mcap"
    w = McapBagWriter(path)
    w.add_topic(topics.POSE, topics.TYPES[topics.POSE])
    w.write(topics.POSE, messages.pose(0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)), 0)
    w.flush()
    with pytest.raises(ValueError, match="recover"):
        read_record(path)


@pytest.mark.parametrize("n", [10, 200_000, 200_001, 900_001])
def test_long_lines_are_drawn_as_their_envelope(n):
    from heli_afsmc.figures import ENVELOPE_BUCKETS, MAX_LINE_POINTS, _thin

    rng = np.random.default_rng(n)
    t = np.arange(n) / 500.0
    y = np.cumsum(rng.normal(size=n))
    tt, yy = _thin(t, y)
    if n <= MAX_LINE_POINTS:
        assert tt is t and yy is y
        return
    size = n // ENVELOPE_BUCKETS
    assert len(tt) <= 2 * ENVELOPE_BUCKETS + size and np.all(np.diff(tt) > 0)
    # Every bucket's extremes are kept, so the drawn envelope is the line's.
    body = y[:ENVELOPE_BUCKETS * size].reshape(-1, size)
    kept = set(yy.tolist())
    assert set(body.max(axis=1).tolist()) <= kept and set(body.min(axis=1).tolist()) <= kept
    assert yy.max() == y.max() and yy.min() == y.min()


def test_a_chunk_that_fails_its_crc_is_damage_not_data(tmp_path):
    """A bit flipped inside a chunk that still reads (uncompressed here): its CRC says so, and the
    figures are refused rather than computed from the changed bytes."""
    from heli_afsmc.bag import BagError, iter_raw, metrics_from_bag

    path = tmp_path / "flight.mcap"
    w = McapBagWriter(path, compression="")
    w.add_topic(topics.POSE, topics.TYPES[topics.POSE])
    for k in range(50):
        w.write(topics.POSE, messages.pose(k * 2_000_000, (float(k), 0.0, 0.0), (0.0, 0.0, 0.0)), k * 2_000_000)
    w.close()
    assert len(list(iter_raw(path, [topics.POSE]))) == 50
    data = bytearray(path.read_bytes())
    at = data.index(messages.pose(40 * 2_000_000, (40.0, 0.0, 0.0), (0.0, 0.0, 0.0)))
    data[at + 30] ^= 0x04  # a bit of the 41st pose's position
    path.write_bytes(bytes(data))
    with pytest.raises(ValueError, match="fails its CRC"):
        list(iter_raw(path, [topics.POSE]))
    with pytest.raises(BagError, match="fails its CRC"):
        metrics_from_bag(path)


@pytest.mark.parametrize("pace, counts, lost", [
    (0.0, "complete", {}),
    (0.0, {"/heli/pose": 3000, "/heli/actuators": 2990}, {"/heli/pose": 1, "/heli/actuators": 10}),
    (1.0, {"/heli/actuators": 2990}, {}),  # paced: a tick in failsafe has no command
    (1.0, {"/trajectory/accel": 2001}, {"/trajectory/accel": 1000}),
])
def test_a_bag_says_which_messages_of_the_flight_it_lacks(pace, counts, lost):
    """3000 ticks stepped: 3001 states, 3000 applied actuators and, in lockstep, 3000 commands."""
    from heli_afsmc.bag import lost_messages
    from heli_common.ros import topics

    full = {t: 3001 for t in topics.PER_STATE_TOPICS} | {t: 3000 for t in topics.COMMANDS}
    assert lost_messages(full | ({} if counts == "complete" else counts), {"ticks": 3000, "pace": pace}) == lost
    assert lost_messages({}, {"pace": pace}) == {}  # no count of the plant's steps: nothing to compare with
