"""Conversions between the graph's messages on the wire and the core's numpy/dataclass types.

The nodes publish and subscribe raw CDR (``raw=True``; :mod:`heli_common.ros.cdr`): the encoders
here turn core values into the bytes of the standard message, the decoders turn bytes into
validated core values. Decoders raise :class:`~heli_common.validation.BadMessageError` naming
the first bad field (``cdr`` for a malformed buffer), and return ``(stamp_ns, values)``.
"""

from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Time

from heli_common import signals
from heli_common.ros import cdr
from heli_common.ros.topics import BODY_FRAME, ODOM_FRAME, WORLD_FRAME
from heli_common.rotations import euler_from_quaternion, quaternion_from_euler
from heli_common.signals import ACTUATOR_NAMES
from heli_common.validation import (
    ACCEL_MAX_M_S2,
    ACTUATOR_MAX_RAD,
    POSITION_MAX_M,
    QUATERNION_NORM_TOL,
    RATE_MAX_RAD_S,
    THRUST_MAX_N,
    TORQUE_MAX_NM,
    VELOCITY_MAX_M_S,
    BadMessageError,
    check,
    check_quaternion,
)


def to_time(ns: int) -> Time:
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


# -- core -> wire (CDR bytes of the standard message) ----------------------------------------------


def clock(ns: int) -> bytes:
    """rosgraph_msgs/Clock."""
    return cdr.encode_clock(ns)


def load_compiled() -> None:
    """Load the compiled rotations behind :func:`pose` and :func:`pose_values` (numba's disk cache:
    about 0.35 s, once per process) now. Every node that builds or reads poses calls it while it
    starts, so that its first message of a flight is not late: loaded on first use, a paced
    flight's first reference arrived 0.46 s after the first state and the plant's failsafe fired."""
    pose_values(pose(0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)))


def _floats(values) -> list[float]:
    """``values`` as Python floats: an array at once, any other sequence one by one."""
    if isinstance(values, np.ndarray):
        return values.astype(float, copy=False).tolist()
    return [float(v) for v in values]


def _packable(values):
    """``values`` for ``struct``'s float64 fields: an array as a list (``struct`` reads Python
    numbers fastest), any other sequence as it is (it takes every real number there)."""
    return values.tolist() if isinstance(values, np.ndarray) else values


def pose(ns: int, position, euler) -> bytes:
    """geometry_msgs/PoseStamped in the world frame; ``euler`` ZYX (rad) as a unit quaternion."""
    x, y, z = _packable(position)
    # Floats for the compiled rotation: integers would compile another version of it, mid-flight.
    return cdr.encode_stamped(ns, WORLD_FRAME, (x, y, z, *quaternion_from_euler(*_floats(euler))))


def twist(ns: int, linear, angular, frame: str = WORLD_FRAME) -> bytes:
    """geometry_msgs/TwistStamped."""
    (vx, vy, vz), (wx, wy, wz) = _packable(linear), _packable(angular)
    return cdr.encode_stamped(ns, frame, (vx, vy, vz, wx, wy, wz))


def accel(ns: int, linear) -> bytes:
    """geometry_msgs/AccelStamped (angular zero)."""
    x, y, z = _packable(linear)
    return cdr.encode_stamped(ns, WORLD_FRAME, (x, y, z, 0.0, 0.0, 0.0))


def vector(ns: int, v) -> bytes:
    """geometry_msgs/Vector3Stamped."""
    x, y, z = _packable(v)
    return cdr.encode_stamped(ns, WORLD_FRAME, (x, y, z))


def wrench(ns: int, u) -> bytes:
    """geometry_msgs/WrenchStamped in the body frame: ``U = [Tm, Q1, Q2, Q3]`` as force.z and torque."""
    tm, q1, q2, q3 = _packable(u)
    return cdr.encode_stamped(ns, BODY_FRAME, (0.0, 0.0, tm, q1, q2, q3))


def joint(ns: int, ua) -> bytes:
    """sensor_msgs/JointState: ``Ua`` by actuator name."""
    return cdr.encode_joint_state(ns, "", ACTUATOR_NAMES, _packable(ua))


