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
