"""Compiled arithmetic of the controllers: fuzzy basis, command filter, one control tick.

:mod:`.sliding` holds the controller objects (gains, retuning, reset, the loops' API);
the arithmetic they run every tick is here, in numba, written as scalar loops (no fast-math,
so no reassociation or fused multiply-add). Every engine and the node call these same
functions, so the offline engine and the ROS graph stay bit-identical to each other.

Numerics against a numpy formulation: ``math.exp`` is libm's, numpy's ``np.exp`` on an
AVX-512 machine is its own SIMD routine (they differ by 1 ulp in about 5 % of arguments), and
sums run left to right rather than numpy's pairwise order. Tests check the kernels against the
numpy formulas to a few ulps (``tests/test_controller_kernel.py``).

Layouts (the controller packs and unpacks them; see :class:`~.sliding.SlidingController`):

``meas`` (12,), ``ref`` (10,)
    The state and reference layouts of :mod:`heli_common.signals`.
``params`` (PARAMS_SIZE,)
    ``c (6), k (6), eta (6), boundary_layer, tan(tilt_max), m, g, Ixx, Iyy, Izz, Ixz,
    adaptation gain (6, sign included), theta_max (6), adaptation period s, fuzzy (0 or 1),
    sigma-modification 1/s, dead zone on |S| (6), adaptation freeze bound on |S| (6, 0 = none)``.
``filter_state`` (3, 3)
    Command-filter state: rows value, rate, acceleration; columns phi, theta, psi.
``outputs`` (OUTPUTS_SIZE,)
    ``U (4) [Tm N, Q N m], e (6), e_dot (6), S (6), gamma_dot (3), attitude command (3),
    demanded force (3)``: the world-frame force ``m (a + g e3)`` the position loop asks for, N,
    before the tilt limiter (its z after the floor at 0.1 m g): what the saturation metrics read.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# Offsets into ``params``.
C, K, ETA, BL, TAN_TILT, MASS, GRAV, IXX, IYY, IZZ, IXZ, GAIN, THETA_MAX, DT_ADAPT, FUZZY, SIGMA_MOD, DEAD_ZONE, S_FREEZE = (
    0, 6, 12, 18, 19, 20, 21, 22, 23, 24, 25, 26, 32, 38, 39, 40, 41, 47)
PARAMS_SIZE = 53
# Offsets into ``outputs``, and the slices a caller reads.
U, E, ED, S, GDOT, CMD, FORCE = 0, 4, 10, 16, 22, 25, 28
OUTPUTS_SIZE = 31
OUT_U, OUT_E, OUT_E_DOT, OUT_S = slice(U, U + 4), slice(E, E + 6), slice(ED, ED + 6), slice(S, S + 6)
OUT_GAMMA_DOT, OUT_ATTITUDE_COMMAND, OUT_FORCE = slice(GDOT, GDOT + 3), slice(CMD, CMD + 3), slice(FORCE, FORCE + 3)
# Bits of ``loops``.
ADAPT, APPROX, CONTROL, RESTART = 1, 2, 4, 8


@njit(cache=True)
def wrap_angle(a):
    """Wrap to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@njit(cache=True)
def fuzzy_basis(e, ed, e_centers, e_inv, edot_centers, edot_inv, xi):
    """Normalised firing strengths (3.39) of ``c`` channels into ``xi`` (c, n*n).

    ``e``, ``ed`` (c,); centres (c, n); inverse widths (c,). Rule ``l = i n + j`` pairs error
    set ``i`` with error-rate set ``j``. Memberships are computed in the log domain and shifted
    by their maximum, so far outside the sets the basis stays finite (it saturates on the
    nearest rule)."""
    c, n = e_centers.shape
    ea = np.empty(n)
    eb = np.empty(n)
    for ch in range(c):
        ma = -math.inf
        mb = -math.inf
        for i in range(n):
            a = (e[ch] - e_centers[ch, i]) * e_inv[ch]
            b = (ed[ch] - edot_centers[ch, i]) * edot_inv[ch]
            ea[i] = -0.5 * a * a
            eb[i] = -0.5 * b * b
            ma = max(ma, ea[i])
            mb = max(mb, eb[i])
        for i in range(n):
            ea[i] = math.exp(ea[i] - ma)
            eb[i] = math.exp(eb[i] - mb)
        total = 0.0
        for i in range(n):
            for j in range(n):
                w = ea[i] * eb[j]
                xi[ch, i * n + j] = w
                total += w
        for r in range(n * n):
            xi[ch, r] /= total


