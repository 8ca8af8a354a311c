"""The plant's actuators: servo delay, first-order lag, rate limit, range and flapping lag.

Responses are checked against their closed forms. RK4 on a linear lag x' = (u - x)/tau
multiplies the error by the step's amplification, which differs from exp(-h/tau) by at most
(h/tau)^5 / 120 of the remaining distance: with h = 1 ms and tau >= 20 ms that is <= 3e-9 per
step, so 1e-7 of the step size after a few hundred steps. Where the rate limit's clip has a
corner, one step is first order: its error is at most rate * h * (h / tau).
"""

import math
from dataclasses import replace

import numpy as np
import pytest

from heli_afsmc.engines.offline import fly_scenario
from heli_common.paramspec import validate
from heli_common.scenario import (
    ARDUPILOT_SITL,
    DIGITAL_SERVO,
    SERVO_DEFAULTS,
    Actuators,
    Scenario,
    ScenarioError,
    scenario_from_dict,
    scenario_from_parameters,
    scenario_specs,
    scenario_to_parameters,
)
from heli_common.signals import ACTUATOR_NAMES
from heli_controller_node.config import ControllerConfig
from heli_sim_node.simulator import Simulator

H = 1e-3  # the physics step of the default rates, s
FREE = ((-math.inf, math.inf),) * 4


def _servo(**kw) -> Actuators:
    base = Actuators(profile="servo", delay_s=0.0, tau_s=(0.0,) * 4, rate_limit=(math.inf,) * 4, range=FREE, flapping_tau_s=0.0)
    return replace(base, **kw)


def _step_response(act: Actuators, delta, steps: int):
    """Actuator states (steps + 1, 6) after commanding trim + ``delta`` at t = 0, one physics step at a time."""
    sim = Simulator(Scenario(wind="none", actuators=act))
    sim.set_command(sim.trim + np.asarray(delta))
    xs = [sim.actuator_state.copy()]
    for _ in range(steps):
        sim.advance(1)
        xs.append(sim.actuator_state.copy())
    return sim.trim, np.array(xs), np.arange(steps + 1) * H


@pytest.mark.parametrize("tau", [0.02, 0.05, 0.2])
def test_servo_step_follows_the_first_order_response(tau):
    delta = np.array([0.1, -0.5, 0.05, -0.03])
    trim, xs, t = _step_response(_servo(tau_s=(tau,) * 4), delta, 300)
    want = trim + delta * (1.0 - np.exp(-t / tau))[:, None]
    np.testing.assert_allclose(xs[:, :4], want, rtol=0, atol=1e-7 * np.abs(delta).max())


@pytest.mark.parametrize("delay_s", [0.005, 0.05])
def test_delay_holds_the_old_command_then_lags(delay_s):
    tau, delta = 0.03, np.array([0.1, 0.4, -0.05, 0.05])
    trim, xs, t = _step_response(_servo(tau_s=(tau,) * 4, delay_s=delay_s), delta, 200)
    d = round(delay_s / H)
    np.testing.assert_array_equal(xs[: d + 1, :4], np.tile(trim, (d + 1, 1)))  # nothing moves before the delay
    tt = np.clip(t - d * H, 0.0, None)
    want = trim + delta * (1.0 - np.exp(-tt / tau))[:, None]
    np.testing.assert_allclose(xs[:, :4], want, rtol=0, atol=1e-7 * np.abs(delta).max())


@pytest.mark.parametrize("rate", [1.0, 4.0])
def test_rate_limit_ramps_then_lags(rate):
    tau, delta = 0.05, np.array([0.5, -2.0, 0.3, -0.3])
    trim, xs, t = _step_response(_servo(tau_s=(tau,) * 4, rate_limit=(rate,) * 4), delta, 1500)
    for i in range(4):
        # Ramp at the rate until the lag's own speed (remaining distance / tau) drops below it, then the exponential.
        t1 = (abs(delta[i]) - rate * tau) / rate
        sgn = math.copysign(1.0, delta[i])
        ramp = trim[i] + sgn * rate * t
        tail = trim[i] + delta[i] - sgn * rate * tau * np.exp(-(t - t1) / tau)
        want = np.where(t <= t1, ramp, tail)
        np.testing.assert_allclose(xs[:, i], want, rtol=0, atol=rate * H * H / tau + 1e-12, err_msg=f"actuator {i}")


