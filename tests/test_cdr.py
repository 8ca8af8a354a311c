"""The hand-written CDR codecs (heli_common/cdr.py) against rclpy's own serialization."""

import math

import numpy as np
import pytest
from geometry_msgs.msg import AccelStamped, PoseStamped, TwistStamped, Vector3Stamped, WrenchStamped
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from heli_common.ros import cdr

FRAMES = ["", "w", "world", "base_link", "a" * 7, "a" * 8, "ünï"]


def _fill_stamped(cls, rng, frame):
    m = cls()
    m.header.stamp.sec = int(rng.integers(0, 2**31 - 1))
    m.header.stamp.nanosec = int(rng.integers(0, 10**9))
    m.header.frame_id = frame
    vals = rng.normal(size=7) * 10.0 ** rng.integers(-300, 300, size=7)
    if cls is PoseStamped:
        p, q = m.pose.position, m.pose.orientation
        fields = [(p, "x"), (p, "y"), (p, "z"), (q, "x"), (q, "y"), (q, "z"), (q, "w")]
    elif cls is Vector3Stamped:
        fields = [(m.vector, n) for n in "xyz"]
    else:
        body = m.twist if cls is TwistStamped else m.accel if cls is AccelStamped else m.wrench
        a, b = (body.force, body.torque) if cls is WrenchStamped else (body.linear, body.angular)
        fields = [(a, n) for n in "xyz"] + [(b, n) for n in "xyz"]
    for (obj, name), v in zip(fields, vals):
        setattr(obj, name, float(v))
    return m, tuple(float(v) for v in vals[:len(fields)])


@pytest.mark.parametrize("cls", [PoseStamped, TwistStamped, AccelStamped, WrenchStamped, Vector3Stamped])
@pytest.mark.parametrize("frame", FRAMES)
def test_stamped_codecs_match_rclpy(cls, frame):
    rng = np.random.default_rng(len(frame))
    for _ in range(20):
        m, vals = _fill_stamped(cls, rng, frame)
        ns = m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
        ours = cdr.encode_stamped(ns, frame, vals)
        assert deserialize_message(ours, cls) == m
        theirs = serialize_message(m)
        assert len(ours) == len(theirs)
        assert cdr.decode_stamped(theirs, len(vals)) == (ns, frame, vals)
        assert cdr.stamp_ns(theirs) == ns


@pytest.mark.parametrize("text", ["", "a", "abc", "abcd", '{"node": "heli_controller_node", "x": "\u00e9"}'])
def test_string_encoder_matches_rclpy(text):
    from std_msgs.msg import String

    assert deserialize_message(cdr.encode_string(text), String).data == text
    assert cdr.encode_string(text)[:8 + len(text.encode()) + 1] == serialize_message(String(data=text))[:8 + len(text.encode()) + 1]


def test_clock_codec_matches_rclpy():
    for ns in (0, 1, 999_999_999, 1_000_000_000, 123 * 10**9 + 456):
        c = Clock()
        c.clock.sec, c.clock.nanosec = ns // 10**9, ns % 10**9
        assert deserialize_message(cdr.encode_clock(ns), Clock) == c
        assert cdr.decode_clock(serialize_message(c)) == ns


@pytest.mark.parametrize("names", [[], ["theta_m"], ["theta_m", "theta_t", "a_s", "b_s"], ["a", "bb", "ccc", "dddd", "eeeee"]])
@pytest.mark.parametrize("frame", ["", "x", "base_link"])
def test_joint_state_codec_matches_rclpy(names, frame):
    pos = [math.pi * (i + 1) for i in range(len(names))]
    m = JointState()
    m.header.frame_id = frame
    m.header.stamp.sec, m.header.stamp.nanosec = 12, 34
    m.name, m.position = names, pos
    assert deserialize_message(cdr.encode_joint_state(12 * 10**9 + 34, frame, names, pos), JointState) == m
    m.velocity = [1.0] * len(names)  # a foreign publisher may fill the other fields
    m.effort = [2.0]
    assert cdr.decode_joint_state(serialize_message(m)) == (12 * 10**9 + 34, names, tuple(pos))