# -- a sensor suite's messages (core -> wire) --------------------------------------------------------
# A variance of -1 marks a quantity the sensor does not measure (sensor_msgs/Imu's convention,
# used for every covariance here).

NOT_MEASURED = -1.0


def covariance(variances) -> list[float]:
    """A row-major square covariance with ``variances`` on its diagonal."""
    n = len(variances)
    out = [0.0] * (n * n)
    for i, v in enumerate(variances):
        out[i * n + i] = float(v)
    return out


def imu(ns: int, gyro, accel, gyro_var: float, accel_var: float) -> bytes:
    """sensor_msgs/Imu in the body frame: rates (rad/s) and specific force (m/s^2), no orientation."""
    return cdr.encode_stamped(ns, BODY_FRAME, (0.0, 0.0, 0.0, 1.0, NOT_MEASURED, *[0.0] * 8, *_floats(gyro), *covariance([gyro_var] * 3),
                                               *_floats(accel), *covariance([accel_var] * 3)))


def pose_with_covariance(ns: int, position, quaternion, cov) -> bytes:
    """geometry_msgs/PoseWithCovarianceStamped in the world frame: position, orientation (x, y, z, w),
    covariance (36,) row-major over (x, y, z, rotation about x, y, z)."""
    return cdr.encode_stamped(ns, WORLD_FRAME, (*_floats(position), *_floats(quaternion), *_floats(cov)))


def twist_with_covariance(ns: int, linear, angular, cov) -> bytes:
    """geometry_msgs/TwistWithCovarianceStamped, :func:`twist`'s convention (linear: world frame, angular: body rates)."""
    return cdr.encode_stamped(ns, WORLD_FRAME, (*_floats(linear), *_floats(angular), *_floats(cov)))


def gnss_odometry(ns: int, position, velocity, position_var, velocity_var: float) -> bytes:
    """nav_msgs/Odometry of a GNSS fix in the local ENU frame: position (world), velocity (world:
    the child frame is the world frame too), ``position_var`` (3,) per axis; orientation and
    angular velocity not measured."""
    pose_cov = covariance([*_floats(position_var), NOT_MEASURED, NOT_MEASURED, NOT_MEASURED])
    twist_cov = covariance([velocity_var] * 3 + [NOT_MEASURED] * 3)
    return cdr.encode_odometry(ns, WORLD_FRAME, WORLD_FRAME, (*_floats(position), 0.0, 0.0, 0.0, 1.0, *pose_cov,
                                                              *_floats(velocity), 0.0, 0.0, 0.0, *twist_cov))


def odometry(ns: int, position, quaternion, pose_covariance, linear_body, angular, twist_covariance) -> bytes:
    """nav_msgs/Odometry ``odom`` -> ``base_link`` (REP-105): pose in ``odom``, twist in ``base_link``."""
    return cdr.encode_odometry(ns, ODOM_FRAME, BODY_FRAME, (*_floats(position), *_floats(quaternion), *_floats(pose_covariance),
                                                            *_floats(linear_body), *_floats(angular), *_floats(twist_covariance)))


def magnetic_field(ns: int, field_t, variance_t2: float) -> bytes:
    """sensor_msgs/MagneticField in the body frame, T."""
    return cdr.encode_stamped(ns, BODY_FRAME, (*_floats(field_t), *covariance([variance_t2] * 3)))


def fluid_pressure(ns: int, pressure_pa: float, variance_pa2: float) -> bytes:
    """sensor_msgs/FluidPressure, Pa."""
    return cdr.encode_stamped(ns, BODY_FRAME, (float(pressure_pa), float(variance_pa2)))


# -- wire -> core: each raises BadMessageError naming the first bad field -------------------------


def _malformed(exc: cdr.CdrError) -> BadMessageError:
    """A malformed buffer, reported as the bad field ``cdr``."""
    return BadMessageError("cdr", None, str(exc))


def _decode(decoder, *args):
    """``decoder(*args)``, a malformed buffer reported by :func:`_malformed`."""
    try:
        return decoder(*args)
    except cdr.CdrError as exc:
        raise _malformed(exc) from None


