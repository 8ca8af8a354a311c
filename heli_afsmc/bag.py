"""Read a flight back from a bag: the record the metrics and figures are computed from.

Bounded memory: the bag is streamed chunk by chunk (each decompressed once, then dropped), and
only the messages of the topics asked for are kept, decoded straight into arrays preallocated
from the summary's per-channel message counts. A 30-minute flight's bag reads back in a few
hundred MB (BENCHMARKS.md), where holding every message would take several GB.
"""

from __future__ import annotations

import dataclasses
import json
import struct
import zlib
from collections.abc import Iterable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import yaml
from mcap.reader import make_reader

from heli_afsmc.analysis.metrics import FlightRecord
from heli_common.ros import cdr, topics
from heli_common.signals import ACTUATOR_NAMES
from heli_common.validation import ACTUATOR_MAX_RAD, POSITION_MAX_M, QUATERNION_NORM_TOL, THRUST_MAX_N, TORQUE_MAX_NM

_OP_MESSAGE = 0x05
_OP_CHUNK = 0x06
_RECORD = struct.Struct("<BQ")  # opcode, length
_MESSAGE = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time
_CHUNK = struct.Struct("<QQQI")  # start, end, uncompressed size, uncompressed crc


class BagError(ValueError):
    """A bag cannot be read; the message says why and what to do."""


MCAP_MAGIC = b"\x89MCAP0\r\n"


def check_bag(path: Path | str) -> Path:
    """``path`` if it is a complete MCAP file; else :class:`BagError` saying what it is instead.

    A file that starts like MCAP but has no footer is what a killed recorder leaves:
    ``heli-afsmc recover`` rebuilds it."""
    path = Path(path)
    if path.exists() and not path.is_file() and not path.is_dir():  # a FIFO would wait for a writer forever
        raise BagError(f"{path} is not a regular file, not an .mcap bag file")
    try:
        with open(path, "rb") as f:
            head = f.read(len(MCAP_MAGIC))
            f.seek(0, 2)
            size = f.tell()
            f.seek(max(0, size - len(MCAP_MAGIC)))
            tail = f.read()
    except IsADirectoryError:
        raise BagError(f"{path} is a directory, not an .mcap bag file") from None
    except OSError as exc:
        raise BagError(f"cannot read {path}: {exc.strerror or exc}") from None
    if size == 0:
        raise BagError(f"{path} is empty")
    if head != MCAP_MAGIC:
        raise BagError(f"{path} is not an MCAP bag (no MCAP magic at its start)")
    if tail != MCAP_MAGIC:
        raise BagError(f"{path} has no MCAP footer: its recorder was stopped before finishing it; "
                       f"`heli-afsmc recover {path}` rebuilds a readable bag from it")
    return path


@contextmanager
def reading_damage(path: Path | str):
    """Whatever reading the checked bag ``path`` inside the block finds wrong with it, raised as
    one :class:`BagError` line."""
    from mcap.exceptions import McapError
    from zstandard import ZstdError

    try:
        yield
    except BagError:
        raise
    except ValueError as exc:  # what the readers below say of a bag they cannot use (no summary, not CDR, ...)
        raise BagError(f"{path}: {exc}") from None
    except (McapError, EOFError, OSError, struct.error, KeyError, IndexError, UnicodeDecodeError, yaml.YAMLError, ZstdError) as exc:
        why = " ".join(str(exc).split())  # one line, whatever the reader's message holds (YAML's quotes the bad line)
        raise BagError(f"{path} is damaged ({type(exc).__name__}: {why}); `heli-afsmc recover {path}` may rescue what is readable") from None


def _reading(path: Path | str, read):
    """``read(file)`` on a checked bag, any damage inside it reported as :class:`BagError`."""
    path = check_bag(path)
    with reading_damage(path), open(path, "rb") as f:
        return read(f)


