"""``heli-afsmc export``: a bag as tables, one per topic, in CSV or Parquet.

Columns are named by message field, dotted as in the message (``pose.position.x``,
``wrench.torque.z``; JointState's ``position.<joint name>``); the header stamp (a Clock's time)
is ``t``, in seconds of sim time, and the header's frame is ``header.frame_id``. Messages
holding a sequence of messages (``/trajectory/path``'s poses, ``/heli/markers``' markers, a
``/tf`` with several transforms) give one row per element, stamped with the element's own
header; their other sequences are left out. The graph's per-tick types (and ``/tf`` with one
transform) are decoded in batches by :func:`heli_afsmc.bag.decode_batch` over the nodes' CDR
readers; anything else by mcap_ros2 from the bag's schema text.

Bounded memory: one pass over the bag (:func:`heli_afsmc.bag.iter_raw`); each topic's messages
are buffered and written out every :data:`BATCH_ROWS` messages.
"""

from __future__ import annotations

import contextlib
import io
import json
import re
from pathlib import Path

import numpy as np

from heli_afsmc.bag import _probe_clock, _probe_stamped, _summary, decode_batch, iter_raw, reading_damage, topic_summary
from heli_common.ros import cdr

FORMATS = ("csv", "parquet")
BATCH_ROWS = 65_536

# type -> the dotted names of the float64 fields after the header, in wire order
STAMPED_FIELDS = {
    "geometry_msgs/msg/PoseStamped": ["pose.position.x", "pose.position.y", "pose.position.z", "pose.orientation.x",
                                      "pose.orientation.y", "pose.orientation.z", "pose.orientation.w"],
    "geometry_msgs/msg/TwistStamped": [f"twist.{a}.{c}" for a in ("linear", "angular") for c in "xyz"],
    "geometry_msgs/msg/AccelStamped": [f"accel.{a}.{c}" for a in ("linear", "angular") for c in "xyz"],
    "geometry_msgs/msg/WrenchStamped": [f"wrench.{a}.{c}" for a in ("force", "torque") for c in "xyz"],
    "geometry_msgs/msg/Vector3Stamped": ["vector.x", "vector.y", "vector.z"],
}
TF_FIELDS = [f"transforms.transform.translation.{c}" for c in "xyz"] + [f"transforms.transform.rotation.{c}" for c in "xyzw"]


KEY_VALUE_TYPE = "diagnostic_msgs/msg/DiagnosticArray"


def table_name(topic: str) -> str:
    """``/heli/pose`` -> ``heli_pose``."""
    return re.sub(r"[^A-Za-z0-9_]+", "_", topic).strip("_") or "root"


def _probe_tf(data: bytes):
    ns, _parent, _child, values = cdr.decode_tf(data)
    return ns, values, 8, len(data) - 56


def _probe_joint_wire(data: bytes):
    ns, names, position = cdr.decode_joint_state(data)
    if len(names) != len(position):
        raise cdr.CdrError("JointState: names and positions differ in number")
    return ns, position, 4, len(data) - 8 - 8 * len(position)


def _flatten(msg, prefix: str = "") -> dict:
    """Scalar fields by dotted name; a ``header``'s (or Clock's) stamp as ``t``; sequences left out."""
    row: dict = {}
    for name in msg.__slots__:
        value = getattr(msg, name)
        if name == "header" and hasattr(value, "stamp"):
            row["t"] = (value.stamp.sec * 1_000_000_000 + value.stamp.nanosec) / 1e9
            row[f"{prefix}header.frame_id"] = value.frame_id
        elif isinstance(value, (bool, int, float, str)):
            row[f"{prefix}{name}"] = value
        elif hasattr(value, "__slots__"):
            row.update({k: v for k, v in _flatten(value, f"{prefix}{name}.").items() if k != "t"})
    return row


