"""Compiled arithmetic of the sliding-mode laws (SMC, AFSMC, ISMC): fuzzy basis, command filter, one tick.

:mod:`.sliding` holds the law objects (gains, retuning, reset); the arithmetic they run every
tick is here, in numba, written as scalar loops (no fast-math, so no reassociation or fused
multiply-add), ending in the nominal inversion of :mod:`.inversion`. Every engine and the node
call these same functions, so the offline engine and the ROS graph stay bit-identical to each other.

Numerics against a numpy formulation: ``math.exp`` is libm's, numpy's ``np.exp`` on an
AVX-512 machine is its own SIMD routine (they differ by 1 ulp in about 5 % of arguments), and
sums run left to right rather than numpy's pairwise order. Tests check the kernels against the
numpy formulas to a few ulps (``tests/test_controller_kernel.py``).

Layouts of :func:`step`'s law arrays (the protocol of :mod:`.law`; only :mod:`.sliding` packs them):

``params`` (:func:`params_size` (n),) with n fuzzy sets per input
    ``c (6), k (6), eta (6), boundary_layer, tan(tilt_max), m, g, Ixx, Iyy, Izz, Ixz,
    adaptation gain (6, sign included), theta_max (6), adaptation period s, fuzzy (0 or 1),
    sigma-modification 1/s, dead zone on |S| (6), adaptation freeze bound on |S| (6, 0 = none),
    c_i (6), integral (0 or 1), control period s, n, filter transition (3x3), filter input gain (3),
    error centres (6 x n), inverse error widths (6), error-rate centres (6 x n), inverse error-rate widths (6)``.
``state`` (:func:`state_size` (n),)
    ``filter (3x3: rows value, rate, acceleration; columns phi, theta, psi), integral of e (6),
    f_hat (6), theta (6 x n^2), xi (6 x n^2)``.
``outputs`` (OUTPUTS_SIZE,)
    The head of :mod:`.law` (``U (4), S (6), f_hat (6), demanded force (3)``), then ``e (6),
    e_dot (6), gamma_dot (3), attitude command (3), integral of e (6)``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from heli_controller_node.inversion import attitude_trig, body_acceleration_at, body_torques, euler_rates_at, thrust_and_attitude_at, wrap_angle
from heli_controller_node.law import ADAPT, APPROX, CONTROL, HEAD_SIZE, OUT_F_HAT, OUT_FORCE, OUT_S, OUT_U, RESTART

# Offsets into ``params``.
C, K, ETA, BL, TAN_TILT, MASS, GRAV, IXX, IYY, IZZ, IXZ, GAIN, THETA_MAX, DT_ADAPT, FUZZY, SIGMA_MOD, DEAD_ZONE, S_FREEZE = (
    0, 6, 12, 18, 19, 20, 21, 22, 23, 24, 25, 26, 32, 38, 39, 40, 41, 47)
C_I, INTEGRAL, DT_CONTROL, NSETS, TRANSITION, INPUT_GAIN, SETS = 53, 59, 60, 61, 62, 71, 74
# Offsets into ``state`` (theta and xi follow, their size set by n).
FILTER, Z, FHAT, THETA = 0, 9, 15, 21
# Offsets into ``outputs``, and the slices a caller reads.
U, S, F_HAT, FORCE = OUT_U.start, OUT_S.start, OUT_F_HAT.start, OUT_FORCE.start
E, ED, GDOT, CMD, ZOUT = HEAD_SIZE, HEAD_SIZE + 6, HEAD_SIZE + 12, HEAD_SIZE + 15, HEAD_SIZE + 18
OUTPUTS_SIZE = HEAD_SIZE + 24
OUT_E, OUT_E_DOT = slice(E, E + 6), slice(ED, ED + 6)
OUT_GAMMA_DOT, OUT_ATTITUDE_COMMAND, OUT_INTEGRAL = slice(GDOT, GDOT + 3), slice(CMD, CMD + 3), slice(ZOUT, ZOUT + 6)


def params_size(n: int) -> int:
    """Length of ``params`` with ``n`` fuzzy sets per input."""
    return SETS + 12 * n + 12


def state_size(n: int) -> int:
    """Length of ``state`` with ``n`` fuzzy sets per input (n^2 rules)."""
    return THETA + 12 * n * n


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
def filter_advance(params, transition_at, gain_at, x, x_at, channels, command, command_at):
    """One step of the command filter in place, ``x <- transition x + input_gain command``, on flat
    arrays (no reshape per tick): ``transition`` (3x3, row-major) at ``params[transition_at]``,
    ``input_gain`` (3,) at ``params[gain_at]``, the filter's state (3 x ``channels``, rows value,
    rate, acceleration) at ``x[x_at]``, the command (``channels``,) at ``command[command_at]``."""
    for j in range(channels):
        x0, x1, x2 = x[x_at + j], x[x_at + channels + j], x[x_at + 2 * channels + j]
        for i in range(3):
            x[x_at + channels * i + j] = (params[transition_at + 3 * i] * x0 + params[transition_at + 3 * i + 1] * x1
                                          + params[transition_at + 3 * i + 2] * x2 + params[gain_at + i] * command[command_at + j])


@njit(cache=True)
def filter_at_rest(x, meas):
    """The command filter's state (3, 3) at rest on the measured attitude (a law's first tick)."""
    for j in range(3):
        x[0, j] = meas[6 + j]
        x[1, j] = 0.0
        x[2, j] = 0.0


# What follows is the tick itself. It indexes ``params`` and ``state`` flat, at the offsets above,
# rather than through reshaped views (numba's reshape of a runtime shape calls a C helper, about
# 40 ns each: six per tick before; now three, on fuzzy ticks only, for fuzzy_basis), and the
# control loop's six demands are locals, not an array allocated per tick (about 40 ns). The
# attitude's sines and cosines are computed once per tick and shared by the inversion's ``*_at``
# functions (they were computed three times). None of it changes an operation or the order of
# a sum: the results are the same bits (the offline record before and after, every law).

@njit(cache=True)
def errors(meas, ref, params, state, outputs, cf, sf, ct, st):
    """Tracking errors ``e = x_d - x`` (3.31), ``e_dot``, surfaces ``S = e_dot + c e`` (3.32)
    (``+ c_i z`` with the integral ``z`` of e, for ISMC) and the measured Euler rates
    ``gamma_dot = H(gamma) omega``, into ``outputs``; ``cf, sf, ct, st`` the attitude's
    :func:`~.inversion.attitude_trig`. The filter (value, rate rows) and z are read from ``state``."""
    gd0, gd1, gd2 = euler_rates_at(meas, cf, sf, ct, st)
    outputs[GDOT], outputs[GDOT + 1], outputs[GDOT + 2] = gd0, gd1, gd2
    for i in range(3):
        outputs[E + i] = ref[i] - meas[i]
        outputs[ED + i] = ref[3 + i] - meas[3 + i]
        outputs[E + 3 + i] = state[FILTER + i] - meas[6 + i]
    outputs[E + 5] = wrap_angle(outputs[E + 5])
    outputs[ED + 3] = state[FILTER + 3] - gd0
    outputs[ED + 4] = state[FILTER + 4] - gd1
    outputs[ED + 5] = state[FILTER + 5] - gd2
    for i in range(6):
        outputs[S + i] = outputs[ED + i] + params[C + i] * outputs[E + i]
    if params[INTEGRAL] != 0.0:
        for i in range(6):
            outputs[S + i] = outputs[S + i] + params[C_I + i] * state[Z + i]


@njit(cache=True)
def _demand(params, state, outputs, i, bl, integral):
    """Channel ``i``'s demanded acceleration beside the reference's: ``c e_dot (+ c_i e) + k S + eta sw(S) - f_hat``."""
    s = outputs[S + i]
    if bl > 0.0:
        sw = min(max(s / bl, -1.0), 1.0)
    else:
        sw = 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)
    if integral:  # S_dot = -k S - eta sw(S) on S = e_dot + c e + c_i z
        return params[C + i] * outputs[ED + i] + params[C_I + i] * outputs[E + i] + params[K + i] * s + params[ETA + i] * sw - state[FHAT + i]
    return params[C + i] * outputs[ED + i] + params[K + i] * s + params[ETA + i] * sw - state[FHAT + i]


@njit(cache=True)
def control(meas, ref, params, state, outputs, cf, sf, ct, st):
    """Control loop: ``U`` from the errors in ``outputs`` and ``f_hat`` (in ``state``), then advance the filter.

    Position loop -> tilt-limited desired force -> ``Tm`` and the desired roll and pitch;
    attitude loop -> ``omega_dot = H^-1 (gamma_dd_cmd - H_dot omega)`` ->
    ``Q = J omega_dot + omega x J omega`` (:mod:`.inversion`, see :mod:`.sliding`)."""
    bl = params[BL]
    integral = params[INTEGRAL] != 0.0
    v0 = _demand(params, state, outputs, 0, bl, integral)
    v1 = _demand(params, state, outputs, 1, bl, integral)
    v2 = _demand(params, state, outputs, 2, bl, integral)
    v3 = _demand(params, state, outputs, 3, bl, integral)
    v4 = _demand(params, state, outputs, 4, bl, integral)
    v5 = _demand(params, state, outputs, 5, bl, integral)
    tm, phi_c, theta_c, limited, floored = thrust_and_attitude_at(meas, cf, sf, ct, st, ref[9], ref[6] + v0, ref[7] + v1, ref[8] + v2,
                                                                  params[MASS], params[GRAV], params[TAN_TILT], outputs)
    a1, a2, a3 = body_acceleration_at(meas, cf, sf, ct, st, outputs[GDOT], outputs[GDOT + 1],
                                      state[FILTER + 6] + v3, state[FILTER + 7] + v4, state[FILTER + 8] + v5)
    q1, q2, q3 = body_torques(meas, a1, a2, a3, params[IXX], params[IYY], params[IZZ], params[IXZ])
    outputs[U] = tm
    outputs[U + 1] = q1
    outputs[U + 2] = q2
    outputs[U + 3] = q3
    # Advance the filter towards the new command (yaw unwrapped next to the filter's value).
    outputs[CMD] = phi_c
    outputs[CMD + 1] = theta_c
    outputs[CMD + 2] = state[FILTER + 2] + wrap_angle(ref[9] - state[FILTER + 2])
    filter_advance(params, TRANSITION, INPUT_GAIN, state, FILTER, 3, outputs, CMD)
    return limited, floored


@njit(cache=True)
def _adaptation_frozen(params, outputs, ch):
    """Windup guard (off when the bound is 0): channel ``ch``'s weights are held while ``|S|``
    is beyond ``params[S_FREEZE + ch]``, the edge of the fuzzy system's domain (see
    :class:`~.afsmc.AFSMC`)."""
    bound = params[S_FREEZE + ch]
    return bound > 0.0 and abs(outputs[S + ch]) > bound


@njit(cache=True)
def step(meas, ref, loops, params, state, outputs):
    """One tick (the step of :mod:`.law`): the loops flagged in ``loops`` (bits ADAPT, APPROX,
    CONTROL, RESTART) in the order adaptation, approximation, control, after computing the errors once.

    RESTART sets the command filter at rest on the measured attitude first (and, for ISMC, the
    integral so that ``S(0) = 0``: ``z = -(e_dot + c e) / c_i``). The adaptation
    is ``theta <- Proj(theta - dt gain S xi)`` with the box projection ``|theta| <= theta_max``
    (ERRATA 6); the approximation is ``f_hat = theta^T xi`` per channel (3.40). Both only run
    when ``params[FUZZY]`` is 1 (AFSMC); otherwise ``f_hat`` stays zero. With ``params[INTEGRAL]``
    1 (ISMC) the integral of e advances by one control period after the control loop, except on
    x, y while the tilt limit cuts the desired force and e points along it, and on z while it is at its floor and e < 0 (anti-windup by clamping).

    Robust modifications of the adaptive law, each off at 0 (then the update is the paper's
    law above, operation for operation):

    * dead zone ``params[DEAD_ZONE + ch]``: no learning on a channel while ``|S| <=`` it (the
      noise band of S; Slotine and Li, Applied Nonlinear Control, 8.5 / Ioannou and Sun, 8.5);
    * sigma-modification ``params[SIGMA_MOD]`` = sigma: ``theta_dot = -gain S xi - sigma theta``
      (Ioannou and Kokotovic's leakage), so a weight that noise pushes away decays back with
      time constant 1/sigma; the leak runs whether or not the channel is in its dead zone."""
    n = int(params[NSETS])
    rules = n * n
    theta0 = THETA
    xi0 = THETA + 6 * rules
    cf, sf, ct, st = attitude_trig(meas)
    if loops & RESTART:
        filter_at_rest(state[FILTER:FILTER + 9].reshape(3, 3), meas)  # a restart only: the reshape is not per tick
        for i in range(6):
            state[Z + i] = 0.0
    errors(meas, ref, params, state, outputs, cf, sf, ct, st)
    if (loops & RESTART) and params[INTEGRAL] != 0.0:
        for i in range(6):
            if params[C_I + i] > 0.0:
                state[Z + i] = -outputs[S + i] / params[C_I + i]
        errors(meas, ref, params, state, outputs, cf, sf, ct, st)
    fuzzy = params[FUZZY] != 0.0 and (loops & (ADAPT | APPROX)) != 0
    if fuzzy:
        fuzzy_basis(outputs[E:E + 6], outputs[ED:ED + 6], params[SETS:SETS + 6 * n].reshape(6, n), params[SETS + 6 * n:SETS + 6 * n + 6],
                    params[SETS + 6 * n + 6:SETS + 12 * n + 6].reshape(6, n), params[SETS + 12 * n + 6:SETS + 12 * n + 12],
                    state[xi0:xi0 + 6 * rules].reshape(6, rules))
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
                t_row, x_row = theta0 + ch * rules, xi0 + ch * rules
                for r in range(rules):
                    w = state[t_row + r]
                    if learn:
                        w = w - step_ch * gain * state[x_row + r]
                    if leak > 0.0:
                        w = w - dt * leak * state[t_row + r]  # robust: sigma-modification
                    state[t_row + r] = min(max(w, -bound), bound)
        if loops & APPROX:
            # The six channels' sums side by side, each still left to right over its rules (the
            # same bits as one channel after the other, without waiting on one chain of additions).
            a0 = a1 = a2 = a3 = a4 = a5 = 0.0
            for r in range(rules):
                t, x = theta0 + r, xi0 + r
                a0 += state[t] * state[x]
                a1 += state[t + rules] * state[x + rules]
                a2 += state[t + 2 * rules] * state[x + 2 * rules]
                a3 += state[t + 3 * rules] * state[x + 3 * rules]
                a4 += state[t + 4 * rules] * state[x + 4 * rules]
                a5 += state[t + 5 * rules] * state[x + 5 * rules]
            state[FHAT], state[FHAT + 1], state[FHAT + 2] = a0, a1, a2
            state[FHAT + 3], state[FHAT + 4], state[FHAT + 5] = a3, a4, a5
    if loops & CONTROL:
        limited, floored = control(meas, ref, params, state, outputs, cf, sf, ct, st)
        if params[INTEGRAL] != 0.0:
            dt = params[DT_CONTROL]
            for i in range(6):
                # Anti-windup by clamping: no integration that pushes the demanded force further
                # into the tilt limit (x, y: e along the demanded force) or the floor (z: e < 0).
                # Integration that leads back out goes on: the switching term keeps the limiter
                # engaged on most ticks, and a frozen integral would hold the surface's start,
                # z(0), as if the initial error were the target.
                if (i < 2 and limited and outputs[E + i] * outputs[FORCE + i] > 0.0) or (i == 2 and floored and outputs[E + 2] < 0.0):
                    continue
                state[Z + i] = state[Z + i] + dt * outputs[E + i]
    for i in range(6):
        outputs[F_HAT + i] = state[FHAT + i]
        outputs[ZOUT + i] = state[Z + i]