def flight_info(path: Path | str) -> dict:
    """What flew a bag: the ``heli_afsmc`` metadata the engines write (controller, engine, scenario);
    for a graph started by hand, what its nodes announced on ``/heli/node_config``; {} for a foreign bag.
    ``node_config`` maps each node that announced its configuration (``/heli/node_config``) to the
    digest, params files and parameters it started with."""
    def read(f):
        reader = make_reader(f)
        configs = {}
        for _schema, _channel, message in reader.iter_messages(topics=[topics.NODE_CONFIG]):
            doc = json.loads(_ros_string(message.data))
            configs.setdefault(doc["node"], doc)  # the configuration each node started with
        f.seek(0)
        for m in make_reader(f).iter_metadata():
            if m.name == "heli_afsmc":
                info = yaml.safe_load(m.metadata.get("flight", "")) or {}
                info = info if isinstance(info, dict) else {}
                break
        else:
            info = _info_from_configs(configs)
        if configs:
            info["node_config"] = node_config_summary(configs)
        return info

    return _reading(path, read)


def _limits_of_flight(record: FlightRecord, info: dict) -> None:
    """Fill ``record``'s tilt limit, inverter limits and servo range from what flew it (its nodes'
    announced parameters and its scenario), where the bag says."""
    from heli_afsmc.analysis.metrics import servo_range
    from heli_common.scenario import scenario_from_dict

    configs = info.get("node_config") or {}
    ctrl, inv = ((configs.get(n) or {}).get("parameters") or {} for n in ("heli_controller_node", "heli_inverter_node"))
    if record.tilt_max_deg is None and "shared.tilt_max_deg" in ctrl:
        record.tilt_max_deg = float(ctrl["shared.tilt_max_deg"])
    if record.actuator_limits is None and all(f"limits.{n}" in inv for n in ACTUATOR_NAMES):
        record.actuator_limits = np.array([inv[f"limits.{n}"] for n in ACTUATOR_NAMES], dtype=float)
    if record.servo_range is None and info.get("scenario"):
        try:
            record.servo_range = servo_range(scenario_from_dict(info["scenario"]).actuators)
        except (KeyError, ValueError, TypeError):
            pass  # a scenario this version cannot read: no servo figures


def _ros_string(data: bytes) -> str:
    """The text of a CDR std_msgs/String (encapsulation, uint32 length with the NUL, bytes)."""
    (n,) = struct.unpack_from("<I" if data[1] == 1 else ">I", data, 4)
    return data[8:8 + n - 1].decode()


def node_config_summary(configs: dict) -> dict:
    """Per node of ``/heli/node_config`` documents: what flew it (digest, params files, parameters)."""
    return {n: {k: c[k] for k in ("parameters_sha256", "params_files", "parameters")} for n, c in configs.items()}


def _info_from_configs(configs: dict) -> dict:
    if not configs:
        return {}
    from heli_common.scenario import scenario_from_parameters

    info: dict = {"engine": "nodes", "node_config": node_config_summary(configs)}
    ctrl = configs.get("heli_controller_node")
    if ctrl:
        info["controller"] = ctrl["parameters"].get("controller")
    sim = configs.get("heli_sim_node")
    if sim:
        try:
            info["scenario"] = scenario_from_parameters(sim["parameters"], read_files=False).to_dict()
        except (KeyError, ValueError, TypeError):
            pass  # an older or foreign plant: the scenario stays unknown
    return info


def _decompress(compression: str, data: bytes, size: int) -> bytes:
    if compression == "":
        return data
    if compression == "zstd":
        import zstandard

        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == "lz4":
        import lz4.frame

        return lz4.frame.decompress(data)
    raise ValueError(f"unknown chunk compression {compression!r}")


NO_SUMMARY = "the bag has no summary (an unfinished recording? `heli-afsmc recover` rebuilds it)"


def _summary(f):
    """The summary of an open MCAP file; ``ValueError`` (one line) for a file without one."""
    from mcap.exceptions import McapError

    try:
        summary = make_reader(f).get_summary()
    except (McapError, struct.error, EOFError) as exc:
        raise ValueError(f"{NO_SUMMARY}: {exc}") from exc
    if summary is None or summary.statistics is None:
        raise ValueError(NO_SUMMARY)
    return summary


