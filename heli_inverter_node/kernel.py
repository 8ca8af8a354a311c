"""Compiled Dynamic Inverter with the actuator clamp: the arithmetic of :func:`.inverter.invert`
and :meth:`.inverter.ActuatorLimits.clamp`, in numba, bit for bit (tested).

:mod:`.inverter` is the readable reference and the one that explains a refusal; this kernel is
the offline engine's fast path. Same operations in the same order, no fast-math; ``x ** 3`` is
written ``math.pow(x, 3.0)`` because that is what CPython computes (numba would otherwise
expand it into products).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from heli_common.params import HeliParams
from heli_inverter_node.inverter import ACTUATOR_NAMES, ActuatorLimits

REFUSED = -1  # non-finite U or singular QA: :func:`.inverter.invert` says which


def pack(p: HeliParams) -> np.ndarray:
    """The model parameters the inverter reads, in the kernel's order."""
    return np.array([p.Cm1, p.Cm3, p.Ct1, p.Ct3, p.Cqm, p.Dqm, p.ht, p.hm, p.lm, p.lt, p.Lb, p.Ma])


def pack_limits(limits: ActuatorLimits) -> np.ndarray:
    """Limits (4, 2) ``[min, max]`` rows in the order of ``ACTUATOR_NAMES``."""
    return np.array([getattr(limits, n) for n in ACTUATOR_NAMES], dtype=float)


@njit(cache=True)
def _pitch(c1, c3, thrust):
    p = c1 / c3
    half_q = -0.5 * thrust / c3
    root_delta = math.sqrt(math.pow(p / 3.0, 3.0) + half_q * half_q)
    x = np.cbrt(-half_q + root_delta) + np.cbrt(-half_q - root_delta)
    for _ in range(2):
        x -= (c3 * x * x * x + c1 * x - thrust) / (3.0 * c3 * x * x + c1)
    return x


@njit(cache=True)
def invert_clamp(u, p, limits, ua):
    """``ua`` (4,) <- clamp(invert(``u`` (4,))). Returns the bit mask of the clamped actuators
    (bit i for ``ACTUATOR_NAMES[i]``), or REFUSED (``ua`` untouched)."""
    tm, q1, q2, q3 = u[0], u[1], u[2], u[3]
    if not (math.isfinite(tm) and math.isfinite(q1) and math.isfinite(q2) and math.isfinite(q3)):
        return REFUSED
    cm1, cm3, ct1, ct3, cqm, dqm, ht, hm, lm, lt, lb, ma = p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8], p[9], p[10], p[11]
    th_m = _pitch(cm1, cm3, tm)
    a = abs(tm)
    qm = cqm * a * math.sqrt(a) + dqm
    a00, a01, a02 = ht, qm, tm * hm + lb
    a10, a11, a12 = 0.0, tm * hm + ma, -qm
    a20, a21, a22 = -lt, 0.0, -tm * lm
    r0, r1, r2 = q1, q2 - tm * lm, q3 - qm
    det = a00 * (a11 * a22 - a12 * a21) - a01 * (a10 * a22 - a12 * a20) + a02 * (a10 * a21 - a11 * a20)
    if not abs(det) > 1e-9:
        return REFUSED
    tt = (r0 * (a11 * a22 - a12 * a21) - a01 * (r1 * a22 - a12 * r2) + a02 * (r1 * a21 - a11 * r2)) / det
    a_s = (a00 * (r1 * a22 - a12 * r2) - r0 * (a10 * a22 - a12 * a20) + a02 * (a10 * r2 - r1 * a20)) / det
    b_s = (a00 * (a11 * r2 - r1 * a21) - a01 * (a10 * r2 - r1 * a20) + r0 * (a10 * a21 - a11 * a20)) / det
    th_t = _pitch(ct1, ct3, tt)
    if not (math.isfinite(th_m) and math.isfinite(th_t) and math.isfinite(a_s) and math.isfinite(b_s)):
        return REFUSED
    hit = 0
    vals = (th_m, th_t, a_s, b_s)
    for i in range(4):
        v = vals[i]
        c = min(max(v, limits[i, 0]), limits[i, 1])
        if c != v:
            hit |= 1 << i
        ua[i] = c
    return hit
