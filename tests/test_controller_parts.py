"""Fuzzy basis (3.38-3.40), command filter, configuration, scenario files."""

import numpy as np
import pytest

from heli_common.paramspec import load_node_parameters
from heli_common.rates import Rates
from heli_common.scenario import ScenarioError, load_scenario, scenario_from_dict
from heli_controller_node.command_filter import CommandFilter, zoh_triple_pole
from heli_controller_node.config import CONTROLLER_SPECS, NODE_NAME, ControllerConfig
from heli_controller_node.fuzzy import FuzzyBasis
from heli_controller_node.kernel import filter_advance

from .test_controller_kernel import firing_strengths

CENTERS = np.array([[-1, -0.5, 0, 0.5, 1.0]] * 2)


@pytest.mark.parametrize("e,ed", [((0.0, 0.0), (0.0, 0.0)), ((0.3, -2.0), (5.0, -0.1)), ((1e6, -1e6), (1e9, 3.0))])
def test_fuzzy_basis_is_a_partition_of_unity(e, ed):
    fb = FuzzyBasis(CENTERS, [0.25, 0.25], CENTERS * 2, [0.5, 0.5])
    xi = firing_strengths(fb, e, ed)
    assert xi.shape == (2, 25)
    assert np.all(np.isfinite(xi)) and np.all(xi >= 0)
    np.testing.assert_allclose(xi.sum(axis=1), 1.0, rtol=1e-14)


def test_fuzzy_basis_peaks_at_the_rule_centre():
    fb = FuzzyBasis(CENTERS[:1], [0.25], CENTERS[:1] * 2, [0.5])
    xi = firing_strengths(fb, [0.5], [-2.0])
    assert int(np.argmax(xi[0])) == 3 * 5 + 0  # e-set 3 (0.5), edot-set 0 (-2)


@pytest.mark.parametrize("omega,dt", [(30.0, 0.002), (30.0, 0.01), (5.0, 0.004), (200.0, 0.001), (0.1, 1e-4), (1.0, 1.0), (3.0, 1.5)])
def test_the_command_filters_closed_form_is_the_matrix_exponential(omega, dt):
    """The closed form against the zero-order-hold discretisation by a matrix exponential (Van
    Loan's block form). 1e-14 relative: scipy's expm is accurate to a few ulps of the matrix's norm
    at these omega dt (<= 3), and the closed form has no cancellation (its input gain's first
    entry, about (omega dt)^3 / 6, comes from a series)."""
    from scipy.linalg import expm

    a = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-omega**3, -3 * omega**2, -3 * omega]])
    m = np.zeros((4, 4))
    m[:3, :3], m[2, 3] = a, omega**3
    e = expm(m * dt)
    transition, input_gain = zoh_triple_pole(omega, dt)
    np.testing.assert_allclose(transition, e[:3, :3], rtol=1e-14, atol=1e-14 * np.abs(e[:3, :3]).max())
    np.testing.assert_allclose(input_gain, e[:3, 3], rtol=1e-14, atol=0)


def test_command_filter_tracks_a_ramp_with_its_derivatives():
    f = CommandFilter(30.0, 0.002, 1)
    value, rate, acceleration = f.x  # rows of the filter state, views

    params = np.concatenate([f.transition.ravel(), f.input_gain])  # the flat layout the laws' parameters hold

    def advance(command: float) -> None:
        filter_advance(params, 0, 9, f.x.reshape(-1), 0, 1, np.array([command]), 0)  # f.x (3, 1): its flat view

    t = 0.0
    for _ in range(2000):
        t += 0.002
        advance(0.5 * t)  # ZOH samples of a ramp of slope 0.5
    # After 4 s (120 time constants) the type-1 lag is 3/omega * slope plus half a sample.
    assert rate[0] == pytest.approx(0.5, rel=1e-6)
    # The staircase input steps by 1 mrad per sample; its periodic ripple in the second
    # derivative is of order step * omega^2 / (3 omega dt)^-1 ~ 5e-3.
    assert abs(acceleration[0]) < 1e-2
    # Each sample 0.5 t_k is held over [t_k - dt, t_k], half a sample ahead of the ramp.
    assert value[0] == pytest.approx(0.5 * t - 0.5 * (3 / 30.0) + 0.5 * 0.001, abs=1e-6)
    f.x[:] = 0.0
    for _ in range(2000):
        advance(1.0)  # a held step settles exactly: DC gain 1, derivatives 0
    assert value[0] == pytest.approx(1.0, abs=1e-12)
    assert abs(rate[0]) < 1e-12 and abs(acceleration[0]) < 1e-10