def topic_summary(path: Path | str) -> tuple[dict[str, str], dict[str, int]]:
    """``({topic: type}, {topic: message count})`` from the bag's summary (no message is read)."""
    with open(path, "rb") as f:
        summary = _summary(f)
    types, counts = {}, {}
    for cid, ch in summary.channels.items():
        schema = summary.schemas.get(ch.schema_id)
        types[ch.topic] = schema.name if schema else ""
        counts[ch.topic] = counts.get(ch.topic, 0) + summary.statistics.channel_message_counts.get(cid, 0)
    return types, counts


def iter_raw(path: Path | str, wanted: Iterable[str]) -> Iterator[tuple[str, int, bytes]]:
    """``(topic, log_time ns, CDR bytes)`` of every message on the ``wanted`` topics, in file order.

    One chunk is in memory at a time; chunks holding none of the wanted topics are skipped
    unread (the chunk index says which channels each holds). Raises ``ValueError`` for a bag
    without a summary or with a channel of those topics that is not CDR.
    """
    wanted = set(wanted)
    with open(path, "rb") as f:
        summary = _summary(f)
        channels = {cid: ch.topic for cid, ch in summary.channels.items() if ch.topic in wanted}
        for cid, ch in summary.channels.items():
            if cid in channels and ch.message_encoding != "cdr":
                raise ValueError(f"{ch.topic} is {ch.message_encoding!r}, not CDR")
        if not summary.chunk_indexes:  # an unchunked file (not ours): mcap's reader, message by message
            f.seek(0)
            for _schema, channel, message in make_reader(f).iter_messages(topics=sorted(wanted), log_time_order=False):
                yield channel.topic, message.log_time, message.data
            return
        for index in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
            if index.message_index_offsets and not channels.keys() & index.message_index_offsets.keys():
                continue
            f.seek(index.chunk_start_offset)
            record = f.read(index.chunk_length)
            opcode, length = _RECORD.unpack_from(record, 0)
            if opcode != _OP_CHUNK:
                raise ValueError(f"no chunk at offset {index.chunk_start_offset}")
            _start, _end, size, crc = _CHUNK.unpack_from(record, 9)
            o = 9 + _CHUNK.size
            (n,) = struct.unpack_from("<I", record, o)
            compression = record[o + 4:o + 4 + n].decode()
            o += 4 + n + 8  # the records' byte-array length
            data = _decompress(compression, record[o:9 + length], size)
            del record
            if crc and zlib.crc32(data) != crc:  # 0: the writer computed none (MCAP)
                raise ValueError(f"the chunk at offset {index.chunk_start_offset} fails its CRC: the bag is damaged; "
                                 f"`heli-afsmc recover {path}` keeps the chunks that pass")
            pos, end = 0, len(data)
            while pos < end:
                op, rec_len = _RECORD.unpack_from(data, pos)
                if op == _OP_MESSAGE:
                    cid, _seq, log_time, _pub = _MESSAGE.unpack_from(data, pos + 9)
                    topic = channels.get(cid)
                    if topic is not None:
                        yield topic, log_time, data[pos + 9 + _MESSAGE.size:pos + 9 + rec_len]
                pos += 9 + rec_len


# -- batch decoding: a topic's messages of one layout, decoded at once -----------------------------


def _probe_stamped(count: int):
    def probe(data: bytes) -> tuple[int, tuple[float, ...], int, int]:
        ns, _frame, values = cdr.decode_stamped(data, count)
        return ns, values, 4, len(data) - 8 * count
    return probe