def test_range_stops_the_servo_at_its_end():
    act = _servo(tau_s=(0.02,) * 4, range=((0.9, 0.95), (2.0, 3.0), (-0.1, 0.1), (-0.1, 0.1)))
    trim, xs, _ = _step_response(act, [1.0, 5.0, -1.0, 1.0], 500)
    np.testing.assert_allclose(xs[-1, :4], [0.95, 3.0, -0.1, 0.1], atol=1e-9)
    assert np.all(xs[:, 0] <= 0.95) and np.all(xs[:, 1] <= 3.0)


def _actuators_on_a_held_body(act: Actuators, command, body_rates, steps: int, start=None):
    """Actuator states (steps + 1, 6) of the compiled actuator model driven by ``command`` (4,)
    on a body held at the rates ``body_rates`` (p, q, r): the plant's own derivative
    (:func:`heli_sim_node.actuators.actuator_derivative_into`) in the plant's RK4 step, with the
    rigid body's motion taken out so that the responses have closed forms."""
    from heli_sim_node.actuators import actuator_derivative_into, pack_actuators

    a = pack_actuators(act, round(1 / H))
    body = np.zeros(12)
    body[9:12] = body_rates
    u = np.asarray(command, dtype=float)
    x = np.concatenate([u, u[2:4]]) if start is None else np.asarray(start, dtype=float).copy()
    out = [x.copy()]
    k1, k2, k3, k4 = (np.empty(6) for _ in range(4))
    for _ in range(steps):
        actuator_derivative_into(a, x, u, body, k1)
        actuator_derivative_into(a, x + 0.5 * H * k1, u, body, k2)
        actuator_derivative_into(a, x + 0.5 * H * k2, u, body, k3)
        actuator_derivative_into(a, x + H * k3, u, body, k4)
        x = x + H / 6.0 * (k1 + 2.0 * (k2 + k3) + k4)
        out.append(x.copy())
    return np.array(out), np.arange(steps + 1) * H


def test_flapping_follows_the_servo_as_a_second_order_cascade():
    t1, t2 = 0.02, 0.0682
    trim = np.array([0.93, 2.95, 0.01, -0.02])
    delta = np.array([0.0, 0.0, 0.05, -0.04])
    start = np.concatenate([trim, trim[2:4]])
    xs, t = _actuators_on_a_held_body(_servo(tau_s=(t1,) * 4, flapping_tau_s=t2), trim + delta, (0.0, 0.0, 0.0), 400, start)
    # Two first-order lags in series: 1 - (t1 e^{-t/t1} - t2 e^{-t/t2}) / (t1 - t2).
    shape = 1.0 - (t1 * np.exp(-t / t1) - t2 * np.exp(-t / t2)) / (t1 - t2)
    np.testing.assert_allclose(xs[:, 4:6], trim[2:4] + delta[2:4] * shape[:, None], rtol=0, atol=1e-7 * 0.05)


@pytest.mark.parametrize("tau_f", [0.0353, 0.0682])  # ArduPilot SITL's Blade 360 and conventional flapping tau
def test_flapping_step_has_the_flapping_time_constant(tau_f):
    trim = np.array([0.93, 2.95, 0.01, -0.02])
    delta = np.array([0.0, 0.0, 0.05, -0.04])
    start = np.concatenate([trim, trim[2:4]])
    xs, t = _actuators_on_a_held_body(_servo(flapping_tau_s=tau_f), trim + delta, (0.0, 0.0, 0.0), 400, start)
    want = trim[2:4] + delta[2:4] * (1.0 - np.exp(-t / tau_f))[:, None]
    # RK4 on a linear lag: (h/tau)^5 / 120 of the remaining distance per step (module docstring).
    np.testing.assert_allclose(xs[:, 4:6], want, rtol=0, atol=1e-7 * 0.05)


