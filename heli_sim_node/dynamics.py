"""The full nonlinear helicopter model, eqs (2.1)-(2.9) with rotor maps (2.15)-(2.16), compiled.

This is the plant's one implementation: the simulator integrates it (:func:`rk4_steps`), the
trim and the switching-gain analysis evaluate it (:func:`derivative`, :func:`forces_into`).
The arithmetic is scalar numba with no fast-math, so no reassociation or fused multiply-add;
``tests/reference_plant.py`` is a readable Python oracle the tests compare it with, bit for bit.

State (12,): the layout of :mod:`heli_common.signals` (world P and V, z up; ZYX Euler angles;
body rates). Input: ``Ua = [theta_m, theta_t, a_s, b_s]`` (rad), held over each step.
Disturbance: a world-frame acceleration d (m/s^2), the wind of :mod:`.wind`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from heli_common.params import HeliParams
from heli_common.rotor import rotor_thrust, rotor_torque
from heli_common.signals import STATE_SIZE
from heli_sim_node.actuators import (
    ACT_STATE_SIZE,
    DELAY_STEPS,
    IDEAL,
    PROFILE,
    actuator_derivative_into,
    applied_into,
    delayed_command,
    settle_algebraic,
)
from heli_sim_node.wind import wind_into

# Offsets into the packed parameters (:func:`pack`).
M, IXX, IYY, IZZ, IXZ, HM, LM, HT, LT, CM1, CM3, CT1, CT3, CQM, DQM, CQT, DQT, MA, LB, G, JI11, JI13, JI22, JI33 = range(24)


def pack(p: HeliParams) -> np.ndarray:
    """Parameters as the compiled code reads them, with the closed-form inverse of
    J = [[Ixx, 0, -Ixz], [0, Iyy, 0], [-Ixz, 0, Izz]] appended.

    Raises
    ------
    ValueError
        If the inertia matrix is not positive definite.
    """
    if not p.inertia_is_positive_definite():
        raise ValueError("inertia matrix is not positive definite")
    det = p.Ixx * p.Izz - p.Ixz * p.Ixz
    return np.array([p.m, p.Ixx, p.Iyy, p.Izz, p.Ixz, p.hm, p.lm, p.ht, p.lt, p.Cm1, p.Cm3, p.Ct1, p.Ct3,
                     p.Cqm, p.Dqm, p.Cqt, p.Dqt, p.Ma, p.Lb, p.g,
                     p.Izz / det, p.Ixz / det, 1.0 / p.Iyy, p.Ixx / det])


@njit(cache=True)
def forces_into(p, ua, f):
    """Body-frame force F (2.8) and torque Q (2.9) for commands ``ua`` (4,): ``f`` (10,) <-
    ``[Fx, Fy, Fz N, L, M, N N m, Tm, Tt N, Qm, Qt N m]``.

    Two terms of (2.9) are kept exactly as printed although their sign differs from r x F in
    the paper's z-up frame: ``+Tt ht`` in L and ``-Tm lm sin(b_s)`` in N (ERRATA 7)."""
    th_m, th_t, a_s, b_s = ua[0], ua[1], ua[2], ua[3]
    tm = rotor_thrust(p[CM1], p[CM3], th_m)
    tt = rotor_thrust(p[CT1], p[CT3], th_t)
    qm = rotor_torque(p[CQM], p[DQM], tm)
    qt = rotor_torque(p[CQT], p[DQT], tt)
    sa = math.sin(a_s)
    ca = math.cos(a_s)
    sb = math.sin(b_s)
    cb = math.cos(b_s)
    f[0] = tm * sa
    f[1] = -tm * sb + tt
    f[2] = tm * cb * ca
    f[3] = tm * p[HM] * sb + p[LB] * b_s + tt * p[HT] + qm * sa
    f[4] = tm * p[LM] + tm * p[HM] * sa + p[MA] * a_s + qt - qm * sb
    f[5] = -tm * p[LM] * sb - tt * p[LT] + qm * ca * cb
    f[6] = tm
    f[7] = tt
    f[8] = qm
    f[9] = qt