@pytest.mark.parametrize("data", [b"", b"\x00\x01", b"\x01\x01\x00\x00" + bytes(80), serialize_message(PoseStamped())[:-1],
                                  serialize_message(PoseStamped()) + b"\x00" * 8, serialize_message(TwistStamped())])
def test_malformed_stamped_buffers_are_refused(data):
    with pytest.raises(cdr.CdrError):
        cdr.decode_stamped(data, 7)


@pytest.mark.parametrize("data", [b"", b"\x00\x01", b"\x01\x01\x00\x00" + bytes(80), serialize_message(PoseStamped())[:-1],
                                  serialize_message(PoseStamped()) + b"\x00" * 8, serialize_message(TwistStamped())])
def test_malformed_buffers_are_refused_right_after_a_good_one(data):
    """decode_stamped reads a buffer laid out as the last one of its length at once: a bad one right after a good one is still refused."""
    cdr.decode_stamped(serialize_message(PoseStamped()), 7)
    with pytest.raises(cdr.CdrError):
        cdr.decode_stamped(data, 7)


def test_a_buffer_like_the_last_one_read_is_read_in_its_own_frame_and_byte_order():
    import struct

    values = (1.0, 2.0, 3.0, 0.0, 0.0, 0.0, 1.0)
    for frame in ("world", "wurld", "world", "base_link", "world"):  # same length, other frame; other length
        assert cdr.decode_stamped(cdr.encode_stamped(5 * 10**9 + 7, frame, values), 7) == (5 * 10**9 + 7, frame, values)
    little = cdr.encode_stamped(5 * 10**9 + 7, "world", values)
    big = b"\x00\x00\x00\x00" + struct.pack(">iII", 5, 7, 6) + b"world\x00" + b"\x00" * 6 + struct.pack(">7d", *values)
    assert len(big) == len(little)
    for data in (little, big, little):
        assert cdr.decode_stamped(data, 7) == (5 * 10**9 + 7, "world", values)


@pytest.mark.parametrize("cut", [5, 20, 30, 60])
def test_truncated_joint_state_is_refused(cut):
    m = JointState(name=["theta_m", "theta_t"], position=[1.0, 2.0])
    with pytest.raises(cdr.CdrError):
        cdr.decode_joint_state(serialize_message(m)[:cut])


def test_big_endian_buffers_decode():
    # CDR lets the writer choose its byte order (encapsulation 00 00 = big endian): a foreign
    # publisher on another architecture is read, not refused.
    import struct

    frame = b"world\x00"
    body = struct.pack(">iII", 5, 7, len(frame)) + frame
    body += b"\x00" * ((-len(body)) % 8) + struct.pack(">7d", 1.0, 2.0, 3.0, 0.0, 0.0, 0.0, 1.0)
    assert cdr.decode_stamped(b"\x00\x00\x00\x00" + body, 7) == (5 * 10**9 + 7, "world", (1.0, 2.0, 3.0, 0.0, 0.0, 0.0, 1.0))
    names = struct.pack(">iII", 1, 2, 1) + b"\x00" + b"\x00" * 3 + struct.pack(">II", 1, 2) + b"a\x00"
    names += b"\x00" * ((-len(names)) % 4) + struct.pack(">I", 1)
    names += b"\x00" * ((-len(names)) % 8) + struct.pack(">d", 0.5) + struct.pack(">II", 0, 0)
    assert cdr.decode_joint_state(b"\x00\x00\x00\x00" + names) == (10**9 + 2, ["a"], (0.5,))


@pytest.mark.parametrize("frame, child", [("world", "world"), ("odom", "base_link"), ("", "a"), ("a" * 7, "b" * 8), ("ünï", "")])
def test_odometry_codec_matches_rclpy(frame, child):
    from nav_msgs.msg import Odometry

    rng = np.random.default_rng(len(frame) + 3 * len(child))
    vals = tuple(float(v) for v in rng.normal(size=cdr.ODOMETRY_DOUBLES) * 10.0 ** rng.integers(-300, 300, size=cdr.ODOMETRY_DOUBLES))
    ns = 12 * 10**9 + 345
    ours = cdr.encode_odometry(ns, frame, child, vals)
    m = deserialize_message(ours, Odometry)
    assert (m.header.frame_id, m.child_frame_id, m.header.stamp.sec, m.header.stamp.nanosec) == (frame, child, 12, 345)
    p, q, t = m.pose.pose.position, m.pose.pose.orientation, m.twist.twist
    assert (p.x, p.y, p.z, q.x, q.y, q.z, q.w) == vals[0:7] and tuple(m.pose.covariance) == vals[7:43]
    assert (t.linear.x, t.linear.y, t.linear.z, t.angular.x, t.angular.y, t.angular.z) == vals[43:49]
    assert tuple(m.twist.covariance) == vals[49:85]
    assert len(serialize_message(m)) == len(ours)  # the same layout (rclpy leaves its padding unset)
    assert cdr.decode_odometry(serialize_message(m)) == (ns, frame, child, vals)