def _probe_joint(data: bytes) -> tuple[int, tuple[float, ...], int | None, int | None]:
    """Ua in ACTUATOR_NAMES order, matched by name; at fixed offsets only if the names come in that order."""
    ns, names, position = cdr.decode_joint_state(data)
    if list(names) == list(ACTUATOR_NAMES) and len(position) == len(names):
        return ns, position, 4, len(data) - 8 - 8 * len(position)  # velocity and effort counts follow the positions
    by_name = dict(zip(names, position))
    if len(names) != len(position) or any(n not in by_name for n in ACTUATOR_NAMES):
        raise cdr.CdrError("JointState: not every actuator named once with a position")
    return ns, tuple(by_name[n] for n in ACTUATOR_NAMES), None, None


def _probe_clock(data: bytes) -> tuple[int, tuple[float, ...], int, int]:
    return cdr.decode_clock(data), (), 4, len(data)


def decode_batch(datas: list[bytes], probe, count: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Stamps (ns), values (m, count), a mask of the decodable messages of ``datas``, and for each
    the index of a message with the same bytes outside stamp and values (itself, or the first of
    its layout: its frame and names are that one's).

    ``probe(data) -> (ns, values, stamp offset, values offset)`` decodes one message (raising
    :class:`cdr.CdrError` if it cannot; offsets None if its values are not stored in order). The first message of each length is probed; every
    other of that length whose bytes equal it outside the stamp and the values (same frame,
    same names, same layout) is read at the same offsets, all at once; the rest are probed one
    by one. So the result is the probe's for every message, at numpy speed for the usual case.
    """
    m = len(datas)
    ns = np.zeros(m, dtype=np.int64)
    values = np.zeros((m, count))
    ok = np.zeros(m, dtype=bool)
    like = np.arange(m)
    lengths = np.fromiter((len(d) for d in datas), dtype=np.int64, count=m)
    for length in np.unique(lengths):
        idx = np.flatnonzero(lengths == length)
        try:
            ns0, v0, s_off, v_off = probe(datas[idx[0]])
        except cdr.CdrError:
            s_off = None
        if s_off is None or datas[idx[0]][1] != 1:  # undecodable, not at fixed offsets, or big endian: one by one
            rest = idx
        else:
            rows = np.frombuffer(b"".join(datas[i] for i in idx), dtype=np.uint8).reshape(len(idx), int(length))
            fixed = np.ones(int(length), dtype=bool)
            fixed[s_off:s_off + 8] = False
            fixed[v_off:v_off + 8 * count] = False
            same = (rows[:, fixed] == rows[0, fixed]).all(axis=1)
            good = idx[same]
            stamp = np.ascontiguousarray(rows[same, s_off:s_off + 8])
            ns[good] = stamp[:, 0:4].copy().view("<i4")[:, 0].astype(np.int64) * 1_000_000_000 + stamp[:, 4:8].copy().view("<u4")[:, 0]
            if count:
                values[good] = np.ascontiguousarray(rows[same, v_off:v_off + 8 * count]).view("<f8").reshape(-1, count)
            ok[good] = True
            like[good] = idx[0]
            rest = idx[~same]
        for i in rest:
            try:
                n_i, v_i, _s, _v = probe(datas[i])
            except cdr.CdrError:
                continue
            if len(v_i) == count:
                ns[i], values[i], ok[i] = n_i, v_i, True
    return ns, values, ok, like


class _Columns:
    """A topic's stamps (ns) and values (rows of ``width`` floats), preallocated to its message count."""

    def __init__(self, capacity: int, width: int) -> None:
        self.ns = np.empty(capacity, dtype=np.int64)
        self.values = np.empty((capacity, width))
        self.n = 0

    def extend(self, ns: np.ndarray, values: np.ndarray) -> None:
        k = len(ns)
        if self.n + k > len(self.ns):  # more than the summary counted (a foreign writer): grow
            size = max(2 * len(self.ns), self.n + k)
            self.ns = np.resize(self.ns, size)
            self.values = np.resize(self.values, (size, self.values.shape[1]))
        self.ns[self.n:self.n + k] = ns
        self.values[self.n:self.n + k] = values
        self.n += k

    def by_stamp(self) -> tuple[np.ndarray, np.ndarray]:
        """Sorted by stamp, one row per stamp (the last one written, as a dict keyed by stamp keeps)."""
        ns, values = self.ns[:self.n], self.values[:self.n]
        if len(ns) < 2 or np.all(ns[1:] > ns[:-1]):
            return ns, values  # the usual case (a flight's bag is written in stamp order): views, no copy
        order = np.argsort(ns, kind="stable")
        ns, values = ns[order], values[order]
        last = np.ones(len(ns), dtype=bool)
        last[:-1] = ns[1:] != ns[:-1]
        return ns[last], values[last]


def _within(values: np.ndarray, bound: float) -> np.ndarray:
    """Rows whose every value is finite and within ``bound`` (heli_common.validation.check)."""
    return np.all(np.isfinite(values) & (np.abs(values) <= bound), axis=1)


def _pose_rows(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """PoseStamped doubles (m, 7) -> (accepted mask, rows of position and ZYX euler (m, 6)), as
    :func:`heli_common.ros.messages.pose_values` accepts and converts one message."""
    p, q = values[:, 0:3], values[:, 3:7]
    with np.errstate(invalid="ignore", over="ignore"):
        good = _within(p, POSITION_MAX_M) & _within(q, 1.0 + QUATERNION_NORM_TOL)
        good &= np.abs(np.sqrt(np.sum(q * q, axis=1)) - 1.0) <= QUATERNION_NORM_TOL
    x, y, z, w = q.T
    euler = np.column_stack([np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y)),
                             np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0)),
                             np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))])
    return good, np.hstack([p, euler])


