"""The compiled controller arithmetic (heli_controller_node/kernel.py) against numpy formulas
of the same equations."""

import math

import numpy as np
import pytest

from heli_common.rotations import euler_from_quaternion, euler_rate_matrix, quaternion_from_euler
from heli_common.signals import Reference, VehicleState, measure
from heli_controller_node import BUILTIN_LAWS, kernel
from heli_controller_node.afsmc import AFSMC
from heli_controller_node.config import ControllerConfig
from heli_controller_node.fuzzy import FuzzyBasis
from heli_controller_node.law import OUT_FORCE, Loops, loop_bits
from heli_controller_node.registry import make_controller
from heli_controller_node.smc import SMC

# exp differs by at most 1 ulp between libm (the kernel) and numpy's SIMD routine, and the
# kernel sums 25 terms left to right where numpy sums pairwise: a few ulps relative per xi.
ULPS = 1e-14


def firing_strengths(fb: FuzzyBasis, e, ed) -> np.ndarray:
    """xi (3.39) of every channel, (c, n*n), from the compiled kernel."""
    xi = np.empty((fb.channels, fb.rules))
    kernel.fuzzy_basis(np.array(e, dtype=float), np.array(ed, dtype=float), fb.e_centers, fb.e_inv, fb.edot_centers, fb.edot_inv, xi)
    return xi


def numpy_basis(e, ed, ec, es, dc, ds):
    # Scaled by the inverse width, as the kernel does (a division would move the exponent by an
    # ulp, i.e. exp(-60) by ~60 ulps).
    a = (e.reshape(-1, 1) - ec) * (1.0 / es.reshape(-1, 1))
    b = (ed.reshape(-1, 1) - dc) * (1.0 / ds.reshape(-1, 1))
    la, lb = -0.5 * a * a, -0.5 * b * b
    la -= la.max(axis=1, keepdims=True)
    lb -= lb.max(axis=1, keepdims=True)
    w = (np.exp(la)[:, :, None] * np.exp(lb)[:, None, :]).reshape(len(e), -1)
    return w / w.sum(axis=1, keepdims=True)


@pytest.mark.parametrize("seed", range(5))
def test_fuzzy_kernel_equals_the_numpy_formula(seed):
    cfg = ControllerConfig.from_file()
    rng = np.random.default_rng(seed)
    e, ed = rng.normal(size=6) * 0.3, rng.normal(size=6) * 2.0
    ctrl = AFSMC(cfg)
    expect = numpy_basis(e, ed, cfg.afsmc.fuzzy_e_centers, np.asarray(cfg.afsmc.fuzzy_e_sigma), cfg.afsmc.fuzzy_edot_centers,
                         np.asarray(cfg.afsmc.fuzzy_edot_sigma))
    np.testing.assert_allclose(firing_strengths(ctrl.basis, e, ed), expect, rtol=ULPS, atol=1e-300)


def random_inputs(rng):
    x = VehicleState(rng.normal(size=3), rng.normal(size=3), rng.normal(size=3) * 0.3, rng.normal(size=3))
    ref = Reference(rng.normal(size=3), rng.normal(size=3), rng.normal(size=3), float(rng.normal()))
    return x, ref