@njit(cache=True)
def filter_advance(transition, input_gain, x, command):
    """One step of the command filter in place: ``x <- transition x + input_gain command`` (x (3, ch), input_gain (3,))."""
    ch = x.shape[1]
    for j in range(ch):
        x0, x1, x2 = x[0, j], x[1, j], x[2, j]
        for i in range(3):
            x[i, j] = transition[i, 0] * x0 + transition[i, 1] * x1 + transition[i, 2] * x2 + input_gain[i] * command[j]


@njit(cache=True)
def errors(meas, ref, params, filter_state, outputs):
    """Tracking errors ``e = x_d - x`` (3.31), ``e_dot``, surfaces ``S = e_dot + c e`` (3.32)
    and the measured Euler rates ``gamma_dot = H(gamma) omega``, into ``outputs``."""
    phi, theta = meas[6], meas[7]
    cf, sf, ct, st = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
    p, q, r = meas[9], meas[10], meas[11]
    gd0 = p + (st * sf / ct) * q + (st * cf / ct) * r
    gd1 = cf * q - sf * r
    gd2 = (sf / ct) * q + (cf / ct) * r
    outputs[GDOT], outputs[GDOT + 1], outputs[GDOT + 2] = gd0, gd1, gd2
    for i in range(3):
        outputs[E + i] = ref[i] - meas[i]
        outputs[ED + i] = ref[3 + i] - meas[3 + i]
        outputs[E + 3 + i] = filter_state[0, i] - meas[6 + i]
    outputs[E + 5] = wrap_angle(outputs[E + 5])
    outputs[ED + 3] = filter_state[1, 0] - gd0
    outputs[ED + 4] = filter_state[1, 1] - gd1
    outputs[ED + 5] = filter_state[1, 2] - gd2
    for i in range(6):
        outputs[S + i] = outputs[ED + i] + params[C + i] * outputs[E + i]


@njit(cache=True)
def control(meas, ref, params, filter_state, transition, input_gain, f_hat, outputs):
    """Control loop: ``U`` from the errors in ``outputs`` and ``f_hat``, then advance the filter.

    Position loop -> tilt-limited desired force -> ``Tm`` and the desired roll and pitch;
    attitude loop -> ``omega_dot = H^-1 (gamma_dd_cmd - H_dot omega)`` ->
    ``Q = J omega_dot + omega x J omega`` (see :mod:`.sliding`)."""
    bl = params[BL]
    v = np.empty(6)
    for i in range(6):
        s = outputs[S + i]
        if bl > 0.0:
            sw = min(max(s / bl, -1.0), 1.0)
        else:
            sw = 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)
        v[i] = params[C + i] * outputs[ED + i] + params[K + i] * s + params[ETA + i] * sw - f_hat[i]
    m, g = params[MASS], params[GRAV]
    fx = m * (ref[6] + v[0])
    fy = m * (ref[7] + v[1])
    fz = m * (ref[8] + v[2]) + m * g
    fz = max(fz, 0.1 * m * g)
    outputs[FORCE], outputs[FORCE + 1], outputs[FORCE + 2] = fx, fy, fz
    h = math.hypot(fx, fy)
    hmax = fz * params[TAN_TILT]
    if h > hmax:
        fx, fy = fx * hmax / h, fy * hmax / h
    phi, theta, psi = meas[6], meas[7], meas[8]
    cf, sf, ct, st = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    tm = fx * (cf * cp * st + sf * sp) + fy * (cf * sp * st - sf * cp) + fz * (ct * cf)
    # Desired roll/pitch: body z along the force, with the desired yaw.
    norm = math.sqrt(fx * fx + fy * fy + fz * fz)
    zx, zy, zz = fx / norm, fy / norm, fz / norm
    cy, sy = math.cos(ref[9]), math.sin(ref[9])
    zx, zy = cy * zx + sy * zy, -sy * zx + cy * zy
    phi_c = math.atan2(-zy, math.hypot(zx, zz))
    theta_c = math.atan2(zx, zz)
    g1 = filter_state[2, 0] + v[3]
    g2 = filter_state[2, 1] + v[4]
    g3 = filter_state[2, 2] + v[5]
    wp, wq, wr = meas[9], meas[10], meas[11]
    phid, thd = outputs[GDOT], outputs[GDOT + 1]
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
    ixx, iyy, izz, ixz = params[IXX], params[IYY], params[IZZ], params[IXZ]
    jx, jy, jz = ixx * wp - ixz * wr, iyy * wq, -ixz * wp + izz * wr
    outputs[U] = tm
    outputs[U + 1] = ixx * a1 - ixz * a3 + (wq * jz - wr * jy)
    outputs[U + 2] = iyy * a2 + (wr * jx - wp * jz)
    outputs[U + 3] = -ixz * a1 + izz * a3 + (wp * jy - wq * jx)
    # Advance the filter towards the new command (yaw unwrapped next to the filter's value).
    outputs[CMD] = phi_c
    outputs[CMD + 1] = theta_c
    outputs[CMD + 2] = filter_state[0, 2] + wrap_angle(ref[9] - filter_state[0, 2])
    filter_advance(transition, input_gain, filter_state, outputs[CMD:CMD + 3])


