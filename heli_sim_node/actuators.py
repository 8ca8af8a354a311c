"""The plant's actuators, compiled: transport delay, range, first-order servo with rate limit, flapping lag.

:class:`heli_common.scenario.Actuators` says what they are; this module is their one
implementation, integrated by :func:`heli_sim_node.dynamics.rk4_steps` in the same RK4 step as
the rigid body (the servo and flapping states are plant state). Per actuator ``i`` of
``Ua = [theta_m, theta_t, a_s, b_s]``::

    u_d(t)   = clamp(Ua_cmd(t - delay), range_i)                  transport delay, range
    x_i'     = clip((u_d - x_i) / tau_i, -rate_i, rate_i)         servo (tau_i = 0: x_i = u_d)
    a_f'     = (x_a_s - a_f) / tau_f - q                          tip-path plane, longitudinal
    b_f'     = (x_b_s - b_f) / tau_f - p                          tip-path plane, lateral
    applied  = [x_theta_m, x_theta_t, a_f, b_f]                   (tau_f = 0: a_f = x_a_s, b_f = x_b_s)

The tip-path plane lags the body's rate as well as its command: ``p, q`` are the body roll and
pitch rates (state[9], state[10]). This is the first-order flapping of ArduPilot's TradHeli SITL
(libraries/SITL/SIM_Helicopter.cpp, ``Helicopter::update_rotor_dynamics``):
``b1s' = -p - b1s / tau + (Lfa1s a1s + Lflt roll + Lflg pitch) / tau`` and
``a1s' = -q - a1s / tau + (Mfb1s b1s + Mflt roll + Mflg pitch) / tau``, in its body frame (x
forward, y right, z down), where a positive b1s gives a positive roll acceleration and a positive
a1s a positive pitch acceleration. In the paper's z-up body frame (x forward, y left) a positive
``b_s`` gives a positive L (eq 2.9: ``Tm hm sin(b_s) + Lb b_s``) and a positive ``a_s`` a positive
M (``Tm hm sin(a_s) + Ma a_s``), so the same physics -- the spinning disc keeps its orientation in
space while the body turns under it, so relative to the body it tilts against the body's rate --
reads ``b_f' = -p + ...`` and ``a_f' = -q + ...`` with the same signs. Held steady, the flap sits
``-tau_f q`` (``-tau_f p``) from its command: the rotor's roll and pitch rate damping,
``Ma tau_f`` and ``Lb tau_f`` (plus ``Tm hm tau_f``) N m per rad/s. The SITL's cross-coupling
terms (Lfa1s, Mfb1s) and its swashplate mixing gains (Lflt, Lflg, Mflt, Mflg) are identified for
its own airframe; here the command is the paper's flap angle itself (unit static gain, no
cross-coupling), which is the choice this model makes.

The delay is a whole number of physics steps (``round(delay_s physics_hz)``): the command held
over step ``j`` is the one that was held over step ``j - D``; before ``t = 0`` it is the trim.
The rate limit makes the right-hand side continuous but not smooth, so RK4 is fourth order away
from the corners of the clip and first order in the step that crosses one (the tests bound it).

Packed layouts (:func:`pack_actuators`):

``act`` (ACT_SIZE,)
    ``profile (0 ideal, 1 any other: the chain below), delay steps D, flapping tau s, tau (4) s, rate limit (4) /s
    (inf: none), range min (4), range max (4)``.
``act_state`` (6,)
    Servo outputs ``x`` (4) then the flapping ``a_f, b_f``, model units (rad).
``delay_buf`` (D + 1, 4)
    The commands of the last D + 1 physics steps, a ring indexed by the step index mod D + 1.
"""

from __future__ import annotations

import numpy as np
from numba import njit

PROFILE, DELAY_STEPS, FLAP_TAU, TAU, RATE, LO, HI = 0, 1, 2, 3, 7, 11, 15
ACT_SIZE = 19
ACT_STATE_SIZE = 6
IDEAL, SERVO = 0.0, 1.0


