"""Full model (2.1-2.9): kinematics, trim mismatch, integrator order."""

import math

import numpy as np
import pytest

from heli_common.params import NOMINAL
from heli_common.rotations import euler_from_quaternion, euler_rate_matrix, quaternion_from_euler
from heli_common.signals import initial_state
from heli_inverter_node.inverter import hover_trim
from heli_sim_node.actuators import ideal_arguments
from heli_sim_node.dynamics import derivative, forces_into, pack, rk4_steps
from heli_sim_node.wind import WIND_CODES, wind_acceleration

from .reference_plant import HelicopterPlant, euler_rate_matrix_dot, euler_rate_matrix_inverse, rotation_matrix

ANGLES = [(0.0, 0.0, 0.0), (0.3, -0.2, 1.0), (-1.0, 1.2, -2.5), (0.7, 0.4, 3.0)]


@pytest.mark.parametrize("phi,theta,psi", ANGLES)
def test_rotation_is_orthonormal_and_quaternion_round_trips(phi, theta, psi):
    r = rotation_matrix(phi, theta, psi)
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-15)
    assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-14)
    np.testing.assert_allclose(euler_from_quaternion(*quaternion_from_euler(phi, theta, psi)), (phi, theta, psi), atol=1e-12)


@pytest.mark.parametrize("phi,theta,psi", ANGLES)
def test_euler_rate_matrix_matches_rotation_derivative(phi, theta, psi):
    # R_dot = R S(omega) (2.3): finite-difference R along gamma_dot = H omega.
    w = np.array([0.3, -0.5, 0.8])
    h = euler_rate_matrix(phi, theta)
    np.testing.assert_allclose(euler_rate_matrix_inverse(phi, theta) @ h, np.eye(3), atol=1e-12)
    gd = h @ w
    eps = 1e-6
    rp = rotation_matrix(*(np.array([phi, theta, psi]) + eps * gd))
    rm = rotation_matrix(*(np.array([phi, theta, psi]) - eps * gd))
    r_dot = (rp - rm) / (2 * eps)
    s = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
    # Central difference: error O(eps^2) ~ 1e-12, relative to O(1) entries.
    np.testing.assert_allclose(r_dot, rotation_matrix(phi, theta, psi) @ s, atol=1e-8)
    hd = euler_rate_matrix_dot(phi, theta, gd[0], gd[1])
    fd = (euler_rate_matrix(phi + eps * gd[0], theta + eps * gd[1]) - euler_rate_matrix(phi - eps * gd[0], theta - eps * gd[1])) / (2 * eps)
    np.testing.assert_allclose(hd, fd, atol=1e-7)


def test_hover_trim_leaves_the_unmodelled_lateral_force():
    # ERRATA: at the simplified model's hover trim the full plant sees ~5 N sideways (Tt).
    f = np.empty(10)  # the compiled model's [F (3) N, Q (3) N m, Tm, Tt, Qm, Qt]
    forces_into(pack(NOMINAL), np.array(hover_trim()), f)
    assert f[6] == pytest.approx(NOMINAL.m * NOMINAL.g, rel=1e-9)
    assert 3.0 < abs(f[1]) < 6.0
    assert f[2] == pytest.approx(f[6], rel=1e-3)


def test_free_fall_without_thrust():
    d = derivative(NOMINAL, initial_state((0, 0, 10)), (0.0, 0.0, 0.0, 0.0))
    assert d[5] == pytest.approx(-NOMINAL.g)
    assert d[3] == 0.0 and d[4] == 0.0


def test_rk4_is_fourth_order():
    # Integrate 0.5 s of a tumbling, thrusting vehicle with dt and dt/2 against dt/8.
    ua = (0.95, 2.0, 0.05, -0.03)
    s0 = [0, 0, 0, 1.0, -0.5, 0.2, 0.1, -0.1, 0.3, 1.0, -0.7, 0.5]
    # The product's kernel (rates are integer Hz: 50, 100 and 800 steps per second, from t = 40.5 s, in the wind).
    def run(rate):
        s = np.array(s0, dtype=float)
        rk4_steps(s, np.array(ua), int(rate // 2), int(40.5 * rate), rate, pack(NOMINAL), WIND_CODES["paper"], np.empty((0, 12)),
                  np.empty((0, 3)), *ideal_arguments())
        return s
    ref = run(800)
    e1 = np.abs(run(50) - ref).max()
    e2 = np.abs(run(100) - ref).max()
    # Halving the step divides the error by ~2^4; 10 leaves room for the reference's own error.
    assert e1 / e2 > 10


def test_wind_follows_eq_5_50():
    assert wind_acceleration(30.0) == (0.0, 0.0, 0.0)
    assert wind_acceleration(40.5) == pytest.approx((1.0, 1.0, 0.0))
    assert wind_acceleration(80.5) == pytest.approx((0.0, 0.0, 1.0))
    assert wind_acceleration(60.5, "none") == (0.0, 0.0, 0.0)
    assert wind_acceleration(121.0) == (0.0, 0.0, 0.0)
    assert math.isclose(wind_acceleration(100.25)[2], math.sin(math.pi * 100.25))


def test_full_model_hover_trim_is_an_equilibrium():
    from heli_sim_node.trim import full_hover_trim

    ua, (phi, theta) = full_hover_trim(NOMINAL)
    d = derivative(NOMINAL, [0, 0, 10, 0, 0, 0, phi, theta, 0, 0, 0, 0], ua)
    np.testing.assert_allclose(d[3:6] + d[9:12], 0.0, atol=1e-9)
    # The equilibrium leans into the tail-rotor thrust: a few degrees of roll.
    assert 0.02 < abs(phi) < 0.1


@pytest.mark.parametrize("wind", ["paper", "none"])
def test_compiled_plant_is_bit_identical_to_the_reference_oracle(wind):

    plant = HelicopterPlant(NOMINAL.scaled({"m": 1.1, "Cm3": 0.9}))
    ua = (0.95, 2.0, 0.05, -0.03)
    s0 = [3, -2, 0, 1.0, -0.5, 0.2, 0.1, -0.1, 0.3, 1.0, -0.7, 0.5]
    ref = [list(s0)]
    for i in range(600):  # 0.6 s across the 40 s wind onset
        ref.append(plant.step(ref[-1], ua, lambda t: wind_acceleration(t, wind), (39700 + i) / 1000))
    s = np.array(s0, dtype=float)
    out = np.empty((600, 12))
    rk4_steps(s, np.array(ua), 600, 39700, 1000, pack(plant.params), WIND_CODES[wind], out, np.empty((0, 3)), *ideal_arguments())
    np.testing.assert_array_equal(out, np.array(ref[1:]))
    np.testing.assert_array_equal(s, ref[-1])