def test_the_suite_messages_read_back_in_rclpy_and_in_our_decoders():
    """Every sensor and estimate message as rclpy sees it, and its values through the decoders the estimator and the controller use."""
    from geometry_msgs.msg import PoseWithCovarianceStamped, TwistWithCovarianceStamped
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import FluidPressure, Imu, MagneticField

    from heli_common.ros import messages

    ns = 3 * 10**9 + 7
    gyro, accel, pos, quat, vel = (0.1, -0.2, 0.3), (0.4, 0.5, 9.8), (1.0, 2.0, 3.0), (0.0, 0.6, 0.0, 0.8), (4.0, 5.0, -6.0)
    m = deserialize_message(messages.imu(ns, gyro, accel, 1e-6, 2e-5), Imu)
    assert m.orientation_covariance[0] == -1.0 and m.header.frame_id == "base_link"
    assert (m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z) == gyro and m.angular_velocity_covariance[4] == 1e-6
    assert (m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z) == accel
    assert messages.imu_values(serialize_message(m)) == (ns, gyro + accel)
    cov = messages.covariance([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    m = deserialize_message(messages.pose_with_covariance(ns, pos, quat, cov), PoseWithCovarianceStamped)
    assert m.pose.pose.orientation.y == 0.6 and tuple(m.pose.covariance) == tuple(cov) and m.pose.covariance[7] == 2.0
    assert messages.mocap_values(serialize_message(m)) == (ns, pos + quat)
    _, (p, euler) = messages.pose_covariance_values(serialize_message(m))
    assert tuple(p) == pos and euler[1] == pytest.approx(2 * math.asin(0.6))
    m = deserialize_message(messages.twist_with_covariance(ns, vel, gyro, cov), TwistWithCovarianceStamped)
    assert m.twist.twist.linear.z == -6.0 and m.twist.covariance[35] == 6.0
    _, (lin, ang) = messages.twist_covariance_values(serialize_message(m))
    assert tuple(lin) == vel and tuple(ang) == gyro
    m = deserialize_message(messages.gnss_odometry(ns, pos, vel, (0.1, 0.1, 0.4), 0.0025), Odometry)
    assert m.child_frame_id == "world" and m.pose.covariance[14] == 0.4 and m.pose.covariance[21] == -1.0
    assert messages.gnss_values(serialize_message(m)) == (ns, pos + vel)
    m = deserialize_message(messages.odometry(ns, pos, quat, cov, vel, gyro, cov), Odometry)
    assert (m.header.frame_id, m.child_frame_id) == ("odom", "base_link") and m.twist.twist.angular.x == 0.1
    m = deserialize_message(messages.magnetic_field(ns, (2e-5, 0.0, -4.5e-5), 2.5e-13), MagneticField)
    assert m.magnetic_field.z == -4.5e-5 and m.magnetic_field_covariance[8] == 2.5e-13
    assert messages.magnetic_values(serialize_message(m)) == (ns, (2e-5, 0.0, -4.5e-5))
    m = deserialize_message(messages.fluid_pressure(ns, 101300.5, 1.5), FluidPressure)
    assert (m.fluid_pressure, m.variance) == (101300.5, 1.5)
    assert messages.pressure_values(serialize_message(m)) == (ns, (101300.5,))
    nan = messages.imu(ns, (math.nan, 0.0, 0.0), accel, 1e-6, 2e-5)  # a reading's bad value is the filter's to refuse
    assert math.isnan(messages.imu_values(nan)[1][0])
