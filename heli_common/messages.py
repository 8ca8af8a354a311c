"""Conversions between ROS messages and the core's numpy/dataclass types (thin, no logic)."""

from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import AccelStamped, PoseStamped, TwistStamped, Vector3Stamped, WrenchStamped
from sensor_msgs.msg import JointState

from heli_common.rotations import euler_from_quaternion, quaternion_from_euler
from heli_common.topics import BODY_FRAME, WORLD_FRAME
from heli_common.validation import (
    ACCEL_MAX_M_S2,
    ACTUATOR_MAX_RAD,
    POSITION_MAX_M,
    RATE_MAX_RAD_S,
    THRUST_MAX_N,
    TORQUE_MAX_NM,
    VELOCITY_MAX_M_S,
    BadMessageError,
    check,
    check_quaternion,
)
from heli_controller_node.sliding import VehicleState
from heli_inverter_node.inverter import ACTUATOR_NAMES
from trajectory_node.reference import Reference


def to_time(ns: int) -> Time:
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def from_time(t: Time) -> int:
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)


def _stamped(cls, ns: int, frame: str):
    m = cls()
    m.header.stamp = to_time(ns)
    m.header.frame_id = frame
    return m


def pose_msg(ns: int, position, euler) -> PoseStamped:
    m = _stamped(PoseStamped, ns, WORLD_FRAME)
    m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(v) for v in position)
    q = quaternion_from_euler(*(float(v) for v in euler))
    m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z, m.pose.orientation.w = q
    return m


def twist_msg(ns: int, linear, angular, frame: str = WORLD_FRAME) -> TwistStamped:
    m = _stamped(TwistStamped, ns, frame)
    m.twist.linear.x, m.twist.linear.y, m.twist.linear.z = (float(v) for v in linear)
    m.twist.angular.x, m.twist.angular.y, m.twist.angular.z = (float(v) for v in angular)
    return m


def accel_msg(ns: int, linear) -> AccelStamped:
    m = _stamped(AccelStamped, ns, WORLD_FRAME)
    m.accel.linear.x, m.accel.linear.y, m.accel.linear.z = (float(v) for v in linear)
    return m


def vector_msg(ns: int, v) -> Vector3Stamped:
    m = _stamped(Vector3Stamped, ns, WORLD_FRAME)
    m.vector.x, m.vector.y, m.vector.z = (float(x) for x in v)
    return m


def wrench_msg(ns: int, u) -> WrenchStamped:
    m = _stamped(WrenchStamped, ns, BODY_FRAME)
    m.wrench.force.z = float(u[0])
    m.wrench.torque.x, m.wrench.torque.y, m.wrench.torque.z = (float(u[1]), float(u[2]), float(u[3]))
    return m


def joint_msg(ns: int, ua) -> JointState:
    m = _stamped(JointState, ns, "")
    m.name = list(ACTUATOR_NAMES)
    m.position = [float(v) for v in ua]
    return m


# -- messages -> core: each raises validation.BadMessageError naming the first bad field ------------


def pose_values(m: PoseStamped) -> tuple[np.ndarray, np.ndarray]:
    p, q = m.pose.position, m.pose.orientation
    pos = [check(f"pose.position.{n}", v, POSITION_MAX_M) for n, v in zip("xyz", (p.x, p.y, p.z))]
    quat = check_quaternion("pose.orientation", q.x, q.y, q.z, q.w)
    return np.array(pos), np.array(euler_from_quaternion(*quat))


def twist_values(m: TwistStamped) -> tuple[np.ndarray, np.ndarray]:
    a, b = m.twist.linear, m.twist.angular
    lin = [check(f"twist.linear.{n}", v, VELOCITY_MAX_M_S) for n, v in zip("xyz", (a.x, a.y, a.z))]
    ang = [check(f"twist.angular.{n}", v, RATE_MAX_RAD_S) for n, v in zip("xyz", (b.x, b.y, b.z))]
    return np.array(lin), np.array(ang)


def accel_values(m: AccelStamped) -> np.ndarray:
    a = m.accel.linear
    return np.array([check(f"accel.linear.{n}", v, ACCEL_MAX_M_S2) for n, v in zip("xyz", (a.x, a.y, a.z))])


def vehicle_state(pose: tuple[np.ndarray, np.ndarray], twist: tuple[np.ndarray, np.ndarray]) -> VehicleState:
    """From :func:`pose_values` and :func:`twist_values` results (already validated)."""
    return VehicleState(pose[0], twist[0], pose[1], twist[1])


def reference(pose: tuple[np.ndarray, np.ndarray], twist: tuple[np.ndarray, np.ndarray], accel: np.ndarray) -> Reference:
    """From :func:`pose_values`, :func:`twist_values` and :func:`accel_values` results (already validated)."""
    return Reference(pose[0], twist[0], accel, float(pose[1][2]))


def wrench_values(m: WrenchStamped) -> tuple[float, float, float, float]:
    f, t = m.wrench.force, m.wrench.torque
    return (check("wrench.force.z", f.z, THRUST_MAX_N), check("wrench.torque.x", t.x, TORQUE_MAX_NM),
            check("wrench.torque.y", t.y, TORQUE_MAX_NM), check("wrench.torque.z", t.z, TORQUE_MAX_NM))


def joint_values(m: JointState) -> tuple[float, float, float, float]:
    """Ua in ACTUATOR_NAMES order, matched by name."""
    if len(m.name) != len(m.position):
        raise BadMessageError("position", len(m.position), f"{len(m.name)} names but {len(m.position)} positions")
    by_name = dict(zip(m.name, m.position))
    for n in ACTUATOR_NAMES:
        if n not in by_name:
            raise BadMessageError(f"name[{n}]", None, "actuator missing")
    return tuple(check(f"position[{n}]", by_name[n], ACTUATOR_MAX_RAD) for n in ACTUATOR_NAMES)  # type: ignore[return-value]


VALIDATORS = {
    "pose": pose_values,
    "twist": twist_values,
    "accel": accel_values,
    "wrench": wrench_values,
    "joint": joint_values,
}
