"""The switching-gain procedure: the mismatch it bounds, the class it flies, the rule it applies."""

import math

import numpy as np
import pytest

from heli_afsmc.analysis.bounds import (
    CHANNELS,
    ControllerBounds,
    CornerFlight,
    averaged_bound,
    design_corners,
    design_eta,
    disturbance_vector,
    evaluate,
    gains,
    model_mismatch,
    sliding_residual,
)
from heli_common.params import NOMINAL
from heli_common.paramspec import DEFAULT_PARAMS_FILE
from heli_common.rotations import euler_rate_matrix
from heli_common.scenario import load_scenario
from heli_controller_node.config import ControllerConfig
from heli_inverter_node.inverter import forward
from heli_sim_node.dynamics import derivative


def _mismatch_by_hand(s, ua, plant):
    """f - f_nominal written out from (2.2), (2.4) and the nominal model (2.10-2.14)."""
    p = NOMINAL
    d = derivative(plant, s, ua)
    phi, theta, psi = s[6:9]
    w = s[9:12]
    tm, q1, q2, q3 = forward(ua, p)
    cf, sf, ct, st, cp, sp = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta), math.cos(psi), math.sin(psi)
    acc = np.array([cf * cp * st + sf * sp, cf * sp * st - sf * cp, ct * cf]) * tm / p.m - np.array([0.0, 0.0, p.g])
    j = np.array([[p.Ixx, 0.0, -p.Ixz], [0.0, p.Iyy, 0.0], [-p.Ixz, 0.0, p.Izz]])
    wdot = np.linalg.solve(j, np.array([q1, q2, q3]) - np.cross(w, j @ w))
    return np.concatenate([d[3:6] - acc, euler_rate_matrix(phi, theta) @ (d[9:12] - wdot)])


@pytest.mark.parametrize("scale", [{}, {"m": 1.2, "Ixx": 0.8, "Ixz": 1.2}, {"Cm1": 0.8, "Ct3": 1.2, "Izz": 1.2}])
def test_compiled_mismatch_equals_the_written_out_model(scale):
    rng = np.random.default_rng(11)
    states = rng.normal(0.0, 0.3, (50, 12))
    states[:, 6:9] = rng.uniform(-0.5, 0.5, (50, 3))
    ua = np.column_stack([rng.uniform(0.6, 1.1, 50), rng.uniform(-3, 3, 50), rng.uniform(-0.3, 0.3, (50, 2))])
    plant = NOMINAL.scaled(scale)
    want = np.array([_mismatch_by_hand(s, u, plant) for s, u in zip(states, ua)])
    # Same arithmetic in another order: agreement to a few ulps of the ~10 m/s^2 terms.
    np.testing.assert_allclose(model_mismatch(states, ua, plant), want, rtol=0, atol=1e-12)


def test_design_class_has_every_group_alone_and_jointly_and_heavy_weak_is_one_corner():
    corners = design_corners(0.2)
    assert len(corners) == 1 + 4 + 4  # nominal, each of 2 groups at +- alone, the 2^2 joint corners
    assert corners["nominal"] == {}
    assert corners["m+"] == {"m": 1.2}
    assert corners["rotor+"] == dict.fromkeys(("Cm1", "Cm3", "Ct1", "Ct3"), 1.2)
    assert corners["m- rotor+"] == {"m": 0.8} | dict.fromkeys(("Cm1", "Cm3", "Ct1", "Ct3"), 1.2)
    heavy_weak = load_scenario(DEFAULT_PARAMS_FILE.parent / "scenarios" / "heavy_weak.yaml").plant_scale
    assert dict(heavy_weak) == pytest.approx(corners["m+ rotor-"])


@pytest.mark.parametrize("bound,d,want", [
    ([0.0, 0.0], [1.0, 0.0], [1.1, 0.0]),  # 1.1 exactly: no round-up past a representable step
    ([1.0, 2.27], [1.0, 0.0], [2.2, 2.5]),  # 2.2; 2.497 -> 2.5
    ([3.0, 0.05], [0.0, 0.0], [3.3, 0.1]),
])
def test_design_rule_is_margin_then_round_up(bound, d, want):
    np.testing.assert_allclose(design_eta(np.array(bound), np.array(d)), want, atol=1e-12)


def test_a_channel_below_its_bound_fails_and_names_the_corner():
    b = ControllerBounds("smc", eta=np.array([2.0, 2.0, 2.0, 1.0, 1.0, 1.0]), d=np.array([1.0, 1.0, 1.0, 0.0, 0.0, 0.0]))
    b.corners.append(CornerFlight("nominal", {}, np.array([0.5, 1.0, 1.5, 0.2, 0.2, 0.2]), np.ones(6), np.ones(6), "complete", 0.001, 0.02))
    b.corners.append(CornerFlight("m+", {"m": 1.2}, np.array([0.9, 0.5, 0.2, 1.2, 0.1, 0.1]), np.ones(6), np.ones(6), "complete", 0.001, 0.3))
    np.testing.assert_array_equal(b.passed, [True, True, False, False, True, True])
    out = b.to_dict()
    assert out["channels"]["z"]["set_by"] == "nominal" and out["channels"]["phi"]["set_by"] == "m+"
    assert out["channels"]["x"]["margin"] == pytest.approx(2.0 - 1.9)
    assert not out["pass"]
    assert (out["tilt_limited_fraction"], out["tilt_limited_set_by"], out["on_tilt_limit"]) == (0.3, "m+", True)