@pytest.mark.parametrize("seed", range(5))
def test_one_afsmc_tick_equals_the_numpy_formulation(seed):
    # Errors (3.31-3.32), adaptation theta <- Proj(theta - dt gain S xi), approximation
    # f_hat = theta^T xi (3.40), written with numpy, against the kernel on the same state.
    cfg = ControllerConfig.from_file()
    rng = np.random.default_rng(seed)
    ctrl = AFSMC(cfg)
    ctrl.step(*random_inputs(rng))  # leave the filter somewhere non-trivial
    ctrl.theta[:] = rng.normal(size=ctrl.theta.shape)
    filt, theta0 = ctrl.filter.x.copy(), ctrl.theta.copy()
    x, ref = random_inputs(rng)
    out = ctrl.step(x, ref)
    gdot = euler_rate_matrix(x.attitude[0], x.attitude[1]) @ x.body_rates
    e = np.concatenate([ref.position - x.position, filt[0] - x.attitude])
    e[5] = (e[5] + math.pi) % (2 * math.pi) - math.pi
    ed = np.concatenate([ref.velocity - x.velocity, filt[1] - gdot])
    s = ed + ctrl.c * e
    np.testing.assert_allclose(out.diagnostics["gamma_dot"], gdot, rtol=ULPS, atol=1e-15)
    np.testing.assert_allclose(out.diagnostics["e"], e, rtol=ULPS, atol=1e-15)
    np.testing.assert_allclose(out.s, s, rtol=ULPS, atol=1e-14)
    xi = numpy_basis(e, ed, cfg.afsmc.fuzzy_e_centers, np.asarray(cfg.afsmc.fuzzy_e_sigma), cfg.afsmc.fuzzy_edot_centers,
                     np.asarray(cfg.afsmc.fuzzy_edot_sigma))
    bound = ctrl.theta_max.reshape(6, 1)
    theta = np.clip(theta0 - (s / cfg.rates.adaptation_hz).reshape(6, 1) * ctrl.gain.reshape(6, 1) * xi, -bound, bound)
    np.testing.assert_allclose(ctrl.theta, theta, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(out.f_hat, np.einsum("ij,ij->i", theta, xi), rtol=1e-12, atol=1e-13)


def test_loops_run_only_when_due():
    cfg = ControllerConfig.from_file()
    rng = np.random.default_rng(7)
    ctrl = AFSMC(cfg)
    ctrl.step(*random_inputs(rng))
    theta, f_hat = ctrl.theta.copy(), ctrl.f_hat.copy()
    ctrl.step(*random_inputs(rng), Loops(control=True, approximation=False, adaptation=False))
    np.testing.assert_array_equal(ctrl.theta, theta)
    np.testing.assert_array_equal(ctrl.f_hat, f_hat)
    ctrl.step(*random_inputs(rng), Loops(control=True, approximation=True, adaptation=False))
    np.testing.assert_array_equal(ctrl.theta, theta)
    assert not np.array_equal(ctrl.f_hat, f_hat)
    smc = SMC(cfg)
    for _ in range(3):
        smc.step(*random_inputs(rng))
    np.testing.assert_array_equal(smc.f_hat, 0.0)
    assert loop_bits(Loops(True, False, True)) == kernel.CONTROL | kernel.ADAPT


def test_measure_kernel_is_bit_identical_to_the_message_path():
    # The offline engine measures with the kernel, the graph through /heli/pose's quaternion.
    rng = np.random.default_rng(3)
    meas = np.empty(12)
    for _ in range(2000):
        s = rng.normal(size=12) * np.array([50] * 6 + [3.0] * 3 + [10] * 3)
        measure(s, meas)
        attitude = euler_from_quaternion(*quaternion_from_euler(s[6], s[7], s[8]))  # what pose() and pose_values() do
        np.testing.assert_array_equal(meas, np.concatenate([s[0:6], attitude, s[9:12]]))


@pytest.mark.parametrize("sigma,dead", [(0.0, 0.0), (0.5, 0.0), (0.0, 0.8), (0.5, 0.8)])
def test_robust_adaptation_sigma_modification_and_dead_zone(sigma, dead):
    # theta <- Proj(theta - dt (gain S xi [outside the dead zone] + sigma theta)), numpy against the kernel.
    cfg = ControllerConfig.from_file(overrides={"afsmc.sigma_modification": sigma, "afsmc.dead_zone_position": dead,
                                                "afsmc.dead_zone_attitude": dead})
    rng = np.random.default_rng(3)
    ctrl = AFSMC(cfg)
    ctrl.step(*random_inputs(rng))
    ctrl.theta[:] = rng.normal(size=ctrl.theta.shape)
    theta0 = ctrl.theta.copy()
    out = ctrl.step(*random_inputs(rng), Loops(control=True, approximation=False, adaptation=True))
    s = out.s.reshape(6, 1)
    learn = ~((dead > 0) & (np.abs(s) <= dead))
    if dead > 0:
        assert learn.any() and not learn.all()  # these inputs put some channels inside the zone, some outside
    dt = 1.0 / cfg.rates.adaptation_hz
    bound = ctrl.theta_max.reshape(6, 1)
    expect = np.clip(theta0 - np.where(learn, dt * s * ctrl.gain.reshape(6, 1) * ctrl.xi, 0.0) - dt * sigma * theta0, -bound, bound)
    np.testing.assert_allclose(ctrl.theta, expect, rtol=1e-12, atol=1e-14)
    if dead > 0:
        frozen = np.broadcast_to(~learn, theta0.shape)
        np.testing.assert_array_equal(ctrl.theta[frozen], np.clip(theta0 - dt * sigma * theta0, -bound, bound)[frozen])


def test_run_time_gains_keep_what_was_learned_and_new_fuzzy_sets_start_afresh():
    from dataclasses import replace

    from heli_controller_node.registry import reconfigured

    cfg = ControllerConfig.from_file()
    ctrl = AFSMC(cfg)
    rng = np.random.default_rng(3)
    for _ in range(5):
        ctrl.step(*random_inputs(rng))
    learned = ctrl.theta.copy()
    assert np.any(learned != 0.0)
    eta = replace(cfg.afsmc, eta_attitude=np.array([0.2, 0.2, 0.2]))
    same = reconfigured(ctrl, cfg.with_section("afsmc", eta))
    assert same is ctrl and list(same.eta[3:]) == [0.2, 0.2, 0.2]
    np.testing.assert_array_equal(same.theta, learned)  # the projection bound is unchanged: nothing is clipped
    fresh = reconfigured(ctrl, cfg.with_section("afsmc", replace(cfg.afsmc, fuzzy_e_sigma=np.asarray(cfg.afsmc.fuzzy_e_sigma) * 2.0)))
    assert fresh is not ctrl and not np.any(fresh.theta)
    assert isinstance(reconfigured(ctrl, replace(cfg, controller="smc")), SMC)


@pytest.mark.parametrize("error_x", [0.5, 5.0, 50.0])
def test_demanded_force_is_the_force_before_the_tilt_limiter(error_x):
    # The position loop's force m (a + g e3) with a = P_dd_d + c e_dot + k S + eta sw(S) (f_hat 0
    # for SMC); the attitude command points body z along it, clipped onto the tilt cone when its
    # tilt exceeds tilt_max: cos(tilt) = cos(phi_c) cos(theta_c) for ZYX angles at zero yaw.
    cfg = ControllerConfig.from_file()
    ctrl = SMC(cfg)
    zero = np.zeros(3)
    x = VehicleState(zero, zero, zero, zero)
    ref = Reference(np.array([error_x, 0.0, 0.0]), zero, zero, 0.0)
    out = ctrl.step(x, ref)
    s = ctrl.c[0] * error_x
    bl = cfg.smc.boundary_layer
    sw = min(max(s / bl, -1.0), 1.0) if bl > 0 else math.copysign(1.0, s)
    m, g = ctrl.params.m, ctrl.params.g
    expected = [m * (ctrl.k[0] * s + ctrl.eta[0] * sw), 0.0, m * g]
    np.testing.assert_allclose(out.demanded_force, expected, rtol=1e-15, atol=1e-12)
    demanded_tilt = math.atan2(expected[0], expected[2])
    cmd = out.diagnostics["attitude_command"]
    commanded_tilt = math.acos(math.cos(cmd[0]) * math.cos(cmd[1]))
    limit = math.radians(cfg.tilt_max_deg)
    # acos near 1 loses half the digits: 1e-7 rad covers it.
    assert commanded_tilt == pytest.approx(min(demanded_tilt, limit), abs=1e-7)


@pytest.mark.parametrize("name", BUILTIN_LAWS)
@pytest.mark.parametrize("error_x", [0.5, 50.0])
def test_every_law_writes_its_demanded_force_before_the_tilt_limiter(name, error_x):
    # The force is in the head every law shares (law.OUT_FORCE), written by the shared inversion:
    # for any law the commanded attitude puts body z along it, clipped onto the tilt cone, and its
    # z is at least the floor 0.1 m g. Same tolerance as above (acos near 1).
    cfg = ControllerConfig.from_file()
    ctrl = make_controller(cfg, name)
    zero = np.zeros(3)
    out = ctrl.step(VehicleState(zero, zero, zero, zero), Reference(np.array([error_x, 0.0, 0.0]), zero, zero, 0.0))
    f = out.demanded_force
    np.testing.assert_array_equal(f, ctrl.outputs[OUT_FORCE])
    assert np.all(np.isfinite(f)) and f[2] >= 0.1 * ctrl.params.m * ctrl.params.g * (1 - 1e-15)
    cmd = out.diagnostics["attitude_command"]
    commanded_tilt = math.acos(math.cos(cmd[0]) * math.cos(cmd[1]))
    assert commanded_tilt == pytest.approx(min(math.atan2(math.hypot(f[0], f[1]), f[2]), math.radians(cfg.tilt_max_deg)), abs=1e-7)