def _accept_ref(values):
    good, rows = _pose_rows(values)
    return good, rows[:, 0:3]


def _accept_joint(values):
    with np.errstate(invalid="ignore"):
        return _within(values, ACTUATOR_MAX_RAD), values


def _accept_wrench(values):
    with np.errstate(invalid="ignore"):
        good = _within(values[:, 2:3], THRUST_MAX_N) & _within(values[:, 3:6], TORQUE_MAX_NM)
    return good, values[:, 2:6]  # U = (Tm, Q1, Q2, Q3)


def _accept_force(values):
    with np.errstate(invalid="ignore"):
        return np.all(np.isfinite(values), axis=1), values


# topic -> (probe, doubles on the wire, acceptance and conversion, width of a row)
_RECORD_TOPICS = {
    topics.POSE: (_probe_stamped(7), 7, _pose_rows, 6),
    topics.GROUND_TRUTH_POSE: (_probe_stamped(7), 7, _pose_rows, 6),
    topics.REF_POSE: (_probe_stamped(7), 7, _accept_ref, 3),
    topics.ACTUATORS: (_probe_joint, 4, _accept_joint, 4),
    topics.ACTUATORS_APPLIED: (_probe_joint, 4, _accept_joint, 4),
    topics.VIRTUAL_CONTROL: (_probe_stamped(6), 6, _accept_wrench, 4),
    topics.DEMANDED_FORCE: (_probe_stamped(3), 3, _accept_force, 3),
}
BATCH_MESSAGES = 65_536
"""Messages of one topic decoded at once: about 5 MB of bytes, bounded whatever the flight's length."""


def read_record(path: Path | str, duration_s: float | None = None) -> FlightRecord:
    """True pose, reference and commands of a bag, matched on stamps (control-rate samples).

    The pose is the ground truth (``/heli/ground_truth/pose``); a bag without it (recorded
    before the plant published it) gives ``/heli/pose``, which was the true state then. Each
    message is accepted as the nodes accept it (heli_common.validation: finite, within its
    bounds, a unit quaternion; Ua matched by name) and converted as they convert it; a bad or
    malformed one is left out and counted in ``skipped_messages``.

    Raises
    ------
    BagError
        If the file is not a complete, readable bag, or holds no flight."""
    return _reading(path, lambda _f: _read_record(path, duration_s))


