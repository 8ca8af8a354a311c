"""Cascaded PID like ArduPilot's (AC_PosControl, AC_AttitudeControl_Heli): :class:`CascadedPID`.

The cascade, per tick (one loop: control)::

    position P           v_t = V_d + kp_pos (P_d - P)                       (velocity feed-forward)
    velocity PI          a = A_d + kp_vel (v_t - V) + i_vel                 (acceleration feed-forward)
                         -> the tilt-limited desired force, Tm and the desired roll and pitch
                            (the same nominal inversion as the sliding laws, :mod:`.inversion`)
    command filter       the desired attitude through the shared third-order filter (value, rate, acceleration)
    attitude angle P     gamma_dot_t = gamma_dot_filtered + kp_ang (gamma_filtered - gamma)   (rate feed-forward)
                         omega_t = H^-1 gamma_dot_t
    rate PI              omega_dot = omega_dot_ff + kp_rate (omega_t - omega) + i_rate,
                         omega_dot_ff = H^-1 (gamma_dd_filtered - H_dot omega)
                         -> Q = J omega_dot + omega x J omega

ArduPilot's velocity and rate PIDs have a D term; here it is 0: the nominal inversion makes each
loop's plant an integrator (m V_dot = F, J omega_dot = Q - omega x J omega), which a PI closes
with the loop's bandwidth as its P gain, and the feed-forwards carry the derivatives.
Anti-windup on every integrator: each is clamped to its ``imax``; the horizontal velocity
integrators hold while the tilt limit cuts the force, the vertical one while the force is at its
floor (ArduPilot's limit flags). The gains follow the rule in the parameter file (section ``pid``).
The integrators start at 0; S and f_hat (the head of :mod:`.law`) stay 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from heli_controller_node.command_filter import CommandFilter
from heli_controller_node.config import vector_spec
from heli_controller_node.inversion import (
    attitude_trig,
    body_acceleration_at,
    body_rates_from_euler_at,
    body_torques,
    euler_rates_at,
    thrust_and_attitude_at,
    wrap_angle,
)
from heli_controller_node.kernel import filter_advance, filter_at_rest
from heli_controller_node.law import CONTROL, HEAD_SIZE, RESTART, ControlLaw

# Offsets into ``params``.
KP_POS, KP_VEL, KI_VEL, IMAX_VEL, KP_ANG, KP_RATE, KI_RATE, IMAX_RATE = 0, 3, 6, 9, 12, 15, 18, 21
TAN_TILT, MASS, GRAV, IXX, IYY, IZZ, IXZ, DT, TRANSITION, INPUT_GAIN = 24, 25, 26, 27, 28, 29, 30, 31, 32, 41
PARAMS_SIZE = 44
# Offsets into ``state``.
FILTER, I_VEL, I_RATE = 0, 9, 12
STATE_SIZE = 15
# The law's own outputs after the head.
OUT_I_VEL, OUT_I_RATE = slice(HEAD_SIZE, HEAD_SIZE + 3), slice(HEAD_SIZE + 3, HEAD_SIZE + 6)
OUT_ATTITUDE_COMMAND, OUT_RATE_TARGET = slice(HEAD_SIZE + 6, HEAD_SIZE + 9), slice(HEAD_SIZE + 9, HEAD_SIZE + 12)
OUTPUTS_SIZE = HEAD_SIZE + 12


@njit(cache=True)
def _clamp(x, bound):
    return min(max(x, -bound), bound)


@njit(cache=True)
def step(meas, ref, loops, params, state, outputs):
    """One tick of the cascade (module doc); the step of :mod:`.law`."""
    filt = state[FILTER:FILTER + 9].reshape(3, 3)
    if loops & RESTART:
        filter_at_rest(filt, meas)
        for i in range(6):
            state[I_VEL + i] = 0.0
    if not loops & CONTROL:
        return
    dt = params[DT]
    a = np.empty(3)
    ev = np.empty(3)
    for i in range(3):
        v_target = ref[3 + i] + params[KP_POS + i] * (ref[i] - meas[i])
        ev[i] = v_target - meas[3 + i]
        a[i] = ref[6 + i] + params[KP_VEL + i] * ev[i] + state[I_VEL + i]
    cf, sf, ct, st = attitude_trig(meas)  # once per tick, for every step of the inversion below
    tm, phi_c, theta_c, limited, floored = thrust_and_attitude_at(meas, cf, sf, ct, st, ref[9], a[0], a[1], a[2], params[MASS], params[GRAV],
                                                                  params[TAN_TILT], outputs)
    for i in range(3):
        hold = limited if i < 2 else floored  # anti-windup: no integration into a saturated force
        if not hold:
            state[I_VEL + i] = _clamp(state[I_VEL + i] + params[KI_VEL + i] * dt * ev[i], params[IMAX_VEL + i])
    gd0, gd1, gd2 = euler_rates_at(meas, cf, sf, ct, st)
    e_yaw = wrap_angle(filt[0, 2] - meas[8])
    t0 = filt[1, 0] + params[KP_ANG] * (filt[0, 0] - meas[6])
    t1 = filt[1, 1] + params[KP_ANG + 1] * (filt[0, 1] - meas[7])
    t2 = filt[1, 2] + params[KP_ANG + 2] * e_yaw
    w0, w1, w2 = body_rates_from_euler_at(cf, sf, ct, st, t0, t1, t2)
    f0, f1, f2 = body_acceleration_at(meas, cf, sf, ct, st, gd0, gd1, filt[2, 0], filt[2, 1], filt[2, 2])
    er0, er1, er2 = w0 - meas[9], w1 - meas[10], w2 - meas[11]
    a1 = f0 + params[KP_RATE] * er0 + state[I_RATE]
    a2 = f1 + params[KP_RATE + 1] * er1 + state[I_RATE + 1]
    a3 = f2 + params[KP_RATE + 2] * er2 + state[I_RATE + 2]
    q1, q2, q3 = body_torques(meas, a1, a2, a3, params[IXX], params[IYY], params[IZZ], params[IXZ])
    state[I_RATE] = _clamp(state[I_RATE] + params[KI_RATE] * dt * er0, params[IMAX_RATE])
    state[I_RATE + 1] = _clamp(state[I_RATE + 1] + params[KI_RATE + 1] * dt * er1, params[IMAX_RATE + 1])
    state[I_RATE + 2] = _clamp(state[I_RATE + 2] + params[KI_RATE + 2] * dt * er2, params[IMAX_RATE + 2])
    outputs[0], outputs[1], outputs[2], outputs[3] = tm, q1, q2, q3
    for i in range(3):
        outputs[OUT_I_VEL.start + i] = state[I_VEL + i]
        outputs[OUT_I_RATE.start + i] = state[I_RATE + i]
    outputs[OUT_RATE_TARGET.start], outputs[OUT_RATE_TARGET.start + 1], outputs[OUT_RATE_TARGET.start + 2] = w0, w1, w2
    cmd = outputs[OUT_ATTITUDE_COMMAND]
    cmd[0] = phi_c
    cmd[1] = theta_c
    cmd[2] = filt[0, 2] + wrap_angle(ref[9] - filt[0, 2])  # yaw unwrapped next to the filter's value
    filter_advance(params, TRANSITION, INPUT_GAIN, state, FILTER, 3, outputs, OUT_ATTITUDE_COMMAND.start)


@dataclass(frozen=True)
class PidGains:
    """The cascade's gains (3,) per axis or per Euler angle (section ``pid`` of the parameter file)."""

    kp_position: np.ndarray  # 1/s
    kp_velocity: np.ndarray  # 1/s
    ki_velocity: np.ndarray  # 1/s^2
    imax_velocity: np.ndarray  # m/s^2
    kp_angle: np.ndarray  # 1/s
    kp_rate: np.ndarray  # 1/s
    ki_rate: np.ndarray  # 1/s^2
    imax_rate: np.ndarray  # rad/s^2