def _stamped(data: bytes, count: int) -> tuple[int, tuple[float, ...]]:
    """The stamp and the float64 of a stamped message (:func:`_decode` of ``decode_stamped``, in
    one call less: every input of a tick is one)."""
    try:
        ns, _frame, vals = cdr.decode_stamped(data, count)
    except cdr.CdrError as exc:
        raise _malformed(exc) from None
    return ns, vals


def clock_ns(data: bytes) -> int:
    """The time of a rosgraph_msgs/Clock."""
    return _decode(cdr.decode_clock, data)


def _within(values, bound: float) -> bool:
    """Every value finite and within ``bound`` (a NaN fails both comparisons): the check of a good
    message in one pass; a bad one is then checked field by field for the error that names it."""
    for v in values:
        if not -bound <= v <= bound:
            return False
    return True


Vector = tuple[float, float, float]
"""Three floats: what the decoders give (a tuple, not an array: the controller packs them into
its own arrays, and a tick has nine of them)."""


def pose_values(data: bytes) -> tuple[int, tuple[Vector, Vector]]:
    """PoseStamped -> (ns, (position (3) m, ZYX euler (3) rad))."""
    ns, v = _stamped(data, 7)
    return ns, _pose(v)


def pose_covariance_values(data: bytes) -> tuple[int, tuple[Vector, Vector]]:
    """PoseWithCovarianceStamped -> :func:`pose_values`' result (the covariance is not read)."""
    ns, v = _stamped(data, 43)
    return ns, _pose(v)


def _pose(v) -> tuple[Vector, Vector]:
    x, y, z, qx, qy, qz, qw = v[0:7]
    b = POSITION_MAX_M
    # A good message in one expression, no call per field (every tick has two poses). The norm's
    # check covers the orientation's fields: a NaN, an infinity or a field beyond 1 + tol fails it.
    if not (-b <= x <= b and -b <= y <= b and -b <= z <= b
            and abs(math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw) - 1.0) <= QUATERNION_NORM_TOL):
        x, y, z = (check(f"pose.position.{n}", c, POSITION_MAX_M) for n, c in zip("xyz", (x, y, z)))
        qx, qy, qz, qw = check_quaternion("pose.orientation", qx, qy, qz, qw)
    return (x, y, z), euler_from_quaternion(qx, qy, qz, qw)


def twist_values(data: bytes) -> tuple[int, tuple[Vector, Vector]]:
    """TwistStamped -> (ns, (linear (3) m/s, angular (3) rad/s))."""
    ns, v = _stamped(data, 6)
    return ns, _twist(v)


def twist_covariance_values(data: bytes) -> tuple[int, tuple[Vector, Vector]]:
    """TwistWithCovarianceStamped -> :func:`twist_values`' result (the covariance is not read)."""
    ns, v = _stamped(data, 42)
    return ns, _twist(v)


def _twist(v) -> tuple[Vector, Vector]:
    vx, vy, vz, wx, wy, wz = v[0:6]
    b, r = VELOCITY_MAX_M_S, RATE_MAX_RAD_S
    if -b <= vx <= b and -b <= vy <= b and -b <= vz <= b and -r <= wx <= r and -r <= wy <= r and -r <= wz <= r:
        return (vx, vy, vz), (wx, wy, wz)
    lin = tuple(check(f"twist.linear.{n}", c, VELOCITY_MAX_M_S) for n, c in zip("xyz", (vx, vy, vz)))
    ang = tuple(check(f"twist.angular.{n}", c, RATE_MAX_RAD_S) for n, c in zip("xyz", (wx, wy, wz)))
    return lin, ang


# A sensor's reading is passed on as it came, non-finite values included: the estimator's gate
# refuses and counts those (heli_estimator_node.ekf). Only a malformed buffer is refused here.

def imu_values(data: bytes) -> tuple[int, tuple[float, ...]]:
    """sensor_msgs/Imu -> (ns, (gyro (3) rad/s, specific force (3) m/s^2))."""
    ns, v = _stamped(data, 37)
    return ns, v[13:16] + v[25:28]


def mocap_values(data: bytes) -> tuple[int, tuple[float, ...]]:
    """PoseWithCovarianceStamped -> (ns, (position (3) m, orientation x y z w))."""
    ns, v = _stamped(data, 43)
    return ns, v[0:7]