def _read_record(path: Path | str, duration_s: float | None) -> FlightRecord:
    _types, counts = topic_summary(path)
    cols = {t: _Columns(counts.get(t, 0), spec[3]) for t, spec in _RECORD_TOPICS.items()}
    pending: dict[str, list[bytes]] = {t: [] for t in _RECORD_TOPICS}
    skipped = 0

    def decode(topic: str) -> int:
        probe, count, accept, _width = _RECORD_TOPICS[topic]
        ns, values, ok, _like = decode_batch(pending[topic], probe, count)
        pending[topic] = []
        good, rows = accept(values)
        good &= ok
        cols[topic].extend(ns[good], rows[good])
        return int(len(ok) - good.sum())

    for topic, _log_time, data in iter_raw(path, _RECORD_TOPICS):
        batch = pending[topic]
        batch.append(data)
        if len(batch) >= BATCH_MESSAGES:
            skipped += decode(topic)
    for topic in _RECORD_TOPICS:
        skipped += decode(topic)
    truth = cols[topics.GROUND_TRUTH_POSE]
    pose_ns, pose = (truth if truth.n else cols[topics.POSE]).by_stamp()
    ref_ns, ref = cols[topics.REF_POSE].by_stamp()
    if np.array_equal(pose_ns, ref_ns):  # the usual case: every state has its reference (slices, no copies)
        stamps, i_pose, i_ref = pose_ns, slice(None), slice(None)
    else:
        stamps, i_pose, i_ref = np.intersect1d(pose_ns, ref_ns, assume_unique=True, return_indices=True)
    if not len(stamps):
        raise BagError(f"{path}: holds no flight (no matching {topics.POSE} and {topics.REF_POSE} messages)")
    # A command stamped at (or after) the last state was never applied: the flight ended there.
    ua_ns, ua = cols[topics.ACTUATORS].by_stamp()
    u_ns, u = cols[topics.VIRTUAL_CONTROL].by_stamp()
    applied, applied_u = np.searchsorted(ua_ns, stamps[-1]), np.searchsorted(u_ns, stamps[-1])  # sorted: a prefix
    act_ns, act = cols[topics.ACTUATORS_APPLIED].by_stamp()
    # Older bags have no applied topic; a command's applied sample shares its stamp.
    with_act = np.isin(ua_ns[:applied], act_ns)
    actuators_applied = act[np.searchsorted(act_ns, ua_ns[:applied][with_act])] if len(act_ns) else None
    without_u = int(np.count_nonzero(~np.isin(stamps[:-1], u_ns)))
    force_ns, force = cols[topics.DEMANDED_FORCE].by_stamp()
    # Bags recorded before the controller published it have none; a command's force shares its stamp.
    demanded_force = force[np.searchsorted(force_ns, ua_ns[:applied])] if np.isin(ua_ns[:applied], force_ns).all() and len(force_ns) else None
    return FlightRecord(
        t=stamps / 1e9,
        position=pose[i_pose, 0:3],
        attitude=pose[i_pose, 3:6],
        reference=ref[i_ref],
        t_command=ua_ns[:applied] / 1e9,
        actuators=ua[:applied],
        virtual_control=u[:applied_u],
        duration_s=duration_s,
        skipped_messages=skipped,
        ticks_without_u=without_u,
        actuators_applied=actuators_applied,
        demanded_force=demanded_force,
    )


def timekeeping(path: Path | str) -> dict | None:
    """The plant's last timekeeping figures in a bag (``/diagnostics``, status ``heli_sim_node:
    timekeeping``), or None for a bag without them."""
    from mcap_ros2.decoder import DecoderFactory

    def read(f):
        last = None
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _schema, _channel, _message, msg in reader.iter_decoded_messages(topics=[topics.DIAGNOSTICS]):
            for status in msg.status:
                if status.name == topics.TIMEKEEPING_STATUS:
                    last = {kv.key: json.loads(kv.value) for kv in status.values}
        return last

    return _reading(path, read)