def _generic_rows(msg) -> list[dict]:
    """Rows of any decoded message: one, or one per element of its first sequence of messages."""
    base = _flatten(msg)
    seqs = [n for n in msg.__slots__ if isinstance(getattr(msg, n), list) and getattr(msg, n) and hasattr(getattr(msg, n)[0], "__slots__")]
    if not seqs:
        return [base]
    out = []
    for element in getattr(msg, seqs[0]):
        flat = _flatten(element, f"{seqs[0]}.")
        row = {k: v for k, v in base.items() if k != "t"}
        row["t"] = flat.pop("t", base.get("t"))
        row.update(flat)
        pairs = getattr(element, "values", None)  # a DiagnosticStatus's key/values: a column per key
        if isinstance(pairs, list) and all(hasattr(kv, "key") and hasattr(kv, "value") for kv in pairs):
            row.update({f"{seqs[0]}.values.{kv.key}": kv.value for kv in pairs})
        out.append(row)
    return out


def _typed(column: list) -> list:
    """A key/value column as numbers where every value it holds is one (the plant's timekeeping
    figures are JSON, counters decimal), else as the strings it holds."""
    numbers = []
    for v in column:
        if v is None:
            numbers.append(None)
            continue
        try:
            x = json.loads(v)
        except (TypeError, ValueError):
            return column
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            return column
        numbers.append(float(x))
    return numbers


class _Table:
    """One topic's output file, written a batch at a time; columns fixed by the first batch
    (``t`` first, then the fields in message order; a field first seen later is left out)."""

    def __init__(self, path: Path, fmt: str, type_name: str, schema) -> None:
        self.path, self.fmt, self.type_name, self.schema = path, fmt, type_name, schema
        self.pending: list[bytes] = []
        self.columns: list[str] | None = None
        self.writer = None
        self.rows = 0
        self._decode = None

    def add(self, data: bytes) -> None:
        self.pending.append(data)
        # /diagnostics in one batch: its key/value columns are the keys of the whole bag (a counter
        # first appears when its first event does), and it holds a few messages per second.
        if len(self.pending) >= BATCH_ROWS and self.type_name != KEY_VALUE_TYPE:
            self.flush()

    def _batch_columns(self) -> dict[str, object]:
        datas, self.pending = self.pending, []
        t = self.type_name
        if t == "rosgraph_msgs/msg/Clock":
            ns, _values, ok, _like = decode_batch(datas, _probe_clock, 0)
            return self._columns_of(ns, ok, {})
        if t == "sensor_msgs/msg/JointState":
            return self._joint_columns(datas)
        if t in STAMPED_FIELDS:
            names = STAMPED_FIELDS[t]
            ns, values, ok, like = decode_batch(datas, _probe_stamped(len(names)), len(names))
            frames = self._frames(datas, ok, like, lambda d: cdr.decode_stamped(d, len(names))[1])
            return self._columns_of(ns, ok, {"header.frame_id": frames, **{n: values[:, i] for i, n in enumerate(names)}})
        if t == "tf2_msgs/msg/TFMessage":
            ns, values, ok, like = decode_batch(datas, _probe_tf, 7)
            if ok.all():
                parents = self._frames(datas, ok, like, lambda d: cdr.decode_tf(d)[1])
                children = self._frames(datas, ok, like, lambda d: cdr.decode_tf(d)[2])
                return self._columns_of(ns, ok, {"transforms.header.frame_id": parents, "transforms.child_frame_id": children,
                                                 **{n: values[:, i] for i, n in enumerate(TF_FIELDS)}})
        return self._generic_columns(datas)

    @staticmethod
    def _per_layout(datas, ok, like, value_of) -> dict[int, object]:
        """``value_of`` (a frame, the names) of each layout's first message, by its index (see decode_batch)."""
        return {int(j): value_of(datas[int(j)]) for j in np.unique(like[ok])}

    def _frames(self, datas, ok, like, frame_of) -> np.ndarray:
        per = self._per_layout(datas, ok, like, frame_of)
        return np.array([per.get(int(j), "") for j in like], dtype=object)

    @staticmethod
    def _columns_of(ns, ok, fields: dict) -> dict:
        return {"t": ns[ok] / 1e9} | {name: col[ok] for name, col in fields.items()}

    def _joint_columns(self, datas) -> dict:
        # The columns are the first decodable message's names; a message naming others is left out.
        names = None
        for d in datas:
            try:
                names = self._names(d)
                break
            except cdr.CdrError:
                continue
        if names is None:
            return {"t": np.array([])}
        ns, values, ok, like = decode_batch(datas, _probe_joint_wire, len(names))
        per = self._per_layout(datas, ok, like, self._names)
        same = ok & np.isin(like, [j for j, n in per.items() if n == names])
        return self._columns_of(ns, same, {f"position.{n}": values[:, i] for i, n in enumerate(names)})

    @staticmethod
    def _names(data: bytes) -> tuple:
        return tuple(cdr.decode_joint_state(data)[1])

    def _generic_columns(self, datas) -> dict:
        try:  # mcap_ros2 raises its own error types for a damaged schema text or message
            if self._decode is None:
                from mcap_ros2.decoder import DecoderFactory

                with contextlib.redirect_stderr(io.StringIO()):  # its parser also prints what it cannot parse
                    self._decode = DecoderFactory().decoder_for("cdr", self.schema) if self.schema is not None else None
            rows = [r for d in datas for r in _generic_rows(self._decode(d))] if self._decode is not None else None
        except Exception as exc:  # noqa: BLE001 - whatever the decoder says of the bag, as one line
            raise ValueError(f"{self.type_name}: the bag's schema or messages cannot be decoded ({type(exc).__name__}: {exc})") from None
        if rows is None:
            raise ValueError(f"{self.type_name}: no ros2msg schema to decode it with")
        cols = {n: [r.get(n) for r in rows] for n in dict.fromkeys(["t", *(k for r in rows for k in r)])}
        return {n: _typed(c) if ".values." in n else c for n, c in cols.items()}

    def flush(self) -> None:
        import pyarrow as pa

        if not self.pending:
            return
        cols = self._batch_columns()
        if self.columns is None:
            self.columns = list(cols)
        table = pa.table({c: cols.get(c, [None] * len(cols["t"])) for c in self.columns})
        if self.writer is None:
            import pyarrow.csv as pacsv
            import pyarrow.parquet as pq

            self.writer = (pq.ParquetWriter if self.fmt == "parquet" else pacsv.CSVWriter)(self.path, table.schema)
            self.arrow_schema = table.schema
        self.writer.write_table(table.cast(self.arrow_schema))
        self.rows += table.num_rows

    def close(self) -> None:
        self.flush()
        if self.writer is not None:
            self.writer.close()