def pack_actuators(actuators, physics_hz: int) -> np.ndarray:
    """``act`` (ACT_SIZE,) for a :class:`heli_common.scenario.Actuators` at ``physics_hz``."""
    a = np.zeros(ACT_SIZE)
    a[PROFILE] = IDEAL if actuators.profile == "ideal" else SERVO
    a[DELAY_STEPS] = float(round(actuators.delay_s * physics_hz))
    a[FLAP_TAU] = actuators.flapping_tau_s
    a[TAU:TAU + 4] = actuators.tau_s
    a[RATE:RATE + 4] = actuators.rate_limit
    a[LO:LO + 4] = [lo for lo, _ in actuators.range]
    a[HI:HI + 4] = [hi for _, hi in actuators.range]
    return a


def ideal_arguments() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(act, act_state, delay_buf)`` for :func:`heli_sim_node.dynamics.rk4_steps` with ideal actuators."""
    return np.zeros(ACT_SIZE), np.zeros(ACT_STATE_SIZE), np.zeros((1, 4))


def initial_actuator_state(act: np.ndarray, trim: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(act_state (6,), delay_buf (D + 1, 4))`` at rest on ``trim`` (4,) clamped to the range:
    the servos sit at the trim and every command before ``t = 0`` was the trim."""
    held = np.minimum(np.maximum(trim, act[LO:LO + 4]), act[HI:HI + 4])
    state = np.concatenate([held, held[2:4]])
    buf = np.tile(np.asarray(trim, dtype=float), (int(act[DELAY_STEPS]) + 1, 1))
    return state, buf


@njit(cache=True)
def delayed_command(act, ua, delay_buf, step, u_d):
    """``u_d`` (4,) <- the range-clamped command that acts over physics step ``step`` (``ua`` (4,)
    is the command held now; ``delay_buf`` is read, not written)."""
    d = int(act[DELAY_STEPS])
    for i in range(4):
        v = ua[i] if d == 0 else delay_buf[(step + 1) % (d + 1), i]
        u_d[i] = min(max(v, act[LO + i]), act[HI + i])


@njit(cache=True)
def applied_into(act, xs, u_d, ua_applied):
    """``ua_applied`` (4,) <- what the rotor sees at actuator state ``xs`` (6,) with the delayed command ``u_d`` (4,)."""
    for i in range(4):
        ua_applied[i] = xs[i] if act[TAU + i] > 0.0 else u_d[i]
    if act[FLAP_TAU] > 0.0:
        ua_applied[2] = xs[4]
        ua_applied[3] = xs[5]


@njit(cache=True)
def actuator_derivative_into(act, xs, u_d, body, kd):
    """``kd`` (6,) <- d/dt of the actuator state ``xs`` (6,) driven by ``u_d`` (4,) on a body in
    state ``body`` (12,; its rates p, q drive the flapping) (zero for the algebraic ones)."""
    for i in range(4):
        tau = act[TAU + i]
        if tau > 0.0:
            v = (u_d[i] - xs[i]) / tau
            r = act[RATE + i]
            kd[i] = min(max(v, -r), r)
        else:
            kd[i] = 0.0
    tf = act[FLAP_TAU]
    if tf > 0.0:
        y2 = xs[2] if act[TAU + 2] > 0.0 else u_d[2]
        y3 = xs[3] if act[TAU + 3] > 0.0 else u_d[3]
        kd[4] = (y2 - xs[4]) / tf - body[10]
        kd[5] = (y3 - xs[5]) / tf - body[9]
    else:
        kd[4] = 0.0
        kd[5] = 0.0


@njit(cache=True)
def settle_algebraic(act, xs, u_d):
    """After a step: the states of the instantaneous actuators (tau 0) take their inputs, so that
    ``act_state`` always reads as the actuator positions."""
    for i in range(4):
        if not act[TAU + i] > 0.0:
            xs[i] = u_d[i]
    if not act[FLAP_TAU] > 0.0:
        xs[4] = xs[2]
        xs[5] = xs[3]


@njit(cache=True)
def applied_now(act, xs, delay_buf, ua, step, ua_applied):
    """``ua_applied`` (4,) <- the applied Ua at the start of physics step ``step`` with ``ua`` held
    (ideal profile: ``ua`` itself)."""
    if act[PROFILE] == IDEAL:
        for i in range(4):
            ua_applied[i] = ua[i]
        return
    u_d = np.empty(4)
    delayed_command(act, ua, delay_buf, step, u_d)
    applied_into(act, xs, u_d, ua_applied)
