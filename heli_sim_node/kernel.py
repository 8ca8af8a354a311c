"""Compiled RK4 integration of the full model: the same arithmetic as :mod:`.plant`, in numba.

:class:`heli_sim_node.plant.HelicopterPlant` is the readable reference; this kernel repeats its
operations in the same order (no fast-math, so no reassociation or fused multiply-add), and a
test checks that both give bit-identical states. Compiled once and cached on disk
(``__pycache__``); the first flight on a fresh checkout pays a few seconds of compilation.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from heli_common.params import HeliParams

WIND_CODES = {"none": 0, "paper": 1}


def pack(p: HeliParams) -> np.ndarray:
    """Parameters as the kernel reads them, with the closed-form inverse of J appended."""
    det = p.Ixx * p.Izz - p.Ixz * p.Ixz
    return np.array([p.m, p.Ixx, p.Iyy, p.Izz, p.Ixz, p.hm, p.lm, p.ht, p.lt, p.Cm1, p.Cm3, p.Ct1, p.Ct3,
                     p.Cqm, p.Dqm, p.Cqt, p.Dqt, p.Ma, p.Lb, p.g,
                     p.Izz / det, p.Ixz / det, 1.0 / p.Iyy, p.Ixx / det])


@njit(cache=True)
def _wind(t, code, out):
    out[0] = 0.0
    out[1] = 0.0
    out[2] = 0.0
    if code == 0 or t <= 40.0 or t > 120.0:
        return
    s = math.sin(math.pi * t)
    if t <= 80.0:
        out[0] = s
        out[1] = s
    else:
        out[2] = s


@njit(cache=True)
def _deriv(s, f, p, d, k):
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
    inv_m = 1.0 / p[0]
    fx, fy, fz, l_, m_, n_ = f[0], f[1], f[2], f[3], f[4], f[5]
    ax = (ct * cp * fx + (cp * st * sf - cf * sp) * fy + (cf * cp * st + sf * sp) * fz) * inv_m + d[0]
    ay = (ct * sp * fx + (sp * st * sf + cf * cp) * fy + (cf * sp * st - sf * cp) * fz) * inv_m + d[1]
    az = (-st * fx + ct * sf * fy + ct * cf * fz) * inv_m - p[19] + d[2]
    tmp = sf * wq + cf * wr
    phi_d = wp + st / ct * tmp
    th_d = cf * wq - sf * wr
    psi_d = tmp / ct
    jx = p[1] * wp - p[4] * wr
    jy = p[2] * wq
    jz = -p[4] * wp + p[3] * wr
    bx = l_ - (wq * jz - wr * jy)
    by = m_ - (wr * jx - wp * jz)
    bz = n_ - (wp * jy - wq * jx)
    k[0] = s[3]
    k[1] = s[4]
    k[2] = s[5]
    k[3] = ax
    k[4] = ay
    k[5] = az
    k[6] = phi_d
    k[7] = th_d
    k[8] = psi_d
    k[9] = p[20] * bx + p[21] * bz
    k[10] = p[22] * by
    k[11] = p[21] * bx + p[23] * bz


@njit(cache=True)
def _forces(p, ua, f):
    th_m, th_t, a_s, b_s = ua[0], ua[1], ua[2], ua[3]
    tm = p[9] * th_m + p[10] * th_m * th_m * th_m
    tt = p[11] * th_t + p[12] * th_t * th_t * th_t
    a = abs(tm)
    qm = p[13] * a * math.sqrt(a) + p[14]
    a = abs(tt)
    qt = p[15] * a * math.sqrt(a) + p[16]
    sa = math.sin(a_s)
    ca = math.cos(a_s)
    sb = math.sin(b_s)
    cb = math.cos(b_s)
    f[0] = tm * sa
    f[1] = -tm * sb + tt
    f[2] = tm * cb * ca
    f[3] = tm * p[5] * sb + p[18] * b_s + tt * p[7] + qm * sa
    f[4] = tm * p[6] + tm * p[5] * sa + p[17] * a_s + qt - qm * sb
    f[5] = -tm * p[6] * sb - tt * p[8] + qm * ca * cb


@njit(cache=True)
def rk4_steps(s, ua, n, step0, rate, p, wind_code, out):
    """Integrate ``n`` RK4 steps of 1/rate from step index ``step0``; state ``s`` (12,) in place.

    Row i of ``out`` (n, 12) gets the state after step i (pass a (0, 12) array to skip)."""
    h = 1.0 / rate
    f = np.empty(6)
    _forces(p, ua, f)
    d0 = np.empty(3)
    dm = np.empty(3)
    d1 = np.empty(3)
    k1 = np.empty(12)
    k2 = np.empty(12)
    k3 = np.empty(12)
    k4 = np.empty(12)
    tmp = np.empty(12)
    keep = out.shape[0] > 0
    for i in range(n):
        t = (step0 + i) / rate
        _wind(t, wind_code, d0)
        _wind(t + 0.5 * h, wind_code, dm)
        _wind(t + h, wind_code, d1)
        _deriv(s, f, p, d0, k1)
        for j in range(12):
            tmp[j] = s[j] + 0.5 * h * k1[j]
        _deriv(tmp, f, p, dm, k2)
        for j in range(12):
            tmp[j] = s[j] + 0.5 * h * k2[j]
        _deriv(tmp, f, p, dm, k3)
        for j in range(12):
            tmp[j] = s[j] + h * k3[j]
        _deriv(tmp, f, p, d1, k4)
        c = h / 6.0
        for j in range(12):
            s[j] = s[j] + c * (k1[j] + 2.0 * (k2[j] + k3[j]) + k4[j])
        if keep:
            for j in range(12):
                out[i, j] = s[j]