_FIELDS = (("kp_position", [1.5, 1.5, 1.5], "Position P: velocity target per m of error, 1/s"),
           ("kp_velocity", [4.5, 4.5, 4.5], "Velocity P: acceleration per m/s of error, 1/s"),
           ("ki_velocity", [2.025, 2.025, 2.025], "Velocity I, 1/s^2"),
           ("imax_velocity", [3.43, 3.43, 1.96], "Velocity integrator bound (anti-windup), m/s^2"),
           ("kp_angle", [15.0, 15.0, 10.0], "Attitude angle P: Euler-rate target per rad of error, 1/s"),
           ("kp_rate", [45.0, 45.0, 30.0], "Rate P: angular acceleration per rad/s of error, 1/s"),
           ("ki_rate", [202.5, 202.5, 90.0], "Rate I, 1/s^2"),
           ("imax_rate", [45.0, 45.0, 30.0], "Rate integrator bound (anti-windup), rad/s^2"))


class CascadedPID(ControlLaw):
    """Cascaded PID with feed-forward, ArduPilot-like (module doc)."""

    name = "pid"
    SPECS = tuple(vector_spec(f"pid.{n}", d, desc) for n, d, desc in _FIELDS)
    DIAGNOSTICS = {"i_velocity": OUT_I_VEL, "i_rate": OUT_I_RATE, "attitude_command": OUT_ATTITUDE_COMMAND, "rate_target": OUT_RATE_TARGET}
    kernel = step

    @classmethod
    def parse(cls, values) -> PidGains:
        return PidGains(**{n: np.asarray(values[f"pid.{n}"], dtype=float) for n, _, _ in _FIELDS})

    def setup(self, config) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        g: PidGains = config.sections[self.name]
        law = np.zeros(PARAMS_SIZE)
        for off, gains in ((KP_POS, g.kp_position), (KP_VEL, g.kp_velocity), (KI_VEL, g.ki_velocity), (IMAX_VEL, g.imax_velocity),
                           (KP_ANG, g.kp_angle), (KP_RATE, g.kp_rate), (KI_RATE, g.ki_rate), (IMAX_RATE, g.imax_rate)):
            law[off:off + 3] = gains
        p = self.params
        law[TAN_TILT] = math.tan(math.radians(config.tilt_max_deg))
        law[MASS], law[GRAV], law[IXX], law[IYY], law[IZZ], law[IXZ] = p.m, p.g, p.Ixx, p.Iyy, p.Izz, p.Ixz
        law[DT] = 1.0 / config.rates.control_hz
        f = CommandFilter(config.filter_omega, law[DT], 3)
        law[TRANSITION:TRANSITION + 9] = f.transition.ravel()
        law[INPUT_GAIN:INPUT_GAIN + 3] = f.input_gain
        return law, np.zeros(STATE_SIZE), np.zeros(OUTPUTS_SIZE)
