"""Dynamic Inverter (Lemma 2.1): round trip, cubic precision, errors."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from heli_common.params import NOMINAL
from heli_common.rotor import rotor_pitch, rotor_thrust, rotor_torque
from heli_inverter_node.inverter import InverterError, forward, hover_trim, invert

# Operating envelope: collective pitches covering 0 .. 3x hover thrust, tail pitch both ways,
# flapping up to +-0.5 rad (the paper's flights stay well inside it).
envelope = st.tuples(
    st.floats(-0.2, 1.4), st.floats(-4.0, 5.0), st.floats(-0.5, 0.5), st.floats(-0.5, 0.5)
)


@settings(max_examples=2000, deadline=None)
@given(envelope)
def test_round_trip_ua_u_ua(ua):
    back = invert(forward(ua))
    # 1e-12 rad: a few hundred ulps of the O(1) angles after two cubic solves and a 3x3 solve.
    np.testing.assert_allclose(back, ua, rtol=0, atol=1e-12)


@settings(max_examples=500, deadline=None)
@given(st.tuples(st.floats(0.0, 300.0), st.floats(-20, 20), st.floats(-20, 20), st.floats(-20, 20)))
def test_round_trip_u_ua_u(u):
    np.testing.assert_allclose(forward(invert(u)), u, rtol=1e-12, atol=1e-11)


@pytest.mark.parametrize("thrust", [0.0, 1e-300, 1e-12, -1e-9, 1e-6, 0.1, 85.8, 1e4, -50.0])
def test_cubic_root_full_relative_precision(thrust):
    th = rotor_pitch(NOMINAL.Cm1, NOMINAL.Cm3, thrust)
    # Residual relative to the thrust: the Newton polish keeps it at rounding level even where
    # Cardano alone cancels (thrust -> 0). 4 ulps of the largest term.
    terms = abs(NOMINAL.Cm1 * th) + abs(NOMINAL.Cm3 * th**3)
    assert abs(rotor_thrust(NOMINAL.Cm1, NOMINAL.Cm3, th) - thrust) <= 4 * np.finfo(float).eps * max(terms, 1e-300)
    # Against the sinh form of the same root (exact for p > 0, no cancellation).
    p = NOMINAL.Cm1 / NOMINAL.Cm3
    a = math.sqrt(p / 3)
    ref = 2 * a * math.sinh(math.asinh(thrust / NOMINAL.Cm3 / (2 * a**3)) / 3)
    assert th == pytest.approx(ref, rel=1e-14, abs=1e-300)


def test_hover_trim_matches_the_papers_model():
    th_m, th_t, a_s, b_s = hover_trim()
    # ERRATA: Table 2 implies theta_m ~ 0.93 rad and theta_t ~ 2.95 rad at hover.
    assert th_m == pytest.approx(0.93, abs=0.005)
    assert th_t == pytest.approx(2.95, abs=0.01)
    assert forward((th_m, th_t, a_s, b_s))[0] == pytest.approx(NOMINAL.m * NOMINAL.g, rel=1e-12)


def qa_determinant(params, tm: float) -> float:
    """det QA(Tm, Qm(Tm)) of eq (2.13)."""
    p = params
    qm = rotor_torque(p.Cqm, p.Dqm, tm)
    a = ((p.ht, qm, tm * p.hm + p.Lb), (0.0, tm * p.hm + p.Ma, -qm), (-p.lt, 0.0, -tm * p.lm))
    return (a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1]) - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
            + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0]))


def test_qa_determinant_positive_over_thrust_range():
    dets = [qa_determinant(NOMINAL, tm) for tm in np.linspace(-1000, 5000, 6001)]
    assert min(dets) > 0


@pytest.mark.parametrize("bad", [(math.nan, 0, 0, 0), (80.0, math.inf, 0, 0), (80.0, 0, -math.inf, 0), (80.0, 0, 0, math.nan)])
def test_non_finite_input_raises(bad):
    with pytest.raises(InverterError, match="non-finite"):
        invert(bad)


def test_wrong_length_raises():
    with pytest.raises(InverterError, match="4 entries"):
        invert((1.0, 2.0, 3.0))


@settings(max_examples=300, deadline=None)
@given(st.tuples(st.floats(0.0, 300.0), st.floats(-20, 20), st.floats(-20, 20), st.floats(-20, 20)))
def test_cramer_solves_the_qa_system(u):
    # tau = [Tt, a_s, b_s] solves QA tau = Q - QB (eqs 2.11-2.14), to the system's conditioning.
    from heli_common.rotor import rotor_thrust, rotor_torque

    p = NOMINAL
    tm = u[0]
    qm = rotor_torque(p.Cqm, p.Dqm, tm)
    qa = np.array([[p.ht, qm, tm * p.hm + p.Lb], [0.0, tm * p.hm + p.Ma, -qm], [-p.lt, 0.0, -tm * p.lm]])
    rhs = np.array([u[1], u[2] - tm * p.lm, u[3] - qm])
    _, th_t, a_s, b_s = invert(u)
    tau = np.array([rotor_thrust(p.Ct1, p.Ct3, th_t), a_s, b_s])
    # Cramer's and LU's rounding both scale with cond(QA) * eps * |rhs|; 1e-9 relative is far above both here.
    np.testing.assert_allclose(tau, np.linalg.solve(qa, rhs), rtol=1e-9, atol=1e-9 * np.abs(rhs).max())


@settings(max_examples=500, deadline=None)
@given(st.tuples(st.floats(-1e4, 1e4), st.floats(-1e3, 1e3), st.floats(-1e3, 1e3), st.floats(-1e3, 1e3)))
def test_clamp_is_the_inverse_clipped_into_the_limits_and_names_what_it_clamped(u):
    from heli_common.signals import ACTUATOR_NAMES
    from heli_inverter_node.inverter import ActuatorLimits, Inverter, clamped_names

    limits = ActuatorLimits(theta_m=(-0.5, 1.0), a_s=(-0.1, 0.1))  # tight, so clamps happen
    free = np.array(invert(u))
    ua, mask = Inverter(NOMINAL, limits)(u)
    bounds = limits.packed()
    np.testing.assert_array_equal(ua, np.clip(free, bounds[:, 0], bounds[:, 1]))
    assert clamped_names(mask) == tuple(n for n, f, c in zip(ACTUATOR_NAMES, free, ua) if f != c)


@pytest.mark.parametrize("u", [(math.nan, 0, 0, 0), (0, math.inf, 0, 0), (1e308, 1e308, 0, -1e308)])
def test_refused_input_leaves_the_command_buffer_untouched(u):
    from heli_inverter_node.inverter import REFUSED, Inverter

    inv = Inverter(NOMINAL)
    ua = np.full(4, -7.0)
    assert inv.into(np.array(u, dtype=float), ua) == REFUSED
    assert np.all(ua == -7.0)
    with pytest.raises(InverterError):
        inv(u)


def test_clamp_tally_sums_each_actuator_in_one_line():
    """One line per clamped actuator, however many ticks it stayed clamped (the node logs these when it stops)."""
    from heli_inverter_node.inverter import ActuatorLimits, ClampTally

    tally = ClampTally()
    tally.add(0, 0)
    for k in range(1, 501):  # theta_m clamped for a second at 500 Hz, b_s once
        tally.add(0b0001 | (0b1000 if k == 250 else 0), k * 2_000_000)
    lines = tally.lines(ActuatorLimits(theta_m=(-0.5, 1.0)))
    assert lines == ["actuator theta_m clamped to its limits [-0.5, 1.0] rad on 500 of 501 commands, from t = 0.002 s to 1.000 s",
                     f"actuator b_s clamped to its limits {list(ActuatorLimits().b_s)} rad on 1 of 501 commands, from t = 0.500 s to 0.500 s"]
    assert ClampTally().lines(None) == []
