"""Metrics definitions on records whose answers are known in closed form."""

import numpy as np
import pytest

from heli_afsmc.analysis.metrics import FlightRecord, chattering, compute_metrics


def _record(e_fn, t_end=20.0, dt=1e-3, z_over=0.0):
    t = np.arange(0, t_end + dt / 2, dt)
    ref = np.zeros((len(t), 3))
    pos = np.zeros((len(t), 3))
    pos[:, 0] = -e_fn(t)
    pos[:, 2] += z_over
    tc = t[::2]
    return FlightRecord(t=t, position=pos, reference=ref, t_command=tc, actuators=np.zeros((len(tc), 4)), duration_s=t_end)


def test_constant_error():
    m = compute_metrics(_record(lambda t: np.full_like(t, 0.5)))
    assert m["mae_m"] == pytest.approx(0.5) and m["mse_m2"] == pytest.approx(0.25)
    assert m["iae_m_s"] == pytest.approx(0.5 * 20.0)
    assert m["iae_paper"] == pytest.approx(0.5 * 20001)  # 20001 samples of 1 ms
    assert m["rise_time_s"] is None and not m["diverged"]


def test_exponential_error_rise_time_and_after_15s():
    m = compute_metrics(_record(lambda t: 2.0 * np.exp(-t)))
    assert m["rise_time_s"] == pytest.approx(np.log(10), abs=1e-3)  # 1 ms sampling
    assert m["max_error_after_15s_m"] == pytest.approx(2 * np.exp(-15), rel=1e-3)


def test_iae_paper_resamples_coarse_records():
    r = _record(lambda t: np.full_like(t, 0.2), dt=2e-3)
    assert compute_metrics(r)["iae_paper"] == pytest.approx(0.2 * 20001)


def test_overshoot_and_divergence():
    m = compute_metrics(_record(lambda t: np.zeros_like(t), z_over=0.3))
    assert m["overshoot_pct"] == pytest.approx(3.0)
    m = compute_metrics(_record(lambda t: np.where(t > 5, 60.0, 0.0)))
    assert m["diverged"]


