"""CDR (XCDR1) encoding and decoding of the graph's per-tick messages, in plain ``struct``.

rclpy turns every message into Python objects and back (about 16 us to deserialize, 5-10 us
to serialize one here, ``ROS_NOTES``); a tick carries nine messages to some twenty
subscriptions. The nodes therefore subscribe with ``raw=True`` and publish ``bytes`` built
here: the same standard messages on the wire (any ROS 2 tool reads them), at about 1 us each.

The layout is the OMG CDR that rmw_fastrtps writes: a 4-byte encapsulation header
(``00 01`` little endian, ``00 00`` big endian; options ``00 00``), then the fields in
declaration order, each aligned to its own size relative to the end of the header; a string
is a uint32 length that counts its terminating NUL, then the bytes and the NUL; a sequence a
uint32 count then its elements. We write zero padding (rclpy leaves whatever was in memory).
Tests check every encoder against ``rclpy.serialization.deserialize_message`` and every
decoder against ``serialize_message``.

Decoders raise :class:`CdrError` (a ``ValueError``) on a short or malformed buffer.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from functools import lru_cache

_LE = b"\x00\x01\x00\x00"
_TIME = struct.Struct("<iI")
_U32 = struct.Struct("<I")


class CdrError(ValueError):
    """A buffer that is not a well-formed CDR message of the expected type."""


def _pad(offset: int, align: int) -> int:
    return (-offset) % align


def _header_body(ns: int, frame: str) -> bytes:
    """std_msgs/Header (stamp, frame_id), unpadded."""
    name = frame.encode() + b"\x00"
    return _TIME.pack(ns // 1_000_000_000, ns % 1_000_000_000) + _U32.pack(len(name)) + name


@lru_cache(maxsize=64)
def _frame_field(frame: str) -> bytes:
    """A Header's frame_id after its stamp, padded so that a float64 may follow (the same for every stamp)."""
    body = _header_body(0, frame)
    return body[_TIME.size:] + b"\x00" * _pad(len(body), 8)


STAMPED_DOUBLES = (2, 3, 6, 7, 12, 37, 42, 43)
"""The float64 counts of the messages made of a Header and float64 only: FluidPressure (2),
Vector3Stamped (3), TwistStamped, AccelStamped, WrenchStamped (6), PoseStamped (7), MagneticField
(12), Imu (37), TwistWithCovarianceStamped (42), PoseWithCovarianceStamped (43)."""
_DOUBLES = {n: struct.Struct(f"<{n}d") for n in STAMPED_DOUBLES}
_DOUBLES_BE = {n: struct.Struct(f">{n}d") for n in STAMPED_DOUBLES}
ODOMETRY_DOUBLES = 85  # nav_msgs/Odometry after its child_frame_id: PoseWithCovariance (43), TwistWithCovariance (42)
_ODOMETRY = {e: struct.Struct(f"{e}{ODOMETRY_DOUBLES}d") for e in "<>"}