def test_parameter_file_equals_the_declared_defaults():
    # The YAML file documents the defaults: the two must never drift apart.
    values = load_node_parameters(NODE_NAME)
    for spec in CONTROLLER_SPECS:
        assert spec.name in values, f"{spec.name} missing from config/heli_afsmc.yaml"
        v = values[spec.name]
        if spec.kind == "float[]":
            np.testing.assert_allclose(v, spec.default, err_msg=spec.name)
        else:
            assert v == spec.default, spec.name


@pytest.mark.parametrize(
    "override,match",
    [
        ({"controller": "lqr"}, "controller"),
        ({"shared.c_position": [1.0, -1.0, 1.0]}, "shared.c_position"),
        ({"smc.eta_position": [1.0, 1.0]}, "3 values"),
        ({"afsmc.gain_position": float("nan")}, "finite"),
        ({"rates.adaptation_hz": 300}, "divide"),
        ({"no.such": 1}, "unknown"),
    ],
)
def test_invalid_controller_parameters_are_refused(override, match):
    with pytest.raises(ValueError, match=match):
        ControllerConfig.from_file(overrides=override)


def test_scenario_defaults_are_the_papers():
    s = load_scenario(None)
    assert s.initial_position == (3.0, -2.0, 0.0) and s.duration_s == 120.0
    assert s.wind == "paper" and s.trajectory == "figure8" and s.rates == Rates()


@pytest.mark.parametrize(
    "data,key",
    [
        ({"initial_positon": [0, 0, 0]}, "initial_positon"),
        ({"initial_position": [0, 0]}, "initial_position"),
        ({"duration_s": -3}, "duration_s"),
        ({"wind": "gale"}, "wind"),
        ({"plant_scale": {"mass": 1.2}}, "plant_scale.mass"),
        ({"plant_scale": {"m": 0}}, "plant_scale.m"),
        ({"rates": {"control_hz": 300}}, "rates"),
        ({"rates": {"physics": 10}}, "rates.physics"),
        ({"trajectory": "circle"}, "trajectory"),
    ],
)
def test_bad_scenarios_name_the_key(data, key):
    with pytest.raises(ScenarioError, match=key.replace(".", r"\.")):
        scenario_from_dict(data)


def test_scenario_file_round_trip(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text("initial_position: [0, 0, 5]\nwind: none\nplant_scale: {m: 1.1}\nrates: {control_hz: 250, approximation_hz: 125, adaptation_hz: 50}\n")
    s = load_scenario(p)
    assert s.initial_position == (0.0, 0.0, 5.0) and s.plant_scale == {"m": 1.1} and s.rates.substeps == 4
    assert scenario_from_dict(s.to_dict()) == s
    bad = tmp_path / "bad.yaml"
    bad.write_text("wind: [unclosed\n")
    with pytest.raises(ScenarioError, match="not valid YAML"):
        load_scenario(bad)


def test_ismc_closes_the_initial_error_while_the_switching_term_rides_the_tilt_limit():
    """ISMC's surface starts at S(0) = 0 (z(0) = -(e_dot(0) + c e(0)) / c_i), so until z
    integrates the initial error looks like the target. At the parameter file's eta the switching
    term keeps the tilt limiter engaged on most ticks (bounds warns of it): an integral frozen
    whenever the limiter cuts the force would hold the paper's 3.6 m start for the whole flight;
    clamping (no integration along the cut force only) lets it close. On S = 0 the error obeys
    e_dd + c e_dot + c_i e = 0, a double pole at -c/2 = -0.75 1/s, which from 3.6 m leaves
    (1 + 0.75 t) e^(-0.75 t) x 3.6 m < 1 mm at t = 20 s; the wind and the limiter slow it, so the
    bound here is loose: under 10 % of the start's error at 20 s (a frozen integral: about 90 %)."""
    from heli_afsmc.engines.offline import fly_scenario
    from heli_common.scenario import Scenario

    record = fly_scenario(Scenario(duration_s=20.0), ControllerConfig.from_file(), "ismc").record
    e = record.position - record.reference
    horizontal = np.hypot(e[:, 0], e[:, 1])
    assert horizontal[-1] < 0.1 * horizontal[0]