def test_chattering_square_wave_vs_slow_sine():
    t = np.arange(0, 30, 0.002)
    u = np.zeros((len(t), 4))
    u[:, 0] = np.where((np.arange(len(t)) // 5) % 2 == 0, 0.1, -0.1)  # 50 Hz square, amplitude 0.1
    u[:, 1] = np.sin(2 * np.pi * 0.2 * t)  # 0.2 Hz: far below the 5 Hz corner
    c = chattering(t, u)
    # Square wave: 2 * 0.1 per half period, 100 half periods per second.
    assert c["tv_per_s"]["theta_m"] == pytest.approx(20.0, rel=0.01)
    assert c["hf_rms"]["theta_m"] == pytest.approx(0.1, rel=0.05)
    assert c["hf_rms"]["theta_t"] < 1e-3
    assert c["hf_rms"]["a_s"] == 0.0


def test_chattering_of_the_virtual_control_in_newtons_and_its_median_frequency():
    t = np.arange(0, 30, 0.002)
    ua = np.zeros((len(t), 4))
    u = np.zeros((len(t), 4))
    u[:, 0] = 80.0 + 2.0 * np.sin(2 * np.pi * 40.0 * t)  # 40 Hz, amplitude 2 N on a constant thrust
    u[:, 1] = 0.5 * np.sin(2 * np.pi * 0.3 * t)  # far below the corner
    u[:, 3] = 0.3 * np.sin(2 * np.pi * 100.0 * t)
    c = chattering(t, ua, virtual_control=u)
    # RMS of a sine is amplitude / sqrt(2); at 40 Hz and above the 4th-order 5 Hz filter passes
    # it to within 1e-4 twice over; what is left (< 0.5 %) is the filter's start-up at the two
    # ends of the 15 s window.
    assert c["hf_rms_u"]["Tm_N"] == pytest.approx(2.0 / np.sqrt(2), rel=5e-3)
    assert c["hf_rms_u"]["N_Nm"] == pytest.approx(0.3 / np.sqrt(2), rel=5e-3)
    assert c["hf_rms_u"]["L_Nm"] < 1e-3  # 0.2 % of the slow sine: the filter start-up again
    assert c["hf_rms_u"]["M_Nm"] == 0.0
    # A pure tone's power sits in the Welch bins next to it: bin width 500 / 1024 Hz.
    assert c["hf_median_hz_u"]["Tm_N"] == pytest.approx(40.0, abs=1.0)
    assert c["hf_median_hz_u"]["N_Nm"] == pytest.approx(100.0, abs=1.0)


def test_normalised_chattering_is_hf_rms_over_the_trim_sensitivity():
    from heli_afsmc.analysis.metrics import TRIM_SCALES
    from heli_common.params import NOMINAL
    from heli_inverter_node.inverter import hover_trim

    t = np.arange(0, 30, 0.002)
    u = np.tile(np.array(hover_trim(NOMINAL)), (len(t), 1))
    u += 0.01 * np.sign(np.sin(2 * np.pi * 50 * t + 0.1))[:, None]
    c = chattering(t, u)
    # dTm/dtheta_m = C1 + 3 C3 theta^2 at the trim collective (2.15); dM/da_s = Tm hm + Ma at
    # hover (2.13), with Tm = m g there.
    th = hover_trim(NOMINAL)[0]
    assert 1 / TRIM_SCALES["theta_m"] == pytest.approx(NOMINAL.Cm1 + 3 * NOMINAL.Cm3 * th**2, rel=1e-6)
    assert 1 / TRIM_SCALES["a_s"] == pytest.approx(NOMINAL.m * NOMINAL.g * NOMINAL.hm + NOMINAL.Ma, rel=1e-6)
    for k in ("theta_m", "theta_t", "a_s", "b_s"):
        assert c["hf_rms_norm"][k] == pytest.approx(c["hf_rms"][k] / TRIM_SCALES[k], rel=1e-12)
    trim_a_s = hover_trim(NOMINAL)[2]
    assert c["range_after_15s"]["a_s"] == pytest.approx([trim_a_s - 0.01, trim_a_s + 0.01], abs=1e-12)


def test_adaptation_metrics_of_a_known_estimate():
    from heli_afsmc.analysis.metrics import adaptation_metrics

    t = np.arange(0, 120, 0.002)
    f = np.zeros((len(t), 6))
    f[:, 1] = 0.6  # a bias on y
    f[:, 0] = np.where(t < 0.5, 8.0, 0.0)  # at the bound of 8 for the first 0.5 s
    f[:, 2] = 0.3 * np.sin(np.pi * t)  # following 0.3 of the wind on z
    a = adaptation_metrics(t, f, 8.0, rise_time_s=1.0)
    assert a["mean_after_15s"]["y"] == pytest.approx(0.6) and a["std_after_15s"]["y"] == pytest.approx(0.0, abs=1e-12)
    assert a["first_at_bound_s"] == 0.0
    assert a["at_bound_before_rise_s"] == pytest.approx(0.5, abs=0.002)  # one tick
    assert a["wind_gain"]["z"] == pytest.approx(0.3, rel=1e-6)
    assert a["wind_gain"]["x"] == pytest.approx(0.0, abs=1e-9)


def test_saturation_fractions_of_a_known_record():
    # 10 ticks before 15 s (ignored), 20 after: the demanded force leans 20 deg on ticks 0-4,
    # 60 deg on ticks 5-19 of the window; the tilt limit is 35 deg -> 15/20 limited, mean tilt
    # (5 * 20 + 15 * 60) / 20 = 50 deg. theta_m sits on its inverter limit on 4 ticks, a_s beyond
    # the servo range on 2 (and at its edge on 1).
    from heli_afsmc.analysis.metrics import saturation

    t = np.concatenate([np.linspace(0.0, 14.0, 10), 15.0 + 0.01 * np.arange(20)])
    tilt = np.radians(np.concatenate([np.full(10, 80.0), np.full(5, 20.0), np.full(15, 60.0)]))
    force = np.column_stack([np.sin(tilt) * 100.0, np.zeros(30), np.cos(tilt) * 100.0])
    limits = np.array([[-1.0, 2.0], [-10.0, 10.0], [-1.5, 1.5], [-1.5, 1.5]])
    servo = np.array([[-1.0, 2.0], [-1.0, 1.0], [-0.2, 0.2], [-np.inf, np.inf]])
    ua = np.zeros((30, 4))
    ua[:10, 0] = 2.0  # before the window: not counted
    ua[10:14, 0] = [2.0, -1.0, 2.0, 2.0]
    ua[20:23, 2] = [0.3, -0.25, 0.2]
    s = saturation(t, ua, force, 35.0, limits, servo, mass_kg=2.0)
    assert s["tilt_limited_fraction"] == pytest.approx(15 / 20)
    # The limiter puts a 60 deg force of 100 N onto the 35 deg cone at the same vertical force:
    # its x shrinks from 100 sin 60 to 100 cos 60 tan 35; over 15 of 20 ticks, per 2 kg.
    clip = 100.0 * (np.cos(np.radians(60)) * np.tan(np.radians(35)) - np.sin(np.radians(60)))
    assert s["limiter_bias_m_s2"]["x"] == pytest.approx(15 / 20 * clip / 2.0) and s["limiter_bias_m_s2"]["y"] == 0.0
    assert s["demanded_tilt_mean_deg"] == pytest.approx(50.0)
    frac = s["at_limit_fraction"]
    assert frac["theta_m"]["inverter"] == pytest.approx(4 / 20) and frac["theta_m"]["servo"] == pytest.approx(4 / 20)
    assert frac["a_s"]["inverter"] == 0.0 and frac["a_s"]["servo"] == pytest.approx(3 / 20)
    assert frac["b_s"]["servo"] == 0.0
    none = saturation(t, ua)  # a record without the force or the limits
    assert none["tilt_limited_fraction"] is None and none["at_limit_fraction"]["theta_m"] == {"inverter": None, "servo": None}