def gnss_values(data: bytes) -> tuple[int, tuple[float, ...]]:
    """nav_msgs/Odometry of a GNSS fix -> (ns, (position (3) m, velocity (3) m/s), world frame)."""
    ns, _frame, _child, v = _decode(cdr.decode_odometry, data)
    return ns, v[0:3] + v[43:46]


def magnetic_values(data: bytes) -> tuple[int, tuple[float, ...]]:
    """sensor_msgs/MagneticField -> (ns, field (3) T)."""
    ns, v = _stamped(data, 12)
    return ns, v[0:3]


def pressure_values(data: bytes) -> tuple[int, tuple[float, ...]]:
    """sensor_msgs/FluidPressure -> (ns, (pressure Pa,))."""
    ns, v = _stamped(data, 2)
    return ns, v[0:1]


def accel_values(data: bytes) -> tuple[int, Vector]:
    """AccelStamped -> (ns, linear (3) m/s^2)."""
    ns, v = _stamped(data, 6)
    x, y, z = v[0:3]
    b = ACCEL_MAX_M_S2
    if -b <= x <= b and -b <= y <= b and -b <= z <= b:
        return ns, (x, y, z)
    return ns, tuple(check(f"accel.linear.{n}", c, ACCEL_MAX_M_S2) for n, c in zip("xyz", (x, y, z)))  # type: ignore[return-value]


def pack_state(pose: tuple[Vector, Vector], twist: tuple[Vector, Vector], out: np.ndarray) -> np.ndarray:
    """The state layout (12,) of :mod:`heli_common.signals` into ``out``, from :func:`pose_values`
    and :func:`twist_values` results (already validated)."""
    return signals.pack_state(pose[0], twist[0], pose[1], twist[1], out)


def pack_reference(pose: tuple[Vector, Vector], twist: tuple[Vector, Vector], accel: Vector, out: np.ndarray) -> np.ndarray:
    """The reference layout (10,) into ``out``, from :func:`pose_values`, :func:`twist_values` and
    :func:`accel_values` results (already validated): the desired yaw is the pose's."""
    return signals.pack_reference(pose[0], twist[0], accel, pose[1][2], out)


def wrench_values(data: bytes) -> tuple[int, tuple[float, float, float, float]]:
    """WrenchStamped -> (ns, U = (Tm, Q1, Q2, Q3))."""
    ns, v = _stamped(data, 6)
    tm, q1, q2, q3 = v[2:6]
    t = TORQUE_MAX_NM
    if -THRUST_MAX_N <= tm <= THRUST_MAX_N and -t <= q1 <= t and -t <= q2 <= t and -t <= q3 <= t:
        return ns, (tm, q1, q2, q3)
    return ns, (check("wrench.force.z", tm, THRUST_MAX_N), check("wrench.torque.x", q1, TORQUE_MAX_NM),
                check("wrench.torque.y", q2, TORQUE_MAX_NM), check("wrench.torque.z", q3, TORQUE_MAX_NM))


def joint_values(data: bytes) -> tuple[int, tuple[float, float, float, float]]:
    """JointState -> (ns, Ua in ACTUATOR_NAMES order, matched by name)."""
    ns, names, position = _decode(cdr.decode_joint_state, data)
    if len(names) != len(position):
        raise BadMessageError("position", len(position), f"{len(names)} names but {len(position)} positions")
    if tuple(names) == ACTUATOR_NAMES and _within(position, ACTUATOR_MAX_RAD):
        return ns, tuple(position)  # type: ignore[return-value]
    by_name = dict(zip(names, position))
    for n in ACTUATOR_NAMES:
        if n not in by_name:
            raise BadMessageError(f"name[{n}]", None, "actuator missing")
    return ns, tuple(check(f"position[{n}]", by_name[n], ACTUATOR_MAX_RAD) for n in ACTUATOR_NAMES)  # type: ignore[return-value]


VALIDATORS = {
    "pose": pose_values,
    "twist": twist_values,
    "pose_covariance": pose_covariance_values,
    "twist_covariance": twist_covariance_values,
    "accel": accel_values,
    "wrench": wrench_values,
    "joint": joint_values,
}