@pytest.mark.parametrize("p, q", [(0.0, 0.5), (-0.8, 0.0), (0.3, -1.2)])
def test_flapping_lags_the_body_rate_by_tau_f(p, q):
    """The commanded flapping held, a constant body rate: a_f = x_a - tau_f q (1 - e^{-t/tau_f}),
    b_f = x_b - tau_f p (1 - e^{-t/tau_f}) -- the rotor's rate damping, steady at -tau_f q, -tau_f p."""
    tau_f = 0.0682
    command = np.array([0.93, 2.95, 0.01, -0.02])
    xs, t = _actuators_on_a_held_body(_servo(flapping_tau_s=tau_f), command, (p, q, 0.7), 1000)
    shape = tau_f * (1.0 - np.exp(-t / tau_f))
    np.testing.assert_allclose(xs[:, 4], command[2] - q * shape, rtol=0, atol=1e-9)
    np.testing.assert_allclose(xs[:, 5], command[3] - p * shape, rtol=0, atol=1e-9)
    np.testing.assert_allclose(xs[-1, 4:6], command[2:4] - tau_f * np.array([q, p]), rtol=0, atol=1e-6 * tau_f)  # 14.7 tau: e^-14.7
    np.testing.assert_array_equal(xs[:, :4], np.tile(command, (len(t), 1)))  # the servos (tau 0) sit on the command


def test_without_flapping_the_body_rate_reaches_no_actuator():
    command = np.array([0.93, 2.95, 0.01, -0.02])
    xs, _ = _actuators_on_a_held_body(_servo(tau_s=(0.02,) * 4), command, (0.5, -0.4, 0.3), 100)
    np.testing.assert_array_equal(xs[:, :4], np.tile(command, (101, 1)))


def test_rate_coupling_damps_the_body_in_the_plant():
    """The full plant at hover trim, the command held, a small initial body rate. In the paper's
    model the moments depend on Ua alone, so (omega, a_f, b_f) is a closed subsystem; linearised
    about rest it is z' = A z with z = [p, q, r, da_f, db_f], J omega' = dQ/da da_f + dQ/db db_f,
    da_f' = -q - da_f / tau_f, db_f' = -p - db_f / tau_f. The flight must follow expm(A t) z0, and
    A's roll-pitch-flap block must be stable (the rate coupling is damping). Tolerance: the neglected terms are quadratic,
    omega x J omega and the flap's sines, O(|z0|^2) = 1e-6 against |z0| = 1e-3; RK4 adds
    (h/tau)^4 ~ 5e-8 relative."""
    from scipy.linalg import expm

    from heli_sim_node.dynamics import forces_into, pack

    tau_f = 0.0682
    sim = Simulator(Scenario(wind="none", actuators=_servo(flapping_tau_s=tau_f)))
    params = sim.params
    packed = pack(params)
    jac = np.zeros((3, 2))
    for col, idx in enumerate((2, 3)):
        hi, lo, f = sim.trim.copy(), sim.trim.copy(), np.empty(10)
        hi[idx] += 1e-6
        lo[idx] -= 1e-6
        forces_into(packed, hi, f)
        top = f[3:6].copy()
        forces_into(packed, lo, f)
        jac[:, col] = (top - f[3:6]) / 2e-6
    inertia = np.array([[params.Ixx, 0.0, -params.Ixz], [0.0, params.Iyy, 0.0], [-params.Ixz, 0.0, params.Izz]])
    a = np.zeros((5, 5))
    a[0:3, 3:5] = np.linalg.solve(inertia, jac)
    a[3, 1], a[3, 3] = -1.0, -1.0 / tau_f
    a[4, 0], a[4, 4] = -1.0, -1.0 / tau_f
    # r feeds nothing back (no yaw moment depends on it: yaw is neutral in the paper's model), so the
    # roll-pitch-flap block decides stability; it is damped by the rate coupling alone.
    rp = [0, 1, 3, 4]
    assert np.all(np.linalg.eigvals(a[np.ix_(rp, rp)]).real < 0.0)
    z0 = np.array([-0.6e-3, 1e-3, 0.0, 0.0, 0.0])
    sim.state[9:12] = z0[:3]
    sim.advance(500)
    z = np.concatenate([sim.state[9:12], sim.actuator_state[4:6] - sim.trim[2:4]])
    np.testing.assert_allclose(z, expm(a * 0.5) @ z0, rtol=0, atol=1e-3 * np.abs(z0).max())
    assert np.abs(z[:2]).max() < 0.5 * np.abs(z0).max()  # and the damping is a real effect over 0.5 s, not a rounding


