"""Actuator compensation in the controller: a predictor over the transport delay, the rotor's rate damping.

A command sent at tick k reaches the rotor ``delay`` later (the actuator profile's transport
delay), so the state it acts on is the state at ``t_k + delay``, which the commands already in
flight decide. The predictor integrates the controller's own simplified model from the measured
state over the delay with those commands (the node's own history of ``U``), and the law runs
on the predicted state against the reference extrapolated by the delay. It reads nothing of
the plant but the measured state: its model is the nominal one every law inverts
(:mod:`.inversion`: Table 2's mass and inertia, the thrust along body z)::

    P'     = V
    V'     = (Tm / m) R(gamma) e3 - g e3 + b_V                world frame, z up
    gamma' = H(gamma) omega                                   ZYX Euler angles
    omega' = J^-1 (Q - omega x J omega) + b_omega             body rates

one RK4 step per control period, ``U`` held over it (the zero-order hold of the command), for
``D = round(delay_s control_hz)`` periods: the commands of ticks ``k - D .. k - 1``, oldest
first. The reference is extrapolated on its own derivatives: ``P_d + V_d T + A_d T^2 / 2``,
``V_d + A_d T``, ``A_d``, yaw held (``T = D / control_hz``).

``b = [b_V, b_omega]`` is the model's bias, learned from the predictor's own misses: each tick
compares the velocity and body rates predicted ``D`` periods ago for now with the measured ones;
a constant acceleration the model lacks misses by ``b T``, so ``b <- b + (dt / BIAS_TAU_S) miss / T``.
Without it a bias (the full plant trims at a roll the nominal model does not; the fuzzy term or
an integrator carries the force that holds it) makes the predicted velocity wrong by ``b T``,
which the position loop turns into a standing error of ``b T / c`` (20 mm for 0.6 m/s^2, 50 ms
and c = 1.5 /s).

The prediction is exact for the nominal model plus a constant bias under a pure delay of whole
control periods; the plant's other mismatch, the wind over the delay and the servo and flapping
lags (the inverter's lead, :mod:`heli_inverter_node.lead`, takes those) are what it leaves.

The rate damping (:func:`cancel_rate_damping`, ``compensation.flapping_tau_s``): the
tip-path plane lags the body rate, and the torque that takes away is added to the command, at
the rates of the predicted state (when the command acts). With ``delay_s`` and
``flapping_tau_s`` 0 (the paper) the law reads the measured state and the reference unchanged
and its ``U`` goes out as it is.

Packed layouts (:func:`pack_predictor`):

``params`` (PARAMS_SIZE,)
    ``D (control periods), control period s, m, g, Ixx, Iyy, Izz, Ixz, flapping tau s, hm, lm,
    Lb, Ma, Cqm, Dqm, bias gain dt / BIAS_TAU_S``.
``state`` (HISTORY + 10 D,)
    ``head`` (the ring index of the oldest slot), the number of predictions made, the bias (6),
    then D slots of ``U (4)`` sent and the velocity (3) and body rates (3) predicted at that tick.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from heli_common.params import NOMINAL, HeliParams
from heli_common.rotor import rotor_torque
from heli_common.signals import REFERENCE_SIZE, STATE_SIZE

TICKS, DT, MASS, GRAV, IXX, IYY, IZZ, IXZ, FLAP_TAU, HM, LM, LB, MA, CQM, DQM, BIAS_GAIN = range(16)
PARAMS_SIZE = 16
HEAD, MADE, BIAS, HISTORY = 0, 1, 2, 8
BIAS_TAU_S = 0.5
"""Time constant of the acceleration-bias estimate, s: ten delays of ArduPilot's 50 ms, slow
against the loop it corrects (the estimate acts on the prediction one delay later, so its loop
gain per delay, delay / BIAS_TAU_S, stays 0.1), fast against the flight's 120 s."""


def delay_ticks(delay_s: float, control_hz: int) -> int:
    """The delay in whole control periods that the predictor looks ahead over."""
    return int(round(delay_s * control_hz))


def pack_predictor(delay_s: float, control_hz: int, params: HeliParams = NOMINAL, flapping_tau_s: float = 0.0) -> np.ndarray:
    """``params`` (PARAMS_SIZE,) of a predictor over ``delay_s`` at ``control_hz`` on the model
    ``params``, with the rotor's rate damping of a flapping lag ``flapping_tau_s`` (0: none)."""
    p = params
    return np.array([delay_ticks(delay_s, control_hz), 1.0 / control_hz, p.m, p.g, p.Ixx, p.Iyy, p.Izz, p.Ixz,
                     flapping_tau_s, p.hm, p.lm, p.Lb, p.Ma, p.Cqm, p.Dqm, 1.0 / (control_hz * BIAS_TAU_S)], dtype=float)


def predictor_state(params: np.ndarray, hover: HeliParams = NOMINAL) -> np.ndarray:
    """``state`` at rest: every command in flight the nominal hover ``U = [m g, 0, 0, 0]`` (what
    the plant was held on before ``t = 0``, in the controller's model), no bias, no prediction made."""
    d = int(params[TICKS])
    state = np.zeros(HISTORY + 10 * d)
    state[HISTORY:HISTORY + 10 * d:10] = hover.m * hover.g
    return state


