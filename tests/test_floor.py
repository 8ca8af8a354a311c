"""The delay-limited floor (heli_afsmc.analysis.floor) against its closed forms."""

import math

import numpy as np
import pytest

from heli_afsmc.analysis.floor import HORIZONTAL, VERTICAL, channel_response, floor_error, mae_floor
from heli_common.scenario import ARDUPILOT_SITL, Actuators
from heli_sim_node.wind import wind_acceleration, wind_lines

NO_HOLD = math.inf  # a control rate that adds no zero-order hold


def _delay_only(delay_s: float) -> Actuators:
    return Actuators(profile="servo", delay_s=delay_s)


@pytest.mark.parametrize("delay_s", [0.01, 0.05, 0.07, 0.2])
@pytest.mark.parametrize("channel", [HORIZONTAL, VERTICAL])
def test_a_pure_delay_leaves_two_sin_half_omega_t(delay_s, channel):
    w = math.pi
    res = abs(1.0 - channel_response(_delay_only(delay_s), w, channel, NO_HOLD))
    np.testing.assert_allclose(res, 2.0 * math.sin(w * delay_s / 2.0), rtol=1e-14)


@pytest.mark.parametrize("tau", [0.02, 0.0682])
def test_a_first_order_lag_leaves_omega_tau_over_its_modulus(tau):
    w = math.pi
    act = Actuators(profile="servo", tau_s=(tau,) * 4)
    res = abs(1.0 - channel_response(act, w, VERTICAL, NO_HOLD))
    np.testing.assert_allclose(res, w * tau / math.hypot(1.0, w * tau), rtol=1e-14)


def test_the_hold_is_half_a_control_period_of_delay():
    np.testing.assert_allclose(channel_response(Actuators(), 2.0, VERTICAL, 500.0), channel_response(_delay_only(1e-3), 2.0, VERTICAL, NO_HOLD),
                               rtol=1e-15)


def test_wind_lines_are_the_spectrum_of_eq_5_50():
    t = np.arange(0.0, 130.0, 0.0137)
    from_lines = np.zeros((len(t), 3))
    for line in wind_lines("paper"):
        on = (t > line.t_start) & (t <= line.t_end)
        from_lines[on, line.axis] += line.amplitude * np.sin(line.omega * t[on])
    np.testing.assert_allclose(from_lines, [wind_acceleration(x) for x in t], rtol=0, atol=1e-15)
    assert wind_lines("none") == ()


@pytest.mark.parametrize("delay_s", [0.02, 0.05, 0.1])
def test_mae_floor_of_the_paper_wind_is_its_closed_form(delay_s):
    """Per axis the floor is 2 sin(pi T / 2) / pi^2 |cos| in its window: x and y in phase over 40-80 s
    (norm sqrt 2 times), z over 80-120 s, nothing over 15-40 s; mean |cos| = 2 / pi over whole
    periods. Tolerance: the 1 ms grid's rectangle rule on |cos| and the windows' edge samples,
    about one sample in 10^5."""
    amp = 2.0 * math.sin(math.pi * delay_s / 2.0) / math.pi ** 2
    want = amp * (2.0 / math.pi) * (40.0 * math.sqrt(2.0) + 40.0) / 105.0
    got = mae_floor(wind_lines("paper"), _delay_only(delay_s), NO_HOLD, 120.0)
    np.testing.assert_allclose(got, want, rtol=5e-5)


def test_the_fifty_ms_figures():
    """Eq 5.50 against 50 ms: 0.157 m/s^2 of residual, 15.9 mm per axis, 9.3 mm MAE after 15 s."""
    act = _delay_only(0.05)
    assert abs(1.0 - channel_response(act, math.pi, HORIZONTAL, NO_HOLD)) == pytest.approx(0.1569, abs=1e-4)
    e = floor_error(wind_lines("paper"), act, NO_HOLD, np.arange(40.0, 42.0, 1e-4))
    assert np.abs(e[:, 0]).max() == pytest.approx(2.0 * math.sin(math.pi * 0.025) / math.pi ** 2, rel=1e-6)  # 15.9 mm
    assert np.abs(e[:, 0]).max() == pytest.approx(15.9e-3, abs=0.05e-3)
    assert mae_floor(wind_lines("paper"), act, NO_HOLD, 120.0) == pytest.approx(9.31e-3, abs=0.01e-3)


def test_a_profile_floor_counts_its_lags_once():
    """ArduPilot's SITL profile: its 50 ms delay and its flapping lag on the cyclic, its delay alone on
    the collective (no servo lag: the delay is its whole servo lag)."""
    w = math.pi
    horizontal = channel_response(ARDUPILOT_SITL, w, HORIZONTAL, NO_HOLD)
    want = complex(math.cos(w * 0.05), -math.sin(w * 0.05)) / complex(1.0, w * ARDUPILOT_SITL.flapping_tau_s)
    np.testing.assert_allclose(horizontal, want, rtol=1e-14)
    np.testing.assert_allclose(channel_response(ARDUPILOT_SITL, w, VERTICAL, NO_HOLD), complex(math.cos(w * 0.05), -math.sin(w * 0.05)), rtol=1e-14)