@njit(cache=True)
def _adaptation_frozen(params, outputs, ch):
    """Windup guard (off when the bound is 0): channel ``ch``'s weights are held while ``|S|``
    is beyond ``params[S_FREEZE + ch]``, the edge of the fuzzy system's domain (see
    :class:`~.sliding.AFSMC`)."""
    bound = params[S_FREEZE + ch]
    return bound > 0.0 and abs(outputs[S + ch]) > bound


@njit(cache=True)
def step(meas, ref, loops, params, filter_state, transition, input_gain, theta, f_hat, e_centers, e_inv, edot_centers, edot_inv, xi, outputs):
    """One tick: the loops flagged in ``loops`` (bits ADAPT, APPROX, CONTROL, RESTART) in the
    order adaptation, approximation, control, after computing the errors once.

    RESTART sets the command filter at rest on the measured attitude first. The adaptation
    params is ``theta <- Proj(theta - dt gain S xi)`` with the box projection ``|theta| <= theta_max``
    (ERRATA 6); the approximation is ``f_hat = theta^T xi`` per channel (3.40). Both only run
    when ``params[FUZZY]`` is 1 (AFSMC); the SMC's ``f_hat`` stays zero.

    Robust modifications of the adaptive law, each off at 0 (then the update is the paper's
    law above, operation for operation):

    * dead zone ``params[DEAD_ZONE + ch]``: no learning on a channel while ``|S| <=`` it (the
      noise band of S; Slotine and Li, Applied Nonlinear Control, 8.5 / Ioannou and Sun, 8.5);
    * sigma-modification ``params[SIGMA_MOD]`` = sigma: ``theta_dot = -gain S xi - sigma theta``
      (Ioannou and Kokotovic's leakage), so a weight that noise pushes away decays back with
      time constant 1/sigma; the leak runs whether or not the channel is in its dead zone."""
    if loops & RESTART:
        for j in range(3):
            filter_state[0, j] = meas[6 + j]
            filter_state[1, j] = 0.0
            filter_state[2, j] = 0.0
    errors(meas, ref, params, filter_state, outputs)
    fuzzy = params[FUZZY] != 0.0 and (loops & (ADAPT | APPROX)) != 0
    if fuzzy:
        fuzzy_basis(outputs[E:E + 6], outputs[ED:ED + 6], e_centers, e_inv, edot_centers, edot_inv, xi)
        rules = xi.shape[1]
        if loops & ADAPT:
            dt = params[DT_ADAPT]
            leak = params[SIGMA_MOD]
            for ch in range(6):
                if _adaptation_frozen(params, outputs, ch):
                    continue
                step_ch = dt * outputs[S + ch]
                gain, bound = params[GAIN + ch], params[THETA_MAX + ch]
                dead = params[DEAD_ZONE + ch]
                learn = not (dead > 0.0 and abs(outputs[S + ch]) <= dead)  # robust: dead zone
                for r in range(rules):
                    w = theta[ch, r]
                    if learn:
                        w = w - step_ch * gain * xi[ch, r]
                    if leak > 0.0:
                        w = w - dt * leak * theta[ch, r]  # robust: sigma-modification
                    theta[ch, r] = min(max(w, -bound), bound)
        if loops & APPROX:
            for ch in range(6):
                acc = 0.0
                for r in range(rules):
                    acc += theta[ch, r] * xi[ch, r]
                f_hat[ch] = acc
    if loops & CONTROL:
        control(meas, ref, params, filter_state, transition, input_gain, f_hat, outputs)