@njit(cache=True)
def _derivative(x, u, p, bias, dx):
    """``dx`` (12,) <- the simplified model's derivative at state ``x`` (12,) under ``u`` (4,),
    plus the estimated accelerations ``bias`` (6,: world linear, body angular)."""
    phi, theta, psi = x[6], x[7], x[8]
    cf, sf, ct, st = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    a = u[0] / p[MASS]
    dx[0], dx[1], dx[2] = x[3], x[4], x[5]
    dx[3] = a * (cf * cp * st + sf * sp) + bias[0]
    dx[4] = a * (cf * sp * st - sf * cp) + bias[1]
    dx[5] = a * (ct * cf) - p[GRAV] + bias[2]
    wp, wq, wr = x[9], x[10], x[11]
    dx[6] = wp + (st * sf / ct) * wq + (st * cf / ct) * wr
    dx[7] = cf * wq - sf * wr
    dx[8] = (sf / ct) * wq + (cf / ct) * wr
    ixx, iyy, izz, ixz = p[IXX], p[IYY], p[IZZ], p[IXZ]
    jx, jy, jz = ixx * wp - ixz * wr, iyy * wq, -ixz * wp + izz * wr
    # J omega_dot = Q - omega x J omega, J = [[Ixx, 0, -Ixz], [0, Iyy, 0], [-Ixz, 0, Izz]].
    b1 = u[1] - (wq * jz - wr * jy)
    b2 = u[2] - (wr * jx - wp * jz)
    b3 = u[3] - (wp * jy - wq * jx)
    det = ixx * izz - ixz * ixz
    dx[9] = (izz * b1 + ixz * b3) / det + bias[3]
    dx[10] = b2 / iyy + bias[4]
    dx[11] = (ixz * b1 + ixx * b3) / det + bias[5]


@njit(cache=True)
def predict(params, state, meas, ref, meas_out, ref_out):
    """``meas_out`` (12,), ``ref_out`` (10,) <- the state and the reference ``D`` periods ahead
    of ``meas`` (12,), ``ref`` (10,) under the commands in ``state`` (the module's layouts); the
    bias estimate first takes in how far the prediction made ``D`` periods ago missed ``meas``."""
    d = int(params[TICKS])
    for i in range(STATE_SIZE):
        meas_out[i] = meas[i]
    for i in range(REFERENCE_SIZE):
        ref_out[i] = ref[i]
    if d == 0:
        return
    h = params[DT]
    t = d * h
    head = int(state[HEAD])
    slot = HISTORY + 10 * head
    if state[MADE] >= d:  # the prediction of this instant, made d periods ago, against what came
        for i in range(3):
            state[BIAS + i] += params[BIAS_GAIN] * (meas[3 + i] - state[slot + 4 + i]) / t
            state[BIAS + 3 + i] += params[BIAS_GAIN] * (meas[9 + i] - state[slot + 7 + i]) / t
    k1, k2, k3, k4, tmp, u = np.empty(12), np.empty(12), np.empty(12), np.empty(12), np.empty(12), np.empty(4)
    bias = state[BIAS:BIAS + 6]
    for j in range(d):
        row = HISTORY + 10 * ((head + j) % d)
        for i in range(4):
            u[i] = state[row + i]
        _derivative(meas_out, u, params, bias, k1)
        for i in range(12):
            tmp[i] = meas_out[i] + 0.5 * h * k1[i]
        _derivative(tmp, u, params, bias, k2)
        for i in range(12):
            tmp[i] = meas_out[i] + 0.5 * h * k2[i]
        _derivative(tmp, u, params, bias, k3)
        for i in range(12):
            tmp[i] = meas_out[i] + h * k3[i]
        _derivative(tmp, u, params, bias, k4)
        for i in range(12):
            meas_out[i] = meas_out[i] + (h / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    for i in range(3):  # this prediction, to be checked d periods from now (the slot's command is read)
        state[slot + 4 + i] = meas_out[3 + i]
        state[slot + 7 + i] = meas_out[9 + i]
    state[MADE] += 1.0
    for i in range(3):
        ref_out[i] = ref[i] + ref[3 + i] * t + 0.5 * ref[6 + i] * t * t
        ref_out[3 + i] = ref[3 + i] + ref[6 + i] * t


@njit(cache=True)
def cancel_rate_damping(params, x, u):
    """``u`` (4,) <- ``U`` with the torques the flapping's rate coupling takes away added back.

    The tip-path plane lags the body rate (:mod:`heli_sim_node.actuators`): held steady it sits
    ``-tau_f q`` (``-tau_f p``) from its command, so the rotor's moments of (2.11)-(2.14) lose
    ``dQ = QA [0, -tau_f q, -tau_f p]`` at the body rates ``x[9:12]`` (the state when the command
    acts: the predicted one): ``dQ1 = Qm da + (Tm hm + Lb) db``, ``dQ2 = (Tm hm + Ma) da - Qm db``,
    ``dQ3 = -Tm lm db`` with ``da = -tau_f q``, ``db = -tau_f p``. Subtracting ``dQ`` from the
    command gives back the torque the law asked for, in steady flapping, on the nominal model."""
    tf = params[FLAP_TAU]
    if tf == 0.0:
        return
    tm = u[0]
    qm = rotor_torque(params[CQM], params[DQM], tm)
    da = -tf * x[10]
    db = -tf * x[9]
    u[1] = u[1] - (qm * da + (tm * params[HM] + params[LB]) * db)
    u[2] = u[2] - ((tm * params[HM] + params[MA]) * da - qm * db)
    u[3] = u[3] - (-tm * params[LM] * db)


@njit(cache=True)
def remember(params, state, u):
    """The command ``u`` (4,) sent now joins the ones in flight (the oldest leaves)."""
    d = int(params[TICKS])
    if d == 0:
        return
    head = int(state[HEAD])
    row = HISTORY + 10 * head
    for i in range(4):
        state[row + i] = u[i]
    state[HEAD] = float((head + 1) % d)
