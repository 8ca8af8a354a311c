"""Conversions between ROS messages and the core's numpy/dataclass types (thin, no logic)."""

from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import AccelStamped, PoseStamped, TwistStamped, Vector3Stamped, WrenchStamped
from sensor_msgs.msg import JointState

from heli_common.rotations import euler_from_quaternion, quaternion_from_euler
from heli_common.topics import BODY_FRAME, WORLD_FRAME
from heli_controller_node.sliding import VehicleState
from heli_inverter_node.inverter import ACTUATOR_NAMES
from trajectory_node.reference import Reference


def to_time(ns: int) -> Time:
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def from_time(t: Time) -> int:
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)


def _finite(*vals: float) -> bool:
    return all(math.isfinite(v) for v in vals)


def pose_msg(ns: int, position, euler) -> PoseStamped:
    m = PoseStamped()
    m.header.stamp = to_time(ns)
    m.header.frame_id = WORLD_FRAME
    m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(v) for v in position)
    q = quaternion_from_euler(*(float(v) for v in euler))
    m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z, m.pose.orientation.w = q
    return m


def twist_msg(ns: int, linear, angular, frame: str = WORLD_FRAME) -> TwistStamped:
    m = TwistStamped()
    m.header.stamp = to_time(ns)
    m.header.frame_id = frame
    m.twist.linear.x, m.twist.linear.y, m.twist.linear.z = (float(v) for v in linear)
    m.twist.angular.x, m.twist.angular.y, m.twist.angular.z = (float(v) for v in angular)
    return m


def accel_msg(ns: int, linear) -> AccelStamped:
    m = AccelStamped()
    m.header.stamp = to_time(ns)
    m.header.frame_id = WORLD_FRAME
    m.accel.linear.x, m.accel.linear.y, m.accel.linear.z = (float(v) for v in linear)
    return m


def vector_msg(ns: int, v) -> Vector3Stamped:
    m = Vector3Stamped()
    m.header.stamp = to_time(ns)
    m.header.frame_id = WORLD_FRAME
    m.vector.x, m.vector.y, m.vector.z = (float(x) for x in v)
    return m


def wrench_msg(ns: int, u) -> WrenchStamped:
    m = WrenchStamped()
    m.header.stamp = to_time(ns)
    m.header.frame_id = BODY_FRAME
    m.wrench.force.z = float(u[0])
    m.wrench.torque.x, m.wrench.torque.y, m.wrench.torque.z = (float(u[1]), float(u[2]), float(u[3]))
    return m


def joint_msg(ns: int, ua) -> JointState:
    m = JointState()
    m.header.stamp = to_time(ns)
    m.name = list(ACTUATOR_NAMES)
    m.position = [float(v) for v in ua]
    return m


# -- messages -> core (each returns None for a message with a non-finite field) --------------


def pose_values(m: PoseStamped) -> tuple[np.ndarray, np.ndarray] | None:
    p, q = m.pose.position, m.pose.orientation
    if not _finite(p.x, p.y, p.z, q.x, q.y, q.z, q.w):
        return None
    return np.array([p.x, p.y, p.z]), np.array(euler_from_quaternion(q.x, q.y, q.z, q.w))


def twist_values(m: TwistStamped) -> tuple[np.ndarray, np.ndarray] | None:
    a, b = m.twist.linear, m.twist.angular
    if not _finite(a.x, a.y, a.z, b.x, b.y, b.z):
        return None
    return np.array([a.x, a.y, a.z]), np.array([b.x, b.y, b.z])


def vehicle_state(pose: PoseStamped, twist: TwistStamped) -> VehicleState | None:
    pv, tv = pose_values(pose), twist_values(twist)
    if pv is None or tv is None:
        return None
    return VehicleState(pv[0], tv[0], pv[1], tv[1])


def reference(pose: PoseStamped, twist: TwistStamped, accel: AccelStamped) -> Reference | None:
    pv, tv = pose_values(pose), twist_values(twist)
    a = accel.accel.linear
    if pv is None or tv is None or not _finite(a.x, a.y, a.z):
        return None
    return Reference(pv[0], tv[0], np.array([a.x, a.y, a.z]), float(pv[1][2]))


def wrench_values(m: WrenchStamped) -> tuple[float, float, float, float] | None:
    u = (m.wrench.force.z, m.wrench.torque.x, m.wrench.torque.y, m.wrench.torque.z)
    return u if _finite(*u) else None


def joint_values(m: JointState) -> tuple[float, ...] | None:
    """Ua in ACTUATOR_NAMES order, matched by name; None if a name is missing or a value is bad."""
    if len(m.name) != len(m.position):
        return None
    by_name = dict(zip(m.name, m.position))
    try:
        ua = tuple(float(by_name[n]) for n in ACTUATOR_NAMES)
    except KeyError:
        return None
    return ua if _finite(*ua) else None