def test_servo_profile_without_dynamics_is_the_ideal_plant_bit_for_bit():
    cfg = ControllerConfig.from_file()
    ideal = fly_scenario(Scenario(duration_s=2.0), cfg, "afsmc").record
    passthrough = fly_scenario(Scenario(duration_s=2.0, actuators=_servo()), cfg, "afsmc").record
    np.testing.assert_array_equal(passthrough.states, ideal.states)
    np.testing.assert_array_equal(ideal.actuators_applied, ideal.actuators)  # ideal: applied = commanded


def test_applied_lags_the_commanded_on_a_servo_flight():
    rec = fly_scenario(Scenario(duration_s=2.0, actuators=SERVO_DEFAULTS), ControllerConfig.from_file(), "afsmc").record
    assert rec.actuators_applied.shape == rec.actuators.shape
    d = round(SERVO_DEFAULTS.delay_s / H) // 2  # control ticks of delay
    # Until the first command has passed the delay, the servos hold the trim.
    np.testing.assert_allclose(rec.actuators_applied[: d + 1], np.tile(rec.actuators_applied[0], (d + 1, 1)), atol=0)
    assert not np.array_equal(rec.actuators_applied, rec.actuators)
    lo = np.array([r[0] for r in SERVO_DEFAULTS.range])
    hi = np.array([r[1] for r in SERVO_DEFAULTS.range])
    applied = rec.actuators_applied
    assert np.all(applied[:, :2] >= lo[:2] - 1e-12) and np.all(applied[:, :2] <= hi[:2] + 1e-12)
    # The flaps follow the range-clamped cyclic servos minus tau_f times the body rate, through a
    # unit-gain first-order lag (a_f = L[x - tau_f q]): a lag keeps its input's bounds.
    slack = SERVO_DEFAULTS.flapping_tau_s * np.abs(rec.states[:, 9:11]).max()
    assert np.all(applied[:, 2:] >= lo[2:] - slack - 1e-12) and np.all(applied[:, 2:] <= hi[2:] + slack + 1e-12)


def test_a_servo_too_slow_to_fly_ends_as_a_diverged_flight(tmp_path, capsys):
    from heli_afsmc.cli import main

    path = tmp_path / "slow.yaml"
    path.write_text("duration_s: 30\nactuators: {profile: servo, delay_s: 0, tau_s: 1.0, rate_limit: .inf, flapping_tau_s: 0}\n")
    assert main(["fly", "--engine", "offline", "--scenario", str(path), "--out", str(tmp_path / "o")]) == 0
    out = capsys.readouterr().out
    assert "diverged" in out
    import json
    assert json.loads((tmp_path / "o" / "metrics.json").read_text())["diverged"] is True


