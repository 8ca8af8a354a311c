"""The actuator compensation: the controller's predictor and rate-damping term, the inverter's lead."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from heli_common.params import NOMINAL
from heli_controller_node import predictor
from heli_inverter_node.inverter import ActuatorLimits, Inverter, forward, invert
from heli_inverter_node.lead import LeadConfig

HZ = 500
DT = 1.0 / HZ


NO_BIAS = np.zeros(6)


def _model_rhs(u, bias=NO_BIAS):
    out = np.empty(12)

    def rhs(_t, x):
        predictor._derivative(x, u, predictor.pack_predictor(0.05, HZ), bias, out)
        return out.copy()

    return rhs


def _state(rng):
    x = np.zeros(12)
    x[0:3] = rng.uniform(-2, 2, 3)
    x[3:6] = rng.uniform(-1, 1, 3)
    x[6:9] = rng.uniform(-0.3, 0.3, 3)
    x[9:12] = rng.uniform(-0.5, 0.5, 3)
    return x


def _commands(rng, n):
    u = np.zeros((n, 4))
    u[:, 0] = NOMINAL.m * NOMINAL.g * rng.uniform(0.8, 1.2, n)
    u[:, 1:] = rng.uniform(-0.5, 0.5, (n, 3))
    return u


@pytest.mark.parametrize("delay_s", [0.01, 0.05, 0.07])
def test_prediction_integrates_the_model_over_the_delay_with_the_commands_in_flight(delay_s):
    """The predicted state is the model's state a delay ahead under the last D commands, each held
    one period, oldest first: against scipy's RK45 at rtol 1e-10 the one RK4 step per 2 ms
    period leaves a local error of order (omega dt)^5 on rates of order 1 rad/s, so 1e-9 over
    the few tens of steps of a delay."""
    rng = np.random.default_rng(7)
    p = predictor.pack_predictor(delay_s, HZ)
    d = int(p[predictor.TICKS])
    assert d == round(delay_s * HZ)
    s = predictor.predictor_state(p)
    cmds = _commands(rng, d + 5)
    for u in cmds:
        predictor.remember(p, s, u)
    meas, ref = _state(rng), np.arange(10.0)
    s[predictor.MADE] = 0.0  # no earlier prediction to learn a bias from: the model alone
    out_x, out_r = np.empty(12), np.empty(10)
    predictor.predict(p, s, meas, ref, out_x, out_r)
    x = meas.copy()
    for u in cmds[-d:]:
        x = solve_ivp(_model_rhs(u), (0.0, DT), x, rtol=1e-10, atol=1e-12).y[:, -1]
    np.testing.assert_allclose(out_x, x, rtol=0, atol=1e-9)
    t = d * DT
    np.testing.assert_allclose(out_r[:3], ref[:3] + ref[3:6] * t + 0.5 * ref[6:9] * t * t, rtol=1e-15)
    np.testing.assert_allclose(out_r[3:6], ref[3:6] + ref[6:9] * t, rtol=1e-15)
    assert np.array_equal(out_r[6:], ref[6:])


def test_no_delay_passes_the_state_and_the_reference_through():
    p = predictor.pack_predictor(0.0, HZ)
    s = predictor.predictor_state(p)
    meas, ref = np.linspace(-1, 1, 12), np.linspace(2, 3, 10)
    out_x, out_r = np.empty(12), np.empty(10)
    predictor.predict(p, s, meas, ref, out_x, out_r)
    predictor.remember(p, s, np.ones(4))
    assert np.array_equal(out_x, meas) and np.array_equal(out_r, ref)


def test_bias_estimate_learns_a_constant_acceleration_the_model_lacks():
    """A plant that is the model plus a constant world acceleration and body angular acceleration
    (a trim bias), held near hover by a PD on the attitude: after 10 of the estimate's time
    constants (5 s) the bias is learned to e^-10 of its start, within what the rates' coupling
    (omega x J omega, small near hover) and the commands' noise move the fixed point (1e-3
    m/s^2, rad/s^2), and the prediction meets the plant's state a delay later to 1e-6 (RK4 against RK45
    and that residual); without the estimate it misses by about b T^2 / 2 in position."""
    bias = np.array([0.6, -0.4, 0.2, 0.5, -0.3, 0.1])
    delay = 0.05
    p = predictor.pack_predictor(delay, HZ)
    s = predictor.predictor_state(p)
    rng = np.random.default_rng(3)
    x = np.zeros(12)
    n = int(10 * predictor.BIAS_TAU_S * HZ)
    d = int(p[predictor.TICKS])
    states, predicted = [x.copy()], []
    out_x, out_r = np.empty(12), np.empty(10)
    inertia = np.array([NOMINAL.Ixx, NOMINAL.Iyy, NOMINAL.Izz])
    in_flight = [np.array([NOMINAL.m * NOMINAL.g, 0.0, 0.0, 0.0])] * d  # the plant acts on each command d periods late
    for k in range(n + d):
        predictor.predict(p, s, x, np.zeros(10), out_x, out_r)
        predicted.append(out_x.copy())
        u = np.concatenate([[NOMINAL.m * NOMINAL.g], inertia * (rng.normal(0, 0.02, 3) - 8.0 * x[9:12] - 16.0 * x[6:9])])
        predictor.remember(p, s, u)
        in_flight.append(u)
        if k == n - 1:
            learned = s[predictor.BIAS:predictor.BIAS + 6].copy()
        x = solve_ivp(_model_rhs(in_flight.pop(0), bias), (0.0, DT), x, rtol=1e-10, atol=1e-12).y[:, -1]
        states.append(x.copy())
    np.testing.assert_allclose(learned, bias, rtol=0, atol=1e-3)
    np.testing.assert_allclose(predicted[n], states[n + d], atol=1e-6)
    t = d * DT
    assert np.max(np.abs(bias[:3])) * t * t / 2 > 100 * 1e-6  # the estimate is what makes the prediction meet


def test_rate_damping_term_gives_back_the_torque_the_lagging_flap_takes():
    """Held steady, the flaps sit -tau_f q and -tau_f p from their commands (heli_sim_node/actuators.py);
    the torque the simplified model gives for those flaps is the law's U again, to rounding
    (QA is linear in [Tt, a_s, b_s] at fixed Tm; 1e-12 relative)."""
    tau_f = 0.068232
    p = predictor.pack_predictor(0.0, HZ, NOMINAL, tau_f)
    rng = np.random.default_rng(5)
    for _ in range(20):
        u = _commands(rng, 1)[0]
        x = _state(rng)
        cmd = u.copy()
        predictor.cancel_rate_damping(p, x, cmd)
        th_m, th_t, a_s, b_s = invert(cmd)
        achieved = forward((th_m, th_t, a_s - tau_f * x[10], b_s - tau_f * x[9]))
        np.testing.assert_allclose(achieved, u, rtol=1e-12, atol=1e-12)
    off = predictor.pack_predictor(0.0, HZ)
    cmd = u.copy()
    predictor.cancel_rate_damping(off, x, cmd)
    assert np.array_equal(cmd, u)


def _chain_response(lead: LeadConfig | None, tau_s: float, tau_f: float, target: float, seconds: float) -> np.ndarray:
    """The modelled flap a_f of a_s (first-order servo then first-order flap, no rate limit, no
    delay) driven by the inverter's commands for a constant a* = target, integrated at 0.1 ms
    between 2 ms commands; the inverter starts at rest on a* = 0."""
    inv = Inverter(NOMINAL, ActuatorLimits(), lead)
    u0 = np.array([NOMINAL.m * NOMINAL.g, 0.0, 0.0, 0.0])
    ua0, _ = inv.command(u0, 0)
    base = ua0.copy()
    xs, af, fine = base[2], base[2], 20
    out = []
    # U for a* = base + target on a_s: invert the forward map of the shifted positions.
    u_target = np.array(forward((base[0], base[1], base[2] + target, base[3])))
    for k in range(1, int(seconds * HZ)):
        ua, _ = inv.command(u_target, k * 2_000_000)
        for _ in range(fine):
            h = DT / fine
            xs += h * (ua[2] - xs) / tau_s
            af += h * (xs - af) / tau_f
        out.append(af - base[2])
    return np.array(out)


def _t63_continuous(rhs, target: float) -> float:
    sol = solve_ivp(rhs, (0.0, 1.0), [0.0, 0.0], rtol=1e-10, atol=1e-12, dense_output=True, events=lambda t, y: y[1] - 0.632 * target)
    return float(sol.t_events[0][0])


def test_lead_makes_the_modelled_chain_follow_its_continuous_law():
    """A step of a*: without the lead the chain is two first-order lags in series; with it the
    servo follows ``x_s* = a_f + (a* - a_f) / f`` with ``f tau_s`` (the module's law in continuous
    time). The 2 ms commands reach 63 % within two command periods of the continuous law's time
    (the hold's half period and the first command's), and settle on a* (unit static gain)."""
    tau_s, tau_f, f, target = 0.02, 0.068232, 0.5, 0.01
    lead = LeadConfig(True, (tau_s,) * 4, (0.0,) * 4, tau_f, f)
    plain = _chain_response(None, tau_s, tau_f, target, 1.0)
    led = _chain_response(lead, tau_s, tau_f, target, 1.0)
    t63 = lambda r: (np.argmax(r >= 0.632 * target) + 1) * DT  # noqa: E731
    want_plain = _t63_continuous(lambda t, y: [(target - y[0]) / tau_s, (y[0] - y[1]) / tau_f], target)
    want_led = _t63_continuous(lambda t, y: [(y[1] + (target - y[1]) / f - y[0]) / (f * tau_s), (y[0] - y[1]) / tau_f], target)
    assert abs(t63(plain) - want_plain) <= 2 * DT
    assert abs(t63(led) - want_led) <= 2 * DT
    assert want_led < want_plain - 10 * DT  # the lead is faster by more than the tolerance: the test tells them apart
    np.testing.assert_allclose(led[-1], target, rtol=1e-3)
    np.testing.assert_allclose(plain[-1], target, rtol=1e-3)


def test_lead_off_is_the_inverse_itself_and_a_repeat_is_answered_the_same():
    u = np.array([NOMINAL.m * NOMINAL.g * 1.1, 0.2, -0.1, 0.05])
    plain = Inverter(NOMINAL, ActuatorLimits())
    assert np.array_equal(plain.command(u, 0)[0], plain(u)[0])
    led = Inverter(NOMINAL, ActuatorLimits(), LeadConfig(True, (0.02,) * 4, (0.0,) * 4, 0.068, 0.5))
    led.command(u * 0.9, 0)
    first = led.command(u, 2_000_000)[0].copy()
    again = led.command(u, 2_000_000)[0].copy()
    assert np.array_equal(first, again)


def test_lead_stays_in_the_range_and_says_when_it_clamps():
    limits = ActuatorLimits(a_s=(-0.02, 0.02), b_s=(-0.02, 0.02))
    led = Inverter(NOMINAL, limits, LeadConfig(True, (0.02,) * 4, (0.0,) * 4, 0.068, 0.5))
    u = np.array([NOMINAL.m * NOMINAL.g, 0.0, 0.0, 0.0])
    led.command(u, 0)
    u_big = np.array(forward((*invert(u)[:2], 0.019, 0.0)))  # a* inside the range; the lead's overshoot is not
    ua, mask = led.command(u_big, 2_000_000)
    assert ua[2] == 0.02 and mask & 0b0100