def parameter_changes(path: Path | str) -> list[dict]:
    """The run-time parameter changes a bag recorded (``/heli/node_config``), in order: per change
    ``t_s`` (the sim time it was recorded at, s), ``node`` and ``parameters`` (the new values of what changed)."""
    def read(_f):
        last: dict[str, dict] = {}
        changes = []
        for _topic, ns, data in iter_raw(path, [topics.NODE_CONFIG]):
            doc = json.loads(_ros_string(data))
            node, params = doc["node"], doc["parameters"]
            before = last.get(node)
            last[node] = params
            if before is not None and str(doc.get("reason", "")).startswith("changed"):
                diff = {k: v for k, v in params.items() if before.get(k) != v}
                if diff:
                    changes.append({"t_s": ns / 1e9, "node": node, "parameters": diff})
        return changes

    return _reading(path, read)


def load_flight(path: Path | str) -> tuple[FlightRecord, dict]:
    """The record of a bag and its ``heli_afsmc`` metadata (the summary, then one pass over the messages)."""
    info = flight_info(path)
    return read_record(path, (info.get("scenario") or {}).get("duration_s")), info




def lost_messages(counts: Mapping[str, int], realtime: Mapping) -> dict[str, int]:
    """Per topic, the messages a graph flight's bag lacks (none: ``{}``), from the plant's own count
    of its steps (``realtime["ticks"]``, n): every state topic has n + 1, the plant's applied
    actuators n, and in lockstep (pace 0) every command topic n (a paced tick in failsafe has no command)."""
    n = realtime.get("ticks")
    if not isinstance(n, int) or n <= 0:
        return {}
    expected = {t: n + 1 for t in topics.PER_STATE_TOPICS} | {topics.ACTUATORS_APPLIED: n}
    if not realtime.get("pace"):
        expected |= {t: n for t in topics.COMMANDS}
    return {t: want - counts.get(t, 0) for t, want in expected.items() if counts.get(t, 0) < want}


def metrics_from_bag(path: Path | str, loaded: tuple[FlightRecord, dict] | None = None) -> dict:
    """metrics.json content recomputed from a bag alone (what ``heli-afsmc metrics`` prints).

    ``loaded``: the bag's :func:`load_flight` result, if the caller has it already."""
    from heli_afsmc.analysis.metrics import compute_metrics

    record, info = loaded or load_flight(path)
    _limits_of_flight(record, info)
    realtime = timekeeping(path)
    end = realtime.pop(topics.FLIGHT_END, None) if realtime is not None else None
    # Interrupted (Ctrl-C, SIGTERM): the plant's last report says it was still flying (graph
    # engines), or the offline engine's metadata says so. What was flown is measured, not a flight
    # that stopped early by itself (diverged).
    interrupted = bool(info.get("interrupted")) or (end == "" and record.duration_s is not None
                                                    and record.t[-1] < record.duration_s - 1e-6)
    if interrupted:
        record = dataclasses.replace(record, duration_s=None)
    m = compute_metrics(record)
    m.update(controller=info.get("controller"), engine=info.get("engine"), scenario=info.get("scenario"), bag=str(path),
             node_config=info.get("node_config"))
    if interrupted:
        m["interrupted"] = True
    if end:
        m["flight_end"] = end
    if realtime is not None:
        m["realtime"] = realtime | {"controller_ticks_skipped": record.ticks_without_u}
        lost = lost_messages(topic_summary(path)[1], realtime)
        if lost:
            m["bag_lost_messages"] = lost
    changes = parameter_changes(path)
    if changes:  # the flight is not one configuration: what changed when, and the figures of each stretch
        from heli_afsmc.analysis.metrics import segment_metrics

        m["parameter_changes"] = changes
        segments = segment_metrics(record, [c["t_s"] for c in changes])
        controller = info.get("controller")
        for seg in segments:
            for c in changes:
                if c["t_s"] <= seg["from_s"] and "controller" in c["parameters"]:
                    controller = c["parameters"]["controller"]
            seg["controller"] = controller
        m["segments"] = segments
    return m