@njit(cache=True)
def derivative_into(s, f, p, d, k):
    """``k`` (12,) <- the state derivative of eqs (2.1)-(2.4) at state ``s`` with body force and
    torque ``f`` (:func:`forces_into`) and wind ``d`` (3,)."""
    phi = s[6]
    th = s[7]
    psi = s[8]
    wp = s[9]
    wq = s[10]
    wr = s[11]
    cf = math.cos(phi)
    sf = math.sin(phi)
    ct = math.cos(th)
    st = math.sin(th)
    cp = math.cos(psi)
    sp = math.sin(psi)
    inv_m = 1.0 / p[M]
    fx, fy, fz, l_, m_, n_ = f[0], f[1], f[2], f[3], f[4], f[5]
    # Eq 2.2: m V_dot = -m g e3 + R(gamma) F + m d.
    k[3] = (ct * cp * fx + (cp * st * sf - cf * sp) * fy + (cf * cp * st + sf * sp) * fz) * inv_m + d[0]
    k[4] = (ct * sp * fx + (sp * st * sf + cf * cp) * fy + (cf * sp * st - sf * cp) * fz) * inv_m + d[1]
    k[5] = (-st * fx + ct * sf * fy + ct * cf * fz) * inv_m - p[G] + d[2]
    # Eq 2.3 in Euler angles: gamma_dot = H(gamma) omega (ERRATA 3).
    tmp = sf * wq + cf * wr
    k[6] = wp + st / ct * tmp
    k[7] = cf * wq - sf * wr
    k[8] = tmp / ct
    # Eq 2.4: J omega_dot = -omega x J omega + Q.
    jx = p[IXX] * wp - p[IXZ] * wr
    jy = p[IYY] * wq
    jz = -p[IXZ] * wp + p[IZZ] * wr
    bx = l_ - (wq * jz - wr * jy)
    by = m_ - (wr * jx - wp * jz)
    bz = n_ - (wp * jy - wq * jx)
    k[0] = s[3]
    k[1] = s[4]
    k[2] = s[5]
    k[9] = p[JI11] * bx + p[JI13] * bz
    k[10] = p[JI22] * by
    k[11] = p[JI13] * bx + p[JI33] * bz


@njit(cache=True)
def rk4_steps(s, ua, n, step0, rate, p, wind_code, out, extra, act, act_state, delay_buf):
    """Integrate ``n`` classical RK4 steps of 1/rate from step index ``step0`` with the command
    ``ua`` (4,) held (zero-order hold); the state ``s`` (12,) is updated in place.

    ``act`` (:func:`.actuators.pack_actuators`) selects the actuators. Ideal: ``ua`` is applied
    as is, so the rotor force and torque are evaluated once. Servo: the actuator state
    ``act_state`` (6,) is integrated with ``s`` in the same RK4 stages and the force is evaluated
    at every stage from the applied Ua; ``delay_buf`` (D + 1, 4) takes ``ua`` as the command of
    each step. The wind is evaluated at ``t``, ``t + h/2`` and ``t + h``; row i of ``extra``
    (n, 3), m/s^2, is added to it at every stage of step i (held over the step; a (0, 3) array
    adds nothing, not even zeros). Row i of ``out`` (n, 12) gets the state after step i (pass a
    (0, 12) array to skip)."""
    rk4_steps_into(s, ua, n, step0, rate, p, wind_code, out, extra, act, act_state, delay_buf, np.empty(RK4_WORK_SIZE))


RK4_WORK_SIZE = 79
"""Length of :func:`rk4_steps_into`'s scratch: the forces (10), the three disturbances (3 each), the
four stages and the stage state (12 each)."""


@njit(cache=True)
def rk4_steps_into(s, ua, n, step0, rate, p, wind_code, out, extra, act, act_state, delay_buf, work):
    """:func:`rk4_steps` with its scratch in ``work`` (:data:`RK4_WORK_SIZE`,), for a caller that
    integrates every control tick (the offline engine's loop): the nine arrays allocated per call
    cost about 0.08 us of its 0.85 (two physics steps). The same operations in the same order, the same bits."""
    if act[PROFILE] != IDEAL:
        _rk4_servo(s, ua, n, step0, rate, p, wind_code, out, extra, act, act_state, delay_buf)
        return
    h = 1.0 / rate
    f = work[0:10]
    forces_into(p, ua, f)
    d0, dm, d1 = work[10:13], work[13:16], work[16:19]
    k1, k2, k3, k4, tmp = work[19:31], work[31:43], work[43:55], work[55:67], work[67:79]
    for i in range(n):
        _disturbance(step0 + i, rate, wind_code, extra, i, d0, dm, d1)
        derivative_into(s, f, p, d0, k1)
        _along(tmp, s, 0.5 * h, k1)
        derivative_into(tmp, f, p, dm, k2)
        _along(tmp, s, 0.5 * h, k2)
        derivative_into(tmp, f, p, dm, k3)
        _along(tmp, s, h, k3)
        derivative_into(tmp, f, p, d1, k4)
        _rk4_update(s, h / 6.0, k1, k2, k3, k4)
        if out.shape[0] > 0:
            out[i, :] = s