def _fly_double_integrator(a, b, w, eta, c=1.5, k=2.0, dt=0.002, t_end=40.0):
    """S at the ticks of x_dd = u + rho(t), rho = a + b sin(w t), under the sign law
    u = c e_dot + k S + eta sign(S) (e = -x, x_d = 0) held over each period; integrated exactly."""
    n = int(round(t_end / dt)) + 1
    t = np.arange(n) * dt
    x, v = 0.3, 0.0
    s = np.empty(n)
    for i in range(n):
        s[i] = -v - c * x
        u = c * -v + k * s[i] + eta * np.sign(s[i])
        c0, c1, s0, s1 = math.cos(w * t[i]), math.cos(w * (t[i] + dt)), math.sin(w * t[i]), math.sin(w * (t[i] + dt))
        x, v = (x + v * dt + (u + a) * dt * dt / 2 - (b / w) * ((s1 - s0) / w - dt * c0), v + (u + a) * dt - (b / w) * (c1 - c0))
    return t, s


@pytest.mark.parametrize("a,b,eta", [(2.0, 3.0, 10.0), (-1.0, 2.5, 6.0), (-15.0, 3.0, 10.0)])
def test_averaged_bound_of_a_constant_plus_sinusoidal_mismatch(a, b, eta):
    # A plant whose sliding variable sees exactly rho = a + b sin(w t) (0.5 Hz, far below the 5 Hz
    # low-pass, whose gain there is 1 - 1e-8). Closed form of max LP(-sign(S) rho):
    # - sliding (|a| + |b| < eta): the switching's mean is the equivalent control, eta <sign S> = -rho,
    #   so LP(-sign(S) rho) = rho^2 / eta and the bound is max(rho)^2 / eta = (|a| + |b|)^2 / eta;
    # - eta too small (rho < -eta throughout): S stays positive, the bound is max(-rho) = -a + b > eta.
    k, c, dt = 2.0, 1.5, 0.002
    w = 2 * math.pi * 0.5
    t, s = _fly_double_integrator(a, b, w, eta, c, k, dt)
    rho = sliding_residual(s[:, None], dt, np.array([k]), np.array([eta]), 0.0)
    bound = averaged_bound(t, s[:, None], rho)[0]
    closed = (abs(a) + abs(b)) ** 2 / eta if abs(a) + abs(b) < eta else -a + b
    # Numerics: the held command misses the change of c e_dot and k S over its period, on average
    # (c + k) max(|e_dd|, |S_dot|) dt / 2 with |e_dd|, |S_dot| <= eta + |rho| (the zero-order hold).
    tol = (c + k) * (eta + abs(a) + abs(b)) * dt / 2
    assert bound == pytest.approx(closed, abs=tol)
    if abs(a) + abs(b) >= eta:
        assert bound > eta  # the condition fails where the mismatch overpowers eta


def test_residual_is_exact_for_a_constant_input_over_the_period():
    # S_dot = -k S - eta sign(S_i) - rho with rho constant: S_(i+1) = S_i e^(-k dt) - (eta sw + rho)(1 - e^(-k dt)) / k.
    k, eta, dt = np.array([2.0, 15.0]), np.array([10.0, 3.0]), 0.002
    rng = np.random.default_rng(3)
    s0, rho = rng.normal(0.0, 0.1, (50, 2)), rng.normal(0.0, 5.0, (50, 2))
    decay = np.exp(-k * dt)
    s1 = s0 * decay - (eta * np.sign(s0) + rho) * (1 - decay) / k
    got = sliding_residual(np.stack([s0, s1], axis=1).reshape(-1, 2), dt, k, eta, 0.0)[::2]
    np.testing.assert_allclose(got, rho, rtol=0, atol=1e-9)  # S ~ 0.1 divided by 1 - e^(-k dt) ~ 4e-3: 1e-16 / 4e-3 per unit


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["smc", "afsmc", "ismc"])
def test_configured_switching_gains_meet_their_condition_over_the_design_class(controller):
    # The procedure itself (module doc of heli_afsmc.analysis.bounds: max LP(-sign(S) rho), rho
    # from the sliding dynamics), full 120 s flights of all 9 plants: the bound is a maximum over
    # the wind phases (40-80 s on x, y; 80-120 s on z), so a shorter flight would not see what sets it.
    cfg = ControllerConfig.from_file()
    b = evaluate(load_scenario(None), cfg, controller)
    need = b.bound + disturbance_vector(cfg)
    assert np.all(np.isfinite(need)), [c.status for c in b.corners]
    bad = {ch: (float(e), float(n)) for ch, e, n in zip(CHANNELS, gains(cfg, controller), need) if e < n}
    assert not bad, f"{controller}: eta below bound + D (eta, bound + D): {bad}"


def test_design_raises_eta_monotonically_and_stops_where_its_rule_holds():
    # Short flights and the nominal plant alone: this checks the iteration, not the gains (the
    # slow test above checks those on the whole class and flight).
    from heli_afsmc.analysis.bounds import design

    cfg = ControllerConfig.from_file()
    rounds = design(load_scenario(None).with_duration(17.0), cfg, "afsmc", {"nominal": {}}, max_rounds=3)
    etas = [r.eta for r in rounds]
    np.testing.assert_allclose(etas[0], design_eta(np.zeros(6), disturbance_vector(cfg)))
    for before, after in zip(etas, etas[1:]):
        assert np.all(after >= before)
    last = rounds[-1]
    if len(rounds) < 3:  # stopped before max_rounds: the rule holds at the eta it flew
        assert np.all(design_eta(last.bound, last.d) <= last.eta + 1e-9)
