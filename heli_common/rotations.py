"""Rotations and Euler-angle kinematics (ZYX: phi roll, theta pitch, psi yaw; ERRATA 1 and 3).

Frames: the world ("base") frame has z up; body rates ``omega = [p, q, r]`` are in the body frame.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


def euler_rate_matrix(phi: float, theta: float) -> np.ndarray:
    """H(gamma) of eq (2.25) with the ERRATA 3 correction: ``gamma_dot = H omega``, shape (3, 3)."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    return np.array(
        [
            [1.0, st * sf / ct, st * cf / ct],
            [0.0, cf, -sf],
            [0.0, sf / ct, cf / ct],
        ]
    )


@njit(cache=True)
def quaternion_from_euler(phi, theta, psi):
    """Unit quaternion ``(x, y, z, w)`` of the ZYX rotation R(gamma). Compiled: the offline
    engine's measurement (:func:`heli_common.signals.measure`) and the pose messages run it."""
    cr, sr = math.cos(phi / 2), math.sin(phi / 2)
    cp, sp = math.cos(theta / 2), math.sin(theta / 2)
    cy, sy = math.cos(psi / 2), math.sin(psi / 2)
    return (
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    )


@njit(cache=True)
def euler_from_quaternion(x, y, z, w):
    """ZYX Euler angles ``(phi, theta, psi)`` of a unit quaternion ``(x, y, z, w)``. Compiled, as above."""
    phi = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    s = 2.0 * (w * y - z * x)
    theta = math.asin(max(-1.0, min(1.0, s)))
    psi = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return phi, theta, psi


# -- quaternion algebra for the strapdown sensors and the estimator: (x, y, z, w), Hamilton,
# body -> world, so that ``v_world = R(q) v_body`` and ``q_next = q * exp(omega dt)`` for body rates.

@njit(cache=True)
def quat_multiply(a, b, out):
    """``out`` (4,) <- the Hamilton product ``a * b`` of (x, y, z, w) quaternions (4,)."""
    ax, ay, az, aw = a[0], a[1], a[2], a[3]
    bx, by, bz, bw = b[0], b[1], b[2], b[3]
    out[0] = aw * bx + ax * bw + ay * bz - az * by
    out[1] = aw * by - ax * bz + ay * bw + az * bx
    out[2] = aw * bz + ax * by - ay * bx + az * bw
    out[3] = aw * bw - ax * bx - ay * by - az * bz


@njit(cache=True)
def quat_exp(rx, ry, rz, out):
    """``out`` (4,) <- the unit quaternion of the rotation vector ``(rx, ry, rz)`` rad."""
    angle = math.sqrt(rx * rx + ry * ry + rz * rz)
    if angle < 1e-12:
        s = 0.5  # sin(a/2)/a -> 1/2
    else:
        s = math.sin(0.5 * angle) / angle
    out[0], out[1], out[2], out[3] = rx * s, ry * s, rz * s, math.cos(0.5 * angle)


@njit(cache=True)
def quat_rotation(q, out):
    """``out`` (3, 3) <- R(q), body -> world, of a unit quaternion (x, y, z, w)."""
    x, y, z, w = q[0], q[1], q[2], q[3]
    out[0, 0] = 1.0 - 2.0 * (y * y + z * z)
    out[0, 1] = 2.0 * (x * y - w * z)
    out[0, 2] = 2.0 * (x * z + w * y)
    out[1, 0] = 2.0 * (x * y + w * z)
    out[1, 1] = 1.0 - 2.0 * (x * x + z * z)
    out[1, 2] = 2.0 * (y * z - w * x)
    out[2, 0] = 2.0 * (x * z - w * y)
    out[2, 1] = 2.0 * (y * z + w * x)
    out[2, 2] = 1.0 - 2.0 * (x * x + y * y)