def export_bag(bag: Path | str, out: Path | str, fmt: str) -> dict[str, tuple[Path, int]]:
    """Write one table per topic of ``bag`` into ``out``; returns ``{topic: (file, rows)}``.

    Raises ``ValueError`` for an unknown format, an unreadable bag or an unwritable ``out`` (one line)."""
    if fmt not in FORMATS:
        raise ValueError(f"unknown format {fmt!r}; choose one of {', '.join(FORMATS)}")
    types, counts = topic_summary(bag)
    with open(bag, "rb") as f:
        summary = _summary(f)
    schemas = {ch.topic: summary.schemas.get(ch.schema_id) for ch in summary.channels.values()}
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValueError(f"cannot create {out}: {exc.strerror or exc}") from exc
    tables = {t: _Table(out / f"{table_name(t)}.{fmt}", fmt, types[t], schemas.get(t)) for t in types if counts.get(t)}
    messages = iter_raw(bag, tables)
    try:
        while True:
            with reading_damage(bag):  # the bag's damage, not the tables' (their write errors are below)
                item = next(messages, None)
            if item is None:
                break
            tables[item[0]].add(item[2])
    finally:
        for table in tables.values():
            try:
                table.close()
            except OSError as exc:
                raise ValueError(f"cannot write {table.path}: {exc.strerror or exc}") from exc
    return {t: (tab.path, tab.rows) for t, tab in tables.items()}
