"""Test oracle: the full model (2.1)-(2.9) with rotor maps (2.15)-(2.16) and RK4, in plain Python.

The product's one implementation is the compiled :mod:`heli_sim_node.dynamics`; this readable
transcription of the same equations is kept only to check it bit for bit (tests/test_plant.py).

State vector (12,): ``[x, y, z, u, v, w, phi, theta, psi, p, q, r]`` with position P and
velocity V in the world frame (z up, m and m/s), ZYX Euler angles gamma (rad) and body rates
omega (rad/s). Input: the actual controls ``Ua = [theta_m, theta_t, a_s, b_s]`` (rad), held
constant over each integration step. Disturbance: a world-frame acceleration d (m/s^2).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from heli_common.params import NOMINAL, HeliParams
from heli_common.rotor import rotor_thrust, rotor_torque

STATE_SIZE = 12
STATE_NAMES: tuple[str, ...] = ("x", "y", "z", "u", "v", "w", "phi", "theta", "psi", "p", "q", "r")


@dataclass(frozen=True)
class RotorForces:
    """Body-frame force F (2.8) and torque Q (2.9) of the full model, with the rotor outputs."""

    force: np.ndarray  # (3,) N, body frame
    torque: np.ndarray  # (3,) N m, body frame
    Tm: float
    Tt: float
    Qm: float
    Qt: float


def rotor_forces(params: HeliParams, ua: Sequence[float]) -> RotorForces:
    """Evaluate the full-model force (2.8) and torque (2.9) for actuator commands ``ua``."""
    fx, fy, fz, l_, m_, n_, tm, tt, qm, qt = _forces(params, ua[0], ua[1], ua[2], ua[3])
    return RotorForces(np.array([fx, fy, fz]), np.array([l_, m_, n_]), tm, tt, qm, qt)


def _forces(p: HeliParams, th_m: float, th_t: float, a_s: float, b_s: float):
    tm = rotor_thrust(p.Cm1, p.Cm3, th_m)
    tt = rotor_thrust(p.Ct1, p.Ct3, th_t)
    qm = rotor_torque(p.Cqm, p.Dqm, tm)
    qt = rotor_torque(p.Cqt, p.Dqt, tt)
    sa, ca = math.sin(a_s), math.cos(a_s)
    sb, cb = math.sin(b_s), math.cos(b_s)
    fx = tm * sa
    fy = -tm * sb + tt
    fz = tm * cb * ca
    l_ = tm * p.hm * sb + p.Lb * b_s + tt * p.ht + qm * sa
    m_ = tm * p.lm + tm * p.hm * sa + p.Ma * a_s + qt - qm * sb
    n_ = -tm * p.lm * sb - tt * p.lt + qm * ca * cb
    return fx, fy, fz, l_, m_, n_, tm, tt, qm, qt


class HelicopterPlant:
    """Full nonlinear model integrated with classical RK4 at a fixed step.

    Parameters
    ----------
    params : HeliParams
        The plant's (possibly perturbed) parameters.
    dt : float
        Integration step, s (1 / physics rate).
    """

    def __init__(self, params: HeliParams = NOMINAL, dt: float = 1e-3) -> None:
        if not (dt > 0.0 and math.isfinite(dt)):
            raise ValueError(f"plant step must be positive and finite, got {dt!r}")
        self.params = params
        self.dt = dt
        p = params
        det = p.Ixx * p.Izz - p.Ixz * p.Ixz
        if det <= 0.0:
            raise ValueError("inertia matrix is not positive definite")
        # J = [[Ixx, 0, -Ixz], [0, Iyy, 0], [-Ixz, 0, Izz]]; its inverse in closed form.
        self._ji = (p.Izz / det, p.Ixz / det, 1.0 / p.Iyy, p.Ixx / det)

    def derivative(self, s: Sequence[float], ua: Sequence[float], d: Sequence[float]) -> list[float]:
        """State derivative of eqs (2.1)-(2.4) for state ``s`` (12,), controls ``ua`` (4,), wind ``d`` (3,)."""
        p = self.params
        fx, fy, fz, l_, m_, n_ = _forces(p, ua[0], ua[1], ua[2], ua[3])[:6]
        return self._derivative(s, fx, fy, fz, l_, m_, n_, d)

    def _derivative(self, s, fx, fy, fz, l_, m_, n_, d) -> list[float]:
        p = self.params
        phi, th, psi, wp, wq, wr = s[6], s[7], s[8], s[9], s[10], s[11]
        cf, sf = math.cos(phi), math.sin(phi)
        ct, st = math.cos(th), math.sin(th)
        cp, sp = math.cos(psi), math.sin(psi)
        inv_m = 1.0 / p.m
        # Eq 2.2: m V_dot = -m g e3 + R(gamma) F + m d.
        ax = (ct * cp * fx + (cp * st * sf - cf * sp) * fy + (cf * cp * st + sf * sp) * fz) * inv_m + d[0]
        ay = (ct * sp * fx + (sp * st * sf + cf * cp) * fy + (cf * sp * st - sf * cp) * fz) * inv_m + d[1]
        az = (-st * fx + ct * sf * fy + ct * cf * fz) * inv_m - p.g + d[2]
        # Eq 2.3 in Euler angles: gamma_dot = H(gamma) omega (ERRATA 3).
        tmp = sf * wq + cf * wr
        phi_d = wp + st / ct * tmp
        th_d = cf * wq - sf * wr
        psi_d = tmp / ct
        # Eq 2.4: J omega_dot = -omega x J omega + Q.
        jx = p.Ixx * wp - p.Ixz * wr
        jy = p.Iyy * wq
        jz = -p.Ixz * wp + p.Izz * wr
        bx = l_ - (wq * jz - wr * jy)
        by = m_ - (wr * jx - wp * jz)
        bz = n_ - (wp * jy - wq * jx)
        a11, a13, a22, a33 = self._ji
        return [
            s[3], s[4], s[5], ax, ay, az, phi_d, th_d, psi_d,
            a11 * bx + a13 * bz, a22 * by, a13 * bx + a33 * bz,
        ]

    def step(self, s: Sequence[float], ua: Sequence[float], wind: Callable[[float], Sequence[float]], t: float) -> list[float]:
        """One RK4 step of length ``dt`` from time ``t`` with ``ua`` held (zero-order hold).

        The rotor force and torque depend on ``ua`` only, so they are evaluated once per step.
        The wind is evaluated at ``t``, ``t + dt/2`` and ``t + dt``.
        """
        h = self.dt
        fx, fy, fz, l_, m_, n_ = _forces(self.params, ua[0], ua[1], ua[2], ua[3])[:6]
        d0 = wind(t)
        dm = wind(t + 0.5 * h)
        d1 = wind(t + h)
        f = self._derivative
        k1 = f(s, fx, fy, fz, l_, m_, n_, d0)
        s2 = [s[i] + 0.5 * h * k1[i] for i in range(STATE_SIZE)]
        k2 = f(s2, fx, fy, fz, l_, m_, n_, dm)
        s3 = [s[i] + 0.5 * h * k2[i] for i in range(STATE_SIZE)]
        k3 = f(s3, fx, fy, fz, l_, m_, n_, dm)
        s4 = [s[i] + h * k3[i] for i in range(STATE_SIZE)]
        k4 = f(s4, fx, fy, fz, l_, m_, n_, d1)
        c = h / 6.0
        return [s[i] + c * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]) for i in range(STATE_SIZE)]


def initial_state(position: Sequence[float], yaw: float = 0.0) -> list[float]:
    """A state at rest at ``position`` (m, world) with level attitude and yaw ``yaw`` (rad)."""
    return [float(position[0]), float(position[1]), float(position[2]), 0.0, 0.0, 0.0, 0.0, 0.0, float(yaw), 0.0, 0.0, 0.0]


# -- kinematics (2.5), (2.25): readable forms the tests check the compiled code's inline ones against --


def rotation_matrix(phi: float, theta: float, psi: float) -> np.ndarray:
    """Body -> world rotation R(gamma) of eq (2.5), shape (3, 3)."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    return np.array(
        [
            [ct * cp, cp * st * sf - cf * sp, cf * cp * st + sf * sp],
            [ct * sp, sp * st * sf + cf * cp, cf * sp * st - sf * cp],
            [-st, ct * sf, ct * cf],
        ]
    )


def euler_rate_matrix_inverse(phi: float, theta: float) -> np.ndarray:
    """H(gamma)^-1: ``omega = H^-1 gamma_dot``, shape (3, 3)."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    return np.array(
        [
            [1.0, 0.0, -st],
            [0.0, cf, sf * ct],
            [0.0, -sf, cf * ct],
        ]
    )


def euler_rate_matrix_dot(phi: float, theta: float, phi_dot: float, theta_dot: float) -> np.ndarray:
    """Time derivative of H(gamma) along ``(phi_dot, theta_dot)``, shape (3, 3)."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    tt = st / ct
    sec2 = 1.0 / (ct * ct)
    return np.array(
        [
            [0.0, phi_dot * tt * cf + theta_dot * sf * sec2, -phi_dot * tt * sf + theta_dot * cf * sec2],
            [0.0, -phi_dot * sf, -phi_dot * cf],
            [0.0, phi_dot * cf / ct + theta_dot * sf * st * sec2, -phi_dot * sf / ct + theta_dot * cf * st * sec2],
        ]
    )