def encode_stamped(ns: int, frame: str, values) -> bytes:
    """A ``Header`` followed by ``len(values)`` float64 (one of :data:`STAMPED_DOUBLES`), in the
    message's field order (PoseStamped: position, orientation x y z w; Imu: orientation, its
    covariance, angular velocity, its covariance, linear acceleration, its covariance; ...)."""
    whole, frame_field = _stamped_layout(frame, len(values))
    return whole.pack(_LE, ns // 1_000_000_000, ns % 1_000_000_000, frame_field, *values)


@lru_cache(maxsize=64)
def _stamped_layout(frame: str, count: int) -> tuple[struct.Struct, bytes]:
    """The little-endian layout of a Header in ``frame`` and ``count`` float64: the whole message's
    format (encapsulation, stamp, frame field, the float64) and the frame field (length, name,
    padding: the same for every stamp)."""
    if count not in _DOUBLES:
        raise CdrError(f"no stamped message of {count} float64 (known: {STAMPED_DOUBLES})")
    field = _frame_field(frame)
    return struct.Struct(f"<4siI{len(field)}s{count}d"), field


def encode_odometry(ns: int, frame: str, child: str, values) -> bytes:
    """nav_msgs/Odometry: header, ``child_frame_id``, then its :data:`ODOMETRY_DOUBLES` float64
    (pose: position, orientation x y z w, covariance (36); twist: linear, angular, covariance (36))."""
    b = _Builder()
    b.header(ns, frame)
    b.string(child)
    b._align(8)
    return b.bytes() + _ODOMETRY["<"].pack(*values)


def _read_string(data: bytes, off: int, e: str, what: str) -> tuple[str, int]:
    """The CDR string at ``off`` (4-aligned from there) and the offset after its NUL; ``what`` names it in errors."""
    off += _pad(off - 4, 4)
    if off + 4 > len(data):
        raise CdrError(f"{what}: truncated")
    (n,) = struct.unpack_from(e + "I", data, off)
    end = off + 4 + n
    if n < 1 or end > len(data) or data[end - 1] != 0:
        raise CdrError(f"{what}: bad string")
    try:
        return data[off + 4:end - 1].decode(), end
    except UnicodeDecodeError as exc:
        raise CdrError(f"{what}: not UTF-8") from exc


def decode_odometry(data: bytes) -> tuple[int, str, str, tuple[float, ...]]:
    """(stamp ns, frame_id, child_frame_id, the :data:`ODOMETRY_DOUBLES` float64) of a nav_msgs/Odometry."""
    e, ns, frame, off = _read_header(data)
    child, end = _read_string(data, off, e, "Odometry: child_frame_id")
    end += _pad(end - 4, 8)
    if end + _ODOMETRY[e].size != len(data):
        raise CdrError(f"Odometry: expected {ODOMETRY_DOUBLES} float64 after the frames, got {len(data) - end} bytes")
    return ns, frame, child, _ODOMETRY[e].unpack_from(data, end)


def encode_string(text: str) -> bytes:
    """std_msgs/String."""
    data = text.encode()
    return _LE + _U32.pack(len(data) + 1) + data + b"\x00"


def encode_clock(ns: int) -> bytes:
    """rosgraph_msgs/Clock."""
    return _LE + _TIME.pack(ns // 1_000_000_000, ns % 1_000_000_000)


def encode_joint_state(ns: int, frame: str, names, position) -> bytes:
    """sensor_msgs/JointState with ``name`` and ``position``; ``velocity`` and ``effort`` empty."""
    middle, doubles, tail = _joint_layout(frame, tuple(names), len(position))
    return _LE + _TIME.pack(ns // 1_000_000_000, ns % 1_000_000_000) + middle + doubles.pack(*position) + tail


@lru_cache(maxsize=64)
def _joint_layout(frame: str, names: tuple[str, ...], n: int) -> tuple[bytes, struct.Struct, bytes]:
    """What a JointState of ``frame``, ``names`` and ``n`` positions holds besides its stamp and
    positions: the bytes between the stamp and the positions, their format, the bytes after them
    (every length and padding there follows from the frame, the names and ``n`` alone)."""
    out = bytearray(_LE + _header_body(0, frame))
    out += b"\x00" * _pad(len(out) - 4, 4)
    out += _U32.pack(len(names))
    for name in names:
        out += b"\x00" * _pad(len(out) - 4, 4)
        raw = name.encode() + b"\x00"
        out += _U32.pack(len(raw)) + raw
    out += b"\x00" * _pad(len(out) - 4, 4)
    out += _U32.pack(n)
    if n:
        out += b"\x00" * _pad(len(out) - 4, 8)
    middle = bytes(out[4 + _TIME.size:])
    out += b"\x00" * (8 * n)
    tail = b"\x00" * _pad(len(out) - 4, 4) + _U32.pack(0) + _U32.pack(0)  # velocity, effort
    return middle, struct.Struct(f"<{n}d"), tail


_HEADER_FIELDS = {e: struct.Struct(e + "iII") for e in "<>"}  # stamp (sec, nanosec), frame_id length
_STAMP_FIELDS = {e: struct.Struct(e + "iI") for e in "<>"}
_LE_STAMP, _LE_HEADER = _STAMP_FIELDS["<"], _HEADER_FIELDS["<"]


def _endian(data: bytes) -> str:
    if len(data) < 4 or data[0] != 0 or data[1] not in (0, 1):
        raise CdrError("not a CDR buffer (bad encapsulation header)")
    return "<" if data[1] == 1 else ">"


def _read_header(data: bytes) -> tuple[str, int, str, int]:
    """(endianness, stamp ns, frame_id, offset of the byte after the frame string)."""
    if len(data) >= 16 and data[0] == 0 and data[1] == 1:  # little-endian, what every node here sends
        e = "<"
        sec, nsec, n = _LE_HEADER.unpack_from(data, 4)
    else:
        e = _endian(data)
        if len(data) < 16:
            raise CdrError(f"CDR buffer too short for a header ({len(data)} bytes)")
        sec, nsec, n = _HEADER_FIELDS[e].unpack_from(data, 4)
    end = 16 + n
    if n < 1 or end > len(data) or data[end - 1] != 0:
        raise CdrError("CDR header: bad frame_id string")
    try:
        frame = data[16:end - 1].decode()
    except UnicodeDecodeError as exc:
        raise CdrError("CDR header: frame_id is not UTF-8") from exc
    return e, sec * 1_000_000_000 + nsec, frame, end


def stamp_ns(data: bytes) -> int:
    """The header stamp (ns) of any stamped message, or the time of a Clock."""
    if len(data) >= 12 and data[0] == 0 and data[1] == 1:  # little-endian, what every node here sends: read at once
        sec, nsec = _LE_STAMP.unpack_from(data, 4)
        return sec * 1_000_000_000 + nsec
    e = _endian(data)
    if len(data) < 12:
        raise CdrError(f"CDR buffer too short for a stamp ({len(data)} bytes)")
    sec, nsec = _STAMP_FIELDS[e].unpack_from(data, 4)
    return sec * 1_000_000_000 + nsec


_seen_stamped: dict[int, tuple[int, bytes, struct.Struct, str]] = {}
"""The layout of the last little-endian message read per float64 count and frame_id length (its
low byte; key ``count << 8 | length``): (message length, frame field, the format of stamp, frame
field and float64, frame_id). TwistStamped in ``world`` and WrenchStamped in ``base_link`` keep
a layout each."""


def decode_stamped(data: bytes, count: int) -> tuple[int, str, tuple[float, ...]]:
    """(stamp ns, frame_id, the ``count`` float64 after the header) of a message laid out as
    :func:`encode_stamped` writes it. Extra trailing bytes are refused.

    A buffer of the length and frame field of the last one read with ``count`` and a frame_id of
    its length (a topic's messages: one sender, one frame) is read in one unpack; any other is
    parsed field by field."""
    key = count << 8 | data[12] if len(data) > 12 else None
    seen = _seen_stamped.get(key)
    if seen is not None and len(data) == seen[0] and data.startswith(_LE) and data.startswith(seen[1], 12):
        fields = seen[2].unpack_from(data, 4)
        return fields[0] * 1_000_000_000 + fields[1], seen[3], fields[2:]
    e, ns, frame, off = _read_header(data)
    off += _pad(off - 4, 8)
    s = (_DOUBLES if e == "<" else _DOUBLES_BE)[count]
    if off + s.size != len(data):
        raise CdrError(f"CDR body: expected {count} float64, got {len(data) - off} bytes")
    if e == "<":
        field = data[12:off]
        _seen_stamped[key] = (len(data), field, struct.Struct(f"<iI{len(field)}x{count}d"), frame)
    return ns, frame, s.unpack_from(data, off)


def decode_clock(data: bytes) -> int:
    """rosgraph_msgs/Clock -> ns."""
    if len(data) != 12:
        raise CdrError(f"Clock: expected 12 bytes, got {len(data)}")
    return stamp_ns(data)


_seen_joint_layout: list = [None]  # (length, middle, doubles, tail, names) of the last JointState read as encode_joint_state lays it out


def decode_joint_state(data: bytes) -> tuple[int, list[str], tuple[float, ...]]:
    """(stamp ns, name, position) of a sensor_msgs/JointState (velocity and effort skipped).

    A buffer laid out byte for byte as the last one read was (its frame, names, position count,
    zero padding and empty velocity and effort: what :func:`encode_joint_state` writes) is read
    at the offsets known from it; any other is parsed field by field."""
    layout = _seen_joint_layout[0]
    if layout is not None and len(data) == layout[0] and data.startswith(_LE) and data.endswith(layout[3]) \
            and data.startswith(layout[1], 4 + _TIME.size):
        sec, nsec = _TIME.unpack_from(data, 4)
        return sec * 1_000_000_000 + nsec, list(layout[4]), layout[2].unpack_from(data, 4 + _TIME.size + len(layout[1]))
    ns, names, position = _parse_joint_state(data)
    if data.startswith(_LE):
        frame = _read_header(data)[2]
        middle, doubles, tail = _joint_layout(frame, tuple(names), len(position))
        length = 4 + _TIME.size + len(middle) + doubles.size + len(tail)
        if length == len(data) and data.startswith(middle, 4 + _TIME.size) and data.endswith(tail):
            _seen_joint_layout[0] = (length, middle, doubles, tail, tuple(names))
    return ns, names, position


def _parse_joint_state(data: bytes) -> tuple[int, list[str], tuple[float, ...]]:
    e, ns, _frame, off = _read_header(data)
    u32 = struct.Struct(e + "I")

    def count(off: int) -> tuple[int, int]:
        off += _pad(off - 4, 4)
        if off + 4 > len(data):
            raise CdrError("JointState: truncated")
        return u32.unpack_from(data, off)[0], off + 4

    n, off = count(off)
    if n > len(data):
        raise CdrError("JointState: bad name count")
    names = []
    for _ in range(n):
        k, off = count(off)
        end = off + k
        if k < 1 or end > len(data) or data[end - 1] != 0:
            raise CdrError("JointState: bad name string")
        try:
            names.append(data[off:end - 1].decode())
        except UnicodeDecodeError as exc:
            raise CdrError("JointState: name is not UTF-8") from exc
        off = end
    m, off = count(off)
    if m:
        off += _pad(off - 4, 8)
    if off + 8 * m > len(data):
        raise CdrError("JointState: position truncated")
    position = struct.unpack_from(f"{e}{m}d", data, off)
    return ns, names, position


# -- the 3D scene: tf2_msgs/TFMessage, nav_msgs/Path, visualization_msgs/MarkerArray --------------


@dataclass(frozen=True)
class SceneMarker:
    """One visualization_msgs/Marker shape: ``shape`` is Marker.CUBE (1), SPHERE (2) or CYLINDER (3);
    ``position`` (3,) m and ``orientation`` (x, y, z, w) in the marker's frame, ``scale`` (3,) m
    (full extents), ``color`` (r, g, b, a) in [0, 1]."""

    namespace: str
    marker_id: int
    shape: int
    position: tuple[float, float, float]
    orientation: tuple[float, float, float, float]
    scale: tuple[float, float, float]
    color: tuple[float, float, float, float]


class _Builder:
    """Little-endian CDR body after the encapsulation header; offsets are aligned relative to its end."""

    def __init__(self) -> None:
        self.buf = bytearray(_LE)

    def _align(self, n: int) -> None:
        self.buf += b"\x00" * _pad(len(self.buf) - 4, n)

    def u32(self, v: int) -> None:
        self._align(4)
        self.buf += _U32.pack(v)

    def i32(self, v: int) -> None:
        self._align(4)
        self.buf += struct.pack("<i", v)

    def boolean(self, v: bool) -> None:
        self.buf += b"\x01" if v else b"\x00"

    def f64(self, values) -> None:
        self._align(8)
        self.buf += struct.pack(f"<{len(values)}d", *values)

    def f32(self, values) -> None:
        self._align(4)
        self.buf += struct.pack(f"<{len(values)}f", *values)

    def string(self, s: str) -> None:
        raw = s.encode() + b"\x00"
        self.u32(len(raw))
        self.buf += raw

    def header(self, ns: int, frame: str) -> None:
        self.i32(ns // 1_000_000_000)
        self.u32(ns % 1_000_000_000)
        self.string(frame)

    def bytes(self) -> bytes:
        return bytes(self.buf)


def encode_tf(ns: int, parent: str, child: str, translation, rotation) -> bytes:
    """tf2_msgs/TFMessage with one geometry_msgs/TransformStamped: ``parent`` -> ``child``,
    ``translation`` (x, y, z) m and ``rotation`` (x, y, z, w) in the parent frame."""
    return _LE + _TF_STAMP.pack(1, ns // 1_000_000_000, ns % 1_000_000_000) + _tf_frames(parent, child) \
        + _DOUBLES[7].pack(*translation, *rotation)


_TF_STAMP = struct.Struct("<IiI")  # the sequence's length (1), the stamp


@lru_cache(maxsize=16)
def _tf_frames(parent: str, child: str) -> bytes:
    """A TFMessage's bytes between its stamp and its transform: the two frame strings and the
    padding before the float64 (the same for every stamp: the recorder writes one per tick)."""
    b = _Builder()
    b.u32(1)
    b.header(0, parent)
    b.string(child)
    b._align(8)
    return bytes(b.buf[4 + _TF_STAMP.size:])


def encode_path(ns: int, frame: str, stamps_ns, poses) -> bytes:
    """nav_msgs/Path stamped ``ns`` in ``frame``; one PoseStamped (same frame) per row of ``poses``,
    each (x, y, z, qx, qy, qz, qw), stamped with the matching ``stamps_ns``."""
    b = _Builder()
    b.header(ns, frame)
    b.u32(len(poses))
    for t, p in zip(stamps_ns, poses):
        b.header(int(t), frame)
        b.f64(tuple(float(v) for v in p))
    return b.bytes()


def encode_marker_array(ns: int, frame: str, markers) -> bytes:
    """visualization_msgs/MarkerArray of simple shapes, every one in ``frame`` stamped ``ns``.

    ``markers``: sequence of :class:`SceneMarker`. Action ADD, lifetime 0 (until replaced),
    ``frame_locked`` true (the shape moves with its frame's transform); points, colors, texture,
    uv_coordinates, text, mesh left empty."""
    b = _Builder()
    b.u32(len(markers))
    for m in markers:
        b.header(ns, frame)
        b.string(m.namespace)
        b.i32(m.marker_id)
        b.i32(m.shape)
        b.i32(0)  # ADD
        b.f64(tuple(m.position) + tuple(m.orientation))
        b.f64(tuple(m.scale))
        b.f32(tuple(m.color))
        b.i32(0)  # lifetime: forever
        b.u32(0)
        b.boolean(True)  # frame_locked
        b.u32(0)  # points
        b.u32(0)  # colors
        b.string("")  # texture_resource
        b.header(0, "")  # texture: sensor_msgs/CompressedImage header, format, data
        b.string("")
        b.u32(0)
        b.u32(0)  # uv_coordinates
        b.string("")  # text
        b.string("")  # mesh_resource
        b.string("")  # mesh_file: filename, data
        b.u32(0)
        b.boolean(False)  # mesh_use_embedded_materials
    return b.bytes()


def decode_tf(data: bytes) -> tuple[int, str, str, tuple[float, ...]]:
    """(stamp ns, parent frame, child frame, translation x y z + rotation x y z w) of a
    tf2_msgs/TFMessage holding exactly one transform (what :func:`encode_tf` writes)."""
    e = _endian(data)
    if len(data) < 8:
        raise CdrError("TFMessage: truncated")
    (count,) = struct.unpack_from(e + "I", data, 4)
    if count != 1:
        raise CdrError(f"TFMessage: {count} transforms, not one")
    # The TransformStamped's header starts 4 bytes after the count: shift so _read_header's offsets fit
    # (its fields are 4-byte aligned either way).
    inner = bytes(data[0:4]) + bytes(data[8:])
    _e, ns, parent, off = _read_header(inner)
    child, end = _read_string(inner, off, e, "TFMessage: child_frame_id")
    # Alignment counts from the real buffer's origin: inner offset o is data offset o + 4.
    real = end + 4
    real += _pad(real - 4, 8)
    if real + 56 != len(data):
        raise CdrError(f"TFMessage: expected 7 float64 after the frames, got {len(data) - real} bytes")
    return ns, parent, child, (_DOUBLES if e == "<" else _DOUBLES_BE)[7].unpack_from(data, real)