@pytest.mark.parametrize("value, key", [
    ("actuators: 3", "'actuators'"),
    ("actuators: {profile: analog}", "'actuators.profile'"),
    ("actuators: {profile: servo, delay: 0.1}", "'actuators.delay'"),
    ("actuators: {delay_s: 0.1}", "'actuators.delay_s'"),  # ideal takes no dynamics
    ("actuators: {profile: servo, delay_s: -0.1}", "'actuators.delay_s'"),
    ("actuators: {profile: servo, tau_s: [0.1, 0.1]}", "'actuators.tau_s'"),
    ("actuators: {profile: servo, tau_s: fast}", "'actuators.tau_s'"),
    ("actuators: {profile: servo, rate_limit: 0}", "'actuators.rate_limit'"),
    ("actuators: {profile: servo, tau_s: 0}", "'actuators.rate_limit'"),  # a rate limit needs a lag
    ("actuators: {profile: servo, range: [[0, 1], [0, 1], [0, 1]]}", "'actuators.range'"),
    ("actuators: {profile: servo, range: [[1, 0], [0, 1], [0, 1], [0, 1]]}", "'actuators.range.theta_m'"),
    ("actuators: {profile: servo, flapping_tau_s: .nan}", "'actuators.flapping_tau_s'"),
])
def test_bad_actuator_values_are_refused_naming_the_key(value, key):
    import yaml

    with pytest.raises(ScenarioError, match=key.replace(".", r"\.")):
        scenario_from_dict(yaml.safe_load(value))


@pytest.mark.parametrize("act", [Actuators(), SERVO_DEFAULTS, ARDUPILOT_SITL, DIGITAL_SERVO, _servo(tau_s=(0.05, 0.0, 0.02, 0.02), delay_s=0.01)])
def test_actuators_survive_the_ros_parameter_round_trip(act):
    s = Scenario(actuators=act)
    values = validate(scenario_specs(), scenario_to_parameters(s))
    assert scenario_from_parameters(values) == s


def test_servo_profile_defaults_are_the_cited_figures():
    a = scenario_from_dict({"actuators": {"profile": "servo"}}).actuators
    assert a == SERVO_DEFAULTS
    assert a.delay_s == 0.05 and a.flapping_tau_s == 0.0682  # ArduPilot TradHeli SITL
    # A 60 deg slew in 0.08 s over half the travel: rate = range span / 0.16 s.
    np.testing.assert_allclose(a.rate_limit, [(hi - lo) / 0.16 for lo, hi in a.range])


def test_physical_ranges_are_the_thrust_and_flap_limits_around_the_hover_trim():
    from heli_common.params import NOMINAL as P
    from heli_common.rotor import rotor_thrust, rotor_torque
    from heli_common.scenario import FLAP_RANGE_RAD, PHYSICAL_RANGES, TAIL_YAW_AUTHORITY

    weight = P.m * P.g
    (m_lo, m_hi), (t_lo, t_hi), a_s, b_s = PHYSICAL_RANGES
    # The rotor maps of the model evaluated at the range's ends (two Newton steps: full precision).
    np.testing.assert_allclose([rotor_thrust(P.Cm1, P.Cm3, m_lo), rotor_thrust(P.Cm1, P.Cm3, m_hi)], [0.0, 2.0 * weight], atol=1e-9)
    tail_trim = rotor_torque(P.Cqm, P.Dqm, weight) / P.lt
    swing = TAIL_YAW_AUTHORITY * P.Izz / P.lt
    np.testing.assert_allclose([rotor_thrust(P.Ct1, P.Ct3, t_lo), rotor_thrust(P.Ct1, P.Ct3, t_hi)], [tail_trim - swing, tail_trim + swing], atol=1e-9)
    assert t_lo < 0.0 < t_hi and swing > tail_trim  # the tail pushes both ways: two-sided yaw authority
    assert a_s == b_s == (-FLAP_RANGE_RAD, FLAP_RANGE_RAD) and FLAP_RANGE_RAD == pytest.approx(math.radians(10.0))


