"""The nominal inversion every law ends in, compiled: desired accelerations -> ``U = [Tm, Q]``.

Position side: a desired world acceleration ``a`` gives the desired force ``m (a + g e3)``
(its vertical part floored at 0.1 m g), tilt limited to ``tan(tilt_max)``; ``Tm`` is its
projection on the current body z axis, and the desired roll and pitch put body z along it at the
desired yaw. Attitude side: desired body angular accelerations ``omega_dot`` give
``Q = J omega_dot + omega x J omega``, the nominal part of (2.22)/(2.28); desired Euler-angle
accelerations pass ``omega_dot = H^-1 (gamma_dd - H_dot omega)`` first. All on the nominal
mass and inertia (Table 2), scalar loops, no fast-math.
"""

from __future__ import annotations

import math

from numba import njit

from heli_controller_node.law import OUT_FORCE

_FORCE = OUT_FORCE.start


@njit(cache=True)
def wrap_angle(a):
    """Wrap to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@njit(cache=True)
def attitude_trig(meas):
    """``(cos phi, sin phi, cos theta, sin theta)`` of a state (12,): what the functions named ``*_at``
    take, so that a law that calls several of them computes them once (the same libm values)."""
    phi, theta = meas[6], meas[7]
    return math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)


@njit(cache=True)
def euler_rates(meas):
    """The measured Euler rates ``gamma_dot = H(gamma) omega`` (3 floats) of a state (12,)."""
    cf, sf, ct, st = attitude_trig(meas)
    return euler_rates_at(meas, cf, sf, ct, st)


@njit(cache=True)
def euler_rates_at(meas, cf, sf, ct, st):
    """:func:`euler_rates` with the attitude's :func:`attitude_trig` given."""
    p, q, r = meas[9], meas[10], meas[11]
    gd0 = p + (st * sf / ct) * q + (st * cf / ct) * r
    gd1 = cf * q - sf * r
    gd2 = (sf / ct) * q + (cf / ct) * r
    return gd0, gd1, gd2


@njit(cache=True)
def thrust_and_attitude(meas, yaw_d, ax, ay, az, m, g, tan_tilt, outputs):
    """``(Tm, phi_c, theta_c, tilt_limited, floored)`` for the desired world acceleration ``(ax, ay, az)``;
    the demanded force before the tilt limiter (z after the floor) goes into ``outputs``
    at :data:`heli_controller_node.law.OUT_FORCE` (the head every law shares).

    ``tilt_limited``: the horizontal force was cut to the tilt limit; ``floored``: the vertical
    force was raised to 0.1 m g (an integrator must not wind up against either)."""
    cf, sf, ct, st = attitude_trig(meas)
    return thrust_and_attitude_at(meas, cf, sf, ct, st, yaw_d, ax, ay, az, m, g, tan_tilt, outputs)


@njit(cache=True)
def thrust_and_attitude_at(meas, cf, sf, ct, st, yaw_d, ax, ay, az, m, g, tan_tilt, outputs):
    """:func:`thrust_and_attitude` with the attitude's :func:`attitude_trig` given."""
    fx = m * ax
    fy = m * ay
    fz = m * az + m * g
    floored = fz < 0.1 * m * g
    fz = max(fz, 0.1 * m * g)
    outputs[_FORCE], outputs[_FORCE + 1], outputs[_FORCE + 2] = fx, fy, fz
    h = math.hypot(fx, fy)
    hmax = fz * tan_tilt
    limited = h > hmax
    if limited:
        fx, fy = fx * hmax / h, fy * hmax / h
    psi = meas[8]
    cp, sp = math.cos(psi), math.sin(psi)
    tm = fx * (cf * cp * st + sf * sp) + fy * (cf * sp * st - sf * cp) + fz * (ct * cf)
    # Desired roll/pitch: body z along the force, with the desired yaw.
    norm = math.sqrt(fx * fx + fy * fy + fz * fz)
    zx, zy, zz = fx / norm, fy / norm, fz / norm
    cy, sy = math.cos(yaw_d), math.sin(yaw_d)
    zx, zy = cy * zx + sy * zy, -sy * zx + cy * zy
    phi_c = math.atan2(-zy, math.hypot(zx, zz))
    theta_c = math.atan2(zx, zz)
    return tm, phi_c, theta_c, limited, floored


@njit(cache=True)
def body_torques(meas, a1, a2, a3, ixx, iyy, izz, ixz):
    """``Q = J omega_dot + omega x J omega`` (3 floats) for the desired body angular acceleration ``(a1, a2, a3)``."""
    wp, wq, wr = meas[9], meas[10], meas[11]
    jx, jy, jz = ixx * wp - ixz * wr, iyy * wq, -ixz * wp + izz * wr
    q1 = ixx * a1 - ixz * a3 + (wq * jz - wr * jy)
    q2 = iyy * a2 + (wr * jx - wp * jz)
    q3 = -ixz * a1 + izz * a3 + (wp * jy - wq * jx)
    return q1, q2, q3


@njit(cache=True)
def body_acceleration(meas, phid, thd, g1, g2, g3):
    """``omega_dot = H^-1 (gamma_dd - H_dot omega)`` (3 floats) for the desired Euler accelerations
    ``(g1, g2, g3)``; ``phid, thd`` are the measured roll and pitch rates (:func:`euler_rates`)."""
    cf, sf, ct, st = attitude_trig(meas)
    return body_acceleration_at(meas, cf, sf, ct, st, phid, thd, g1, g2, g3)


@njit(cache=True)
def body_acceleration_at(meas, cf, sf, ct, st, phid, thd, g1, g2, g3):
    """:func:`body_acceleration` with the attitude's :func:`attitude_trig` given."""
    wq, wr = meas[10], meas[11]
    tt, sec = st / ct, 1.0 / ct
    sec2 = sec * sec
    # H_dot omega (rows of dH/dt, tests/reference_plant.py euler_rate_matrix_dot; its first column is zero).
    hw1 = (phid * tt * cf + thd * sf * sec2) * wq + (-phid * tt * sf + thd * cf * sec2) * wr
    hw2 = -phid * sf * wq - phid * cf * wr
    hw3 = (phid * cf * sec + thd * sf * st * sec2) * wq + (-phid * sf * sec + thd * cf * st * sec2) * wr
    b1, b2, b3 = g1 - hw1, g2 - hw2, g3 - hw3
    # H^-1 = [[1, 0, -s(theta)], [0, c(phi), s(phi) c(theta)], [0, -s(phi), c(phi) c(theta)]].
    a1 = b1 - st * b3
    a2 = cf * b2 + sf * ct * b3
    a3 = -sf * b2 + cf * ct * b3
    return a1, a2, a3


@njit(cache=True)
def body_rates_from_euler(meas, gd0, gd1, gd2):
    """``omega = H^-1 gamma_dot`` (3 floats) at the measured attitude."""
    cf, sf, ct, st = attitude_trig(meas)
    return body_rates_from_euler_at(cf, sf, ct, st, gd0, gd1, gd2)


@njit(cache=True)
def body_rates_from_euler_at(cf, sf, ct, st, gd0, gd1, gd2):
    """:func:`body_rates_from_euler` with the attitude's :func:`attitude_trig` given."""
    return gd0 - st * gd2, cf * gd1 + sf * ct * gd2, -sf * gd1 + cf * ct * gd2