# Separate from rk4_steps's ideal loop, which the offline engine runs at the physics rate: a
# shared loop branching on the profile at every stage flew the 120 s ideal-actuator flight about 14 %
# slower (median of 7, three times each).
@njit(cache=True)
def _rk4_servo(s, ua, n, step0, rate, p, wind_code, out, extra, act, xs, delay_buf):
    """:func:`rk4_steps` with the servo and flapping states integrated beside the body's."""
    h = 1.0 / rate
    na = ACT_STATE_SIZE
    f, ua_applied, u_d = np.empty(10), np.empty(4), np.empty(4)
    d0, dm, d1 = np.empty(3), np.empty(3), np.empty(3)
    k1, k2, k3, k4, tmp = np.empty(12), np.empty(12), np.empty(12), np.empty(12), np.empty(12)
    a1, a2, a3, a4, atmp = np.empty(na), np.empty(na), np.empty(na), np.empty(na), np.empty(na)
    slots = int(act[DELAY_STEPS]) + 1
    for i in range(n):
        step = step0 + i
        delay_buf[step % slots, :] = ua
        delayed_command(act, ua, delay_buf, step, u_d)
        _disturbance(step, rate, wind_code, extra, i, d0, dm, d1)
        _stage(s, xs, u_d, p, act, d0, f, ua_applied, k1, a1)
        _along(tmp, s, 0.5 * h, k1)
        _along(atmp, xs, 0.5 * h, a1)
        _stage(tmp, atmp, u_d, p, act, dm, f, ua_applied, k2, a2)
        _along(tmp, s, 0.5 * h, k2)
        _along(atmp, xs, 0.5 * h, a2)
        _stage(tmp, atmp, u_d, p, act, dm, f, ua_applied, k3, a3)
        _along(tmp, s, h, k3)
        _along(atmp, xs, h, a3)
        _stage(tmp, atmp, u_d, p, act, d1, f, ua_applied, k4, a4)
        _rk4_update(s, h / 6.0, k1, k2, k3, k4)
        _rk4_update(xs, h / 6.0, a1, a2, a3, a4)
        settle_algebraic(act, xs, u_d)
        if out.shape[0] > 0:
            out[i, :] = s


@njit(cache=True, inline="always")
def _along(into, x, step, k):
    """``into = x + step k``: the state at which an RK4 stage is evaluated."""
    for j in range(x.shape[0]):
        into[j] = x[j] + step * k[j]


@njit(cache=True, inline="always")
def _rk4_update(x, c, k1, k2, k3, k4):
    """``x += c (k1 + 2 (k2 + k3) + k4)`` with ``c = h / 6``: the RK4 step."""
    for j in range(x.shape[0]):
        x[j] = x[j] + c * (k1[j] + 2.0 * (k2[j] + k3[j]) + k4[j])


@njit(cache=True)
def _disturbance(step, rate, wind_code, extra, i, d0, dm, d1):
    """The disturbance at the start, middle and end of step ``step`` (eq 5.50 plus row i of ``extra``, if any)."""
    h = 1.0 / rate
    t = step / rate
    wind_into(t, wind_code, d0)
    wind_into(t + 0.5 * h, wind_code, dm)
    wind_into(t + h, wind_code, d1)
    if extra.shape[0] > 0:
        for j in range(3):
            d0[j] += extra[i, j]
            dm[j] += extra[i, j]
            d1[j] += extra[i, j]


@njit(cache=True)
def _stage(s, xs, u_d, p, act, d, f, ua_applied, k, kd):
    """One RK4 stage of the body and actuators: ``k`` (12,), ``kd`` (6,) at ``(s, xs)``."""
    applied_into(act, xs, u_d, ua_applied)
    forces_into(p, ua_applied, f)
    derivative_into(s, f, p, d, k)
    actuator_derivative_into(act, xs, u_d, s, kd)


# -- readable entry points for Python callers (trim, analysis, tests) ----------------------------


def derivative(params: HeliParams, s, ua, d=(0.0, 0.0, 0.0), packed: np.ndarray | None = None) -> np.ndarray:
    """State derivative (12,) of eqs (2.1)-(2.4) at state ``s`` (12,), commands ``ua`` (4,), wind ``d`` (3,).

    ``packed``: :func:`pack` of ``params``, for callers that evaluate many states."""
    p = pack(params) if packed is None else packed
    f = np.empty(10)
    forces_into(p, np.asarray(ua, dtype=float), f)
    k = np.empty(STATE_SIZE)
    derivative_into(np.asarray(s, dtype=float), f, p, np.asarray(d, dtype=float), k)
    return k