def test_digital_servo_rates_slew_thrust_and_flap_over_the_throw_in_the_transit_time():
    from heli_common.params import NOMINAL as P
    from heli_common.rotor import rotor_pitch, rotor_torque
    from heli_common.scenario import DIGITAL_SERVO, DIGITAL_SERVO_TRANSIT_S, PHYSICAL_RANGES, SERVO_THROW_DEG, TAIL_YAW_AUTHORITY

    full = np.array(DIGITAL_SERVO_TRANSIT_S) * SERVO_THROW_DEG / 60.0  # s across the whole range
    weight = P.m * P.g
    tail_trim = rotor_torque(P.Cqm, P.Dqm, weight) / P.lt
    slope = [P.Cm1 + 3 * P.Cm3 * rotor_pitch(P.Cm1, P.Cm3, weight) ** 2, P.Ct1 + 3 * P.Ct3 * rotor_pitch(P.Ct1, P.Ct3, tail_trim) ** 2]
    # In thrust terms at the trim: the rate times the map's slope crosses the thrust span in the transit time.
    np.testing.assert_allclose(DIGITAL_SERVO.rate_limit[0] * slope[0] * full[0], 2.0 * weight, rtol=1e-12)
    np.testing.assert_allclose(DIGITAL_SERVO.rate_limit[1] * slope[1] * full[1], 2.0 * TAIL_YAW_AUTHORITY * P.Izz / P.lt, rtol=1e-12)
    for i in (2, 3):
        lo, hi = PHYSICAL_RANGES[i]
        np.testing.assert_allclose(DIGITAL_SERVO.rate_limit[i] * full[i], hi - lo, rtol=1e-12)


def test_profiles_named_by_their_source_count_each_lag_once():
    from heli_common.scenario import ARDUPILOT_SITL, DIGITAL_SERVO, PHYSICAL_RANGES, PROFILE_DEFAULTS

    # ArduPilot's SITL: 50 ms of delay is its whole servo lag (no servo lag, no rate limit on top).
    assert ARDUPILOT_SITL.delay_s == 0.05 and ARDUPILOT_SITL.tau_s == (0.0,) * 4
    assert ARDUPILOT_SITL.rate_limit == (math.inf,) * 4 and ARDUPILOT_SITL.flapping_tau_s == 0.068232
    # The digital servo: a frame of transport delay, its own small-signal lag, the rotor's flapping.
    assert DIGITAL_SERVO.delay_s == 0.003 and DIGITAL_SERVO.tau_s == (0.02,) * 4
    assert DIGITAL_SERVO.flapping_tau_s == ARDUPILOT_SITL.flapping_tau_s
    for name, act in PROFILE_DEFAULTS.items():
        assert scenario_from_dict({"actuators": {"profile": name}}).actuators == act and act.profile == name
    assert ARDUPILOT_SITL.range == DIGITAL_SERVO.range == PHYSICAL_RANGES


def test_the_profiles_hold_the_hover_trim_inside_their_ranges():
    from heli_common.scenario import PHYSICAL_RANGES

    trim = Simulator(Scenario(wind="none")).trim
    for i, (lo, hi) in enumerate(PHYSICAL_RANGES):
        assert lo < trim[i] < hi, ACTUATOR_NAMES[i]


@pytest.mark.parametrize("act", [Actuators(), SERVO_DEFAULTS, ARDUPILOT_SITL, DIGITAL_SERVO, _servo(tau_s=(0.05, 0.0, 0.02, 0.02), delay_s=0.01)])
def test_actuators_survive_the_scenario_file_round_trip(act):
    import json

    s = Scenario(actuators=act)
    assert scenario_from_dict(json.loads(json.dumps(s.to_dict(), allow_nan=False))) == s


def test_the_shipped_profile_scenarios_load_their_profiles():
    from heli_common.paramspec import DEFAULT_PARAMS_FILE
    from heli_common.scenario import PROFILE_DEFAULTS, load_scenario

    folder = DEFAULT_PARAMS_FILE.parent / "scenarios"  # config/scenarios is a link to this folder
    for name, act in PROFILE_DEFAULTS.items():
        assert load_scenario(folder / f"{name}.yaml").actuators == act, name
