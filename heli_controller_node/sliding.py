"""Hierarchical sliding-mode controllers for the underactuated helicopter: SMC and AFSMC.

The affine model (2.26) has a 6x4 input matrix g(gamma), so g^-1 of (3.34)/(3.43) does not
exist (ERRATA, gaps). Both controllers therefore use the same two-loop structure:

* Position loop, per axis i: ``S = e_dot + c e`` with ``e = P_d - P`` (3.31-3.32) and the
  desired acceleration ``a = P_dd_d + c e_dot + k S + eta sw(S) - f_hat`` (3.34 / 3.43 with
  the nominal ``f = -g e3`` moved to the force). The desired force ``m (a + g e3)``, tilt
  limited, gives ``Tm`` (projected on the current body z axis) and the desired roll and pitch.
* Attitude loop, per Euler angle: the desired attitude passes a third-order command filter for
  its derivatives; ``S = e_dot + c e`` and ``gamma_dd_cmd = gamma_dd_d + c e_dot + k S +
  eta sw(S) - f_hat``; then ``omega_dot = H^-1 (gamma_dd_cmd - H_dot omega)`` and
  ``Q = J omega_dot + omega x J omega`` inverts the nominal part of (2.22)/(2.28).

``f_hat`` is the learned residual on top of the nominal model: zero for SMC, ``theta^T xi``
for AFSMC (3.40), with the adaptive law derived from (3.46)-(3.47) for ``e = x_d - x``:
``theta_dot = -(1/rho) S xi`` (ERRATA 6), projected onto ``|theta| <= theta_max``.

The three AFSMC loops - adaptation, approximation, control law - are separate methods so
that they can run at separate rates (Fig. 5); :meth:`SlidingController.step` runs the ones
due at a tick in that fixed order, after computing the tracking errors once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from heli_common.params import NOMINAL, HeliParams
from heli_common.rotations import euler_from_quaternion, euler_rate_matrix, quaternion_from_euler
from heli_controller_node.command_filter import CommandFilter
from heli_controller_node.config import ControllerConfig, SwitchingGains
from heli_controller_node.fuzzy import FuzzyBasis
from trajectory_node.reference import Reference


@dataclass(frozen=True)
class VehicleState:
    """Measured state: world position (m), world velocity (m/s), ZYX attitude (rad), body rates (rad/s)."""

    position: np.ndarray
    velocity: np.ndarray
    attitude: np.ndarray
    body_rates: np.ndarray

    @classmethod
    def from_vector(cls, s) -> VehicleState:
        """From a plant state (12,). The attitude passes through the unit quaternion, exactly as it
        does on ``/heli/pose``, so that the offline engine and the graph see identical inputs."""
        s = np.asarray(s, dtype=float)
        att = np.array(euler_from_quaternion(*quaternion_from_euler(s[6], s[7], s[8])))
        return cls(s[0:3], s[3:6], att, s[9:12])


@dataclass(frozen=True)
class Loops:
    """Which loops run at a tick."""

    control: bool = True
    approximation: bool = True
    adaptation: bool = True


ALL_LOOPS = Loops()


@dataclass
class TrackingErrors:
    """Errors and sliding variables of the six channels ``[x, y, z, phi, theta, psi]``."""

    e: np.ndarray  # (6,)
    e_dot: np.ndarray  # (6,)
    s: np.ndarray  # (6,)
    gamma_dot: np.ndarray  # (3,) measured Euler rates


@dataclass
class ControlOutput:
    """Virtual control ``U = [Tm, Q1, Q2, Q3]`` (N, N m) and what produced it."""

    u: np.ndarray
    errors: TrackingErrors
    f_hat: np.ndarray
    attitude_command: np.ndarray = field(default_factory=lambda: np.zeros(3))


def wrap_angle(a):
    """Wrap to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class SlidingController:
    """The hierarchical sliding-mode law shared by SMC and AFSMC.

    Parameters
    ----------
    config : ControllerConfig
        Gains, filter, rates.
    gains : SwitchingGains
        The controller's own eta and boundary layer.
    params : HeliParams
        The model the controller believes in (always the nominal Table 2).
    """

    name = "sliding"

    def __init__(self, config: ControllerConfig, gains: SwitchingGains, params: HeliParams = NOMINAL) -> None:
        self.params = params
        self.dt = 1.0 / config.rates.control_hz
        self.retune(config)
        p = params
        self.J = np.array([[p.Ixx, 0.0, -p.Ixz], [0.0, p.Iyy, 0.0], [-p.Ixz, 0.0, p.Izz]])
        self.filter = CommandFilter(config.filter_omega, self.dt, 3)
        self.f_hat = np.zeros(6)
        self._started = False

    def _gains_of(self, config: ControllerConfig) -> SwitchingGains:
        return config.smc if self.name == "smc" else config.afsmc

    def retune(self, config: ControllerConfig) -> None:
        """Take new gains (same rates), keeping the filter state and what was learned.

        The command filter's pole is fixed at construction: changing it needs a new controller."""
        self.config = config
        self.gains = self._gains_of(config)
        self.c = np.concatenate([config.c_position, config.c_attitude])
        self.k = np.concatenate([config.k_position, config.k_attitude])
        self.eta = np.concatenate([self.gains.eta_position, self.gains.eta_attitude])
        self.tan_tilt = math.tan(math.radians(config.tilt_max_deg))

    def reset(self) -> None:
        """Forget the filter state and the learned residual (restart from the initial weights)."""
        self.f_hat = np.zeros(6)
        self._started = False

    # -- the three loops -------------------------------------------------------------------

    def errors(self, x: VehicleState, ref: Reference) -> TrackingErrors:
        """Tracking errors ``e = x_d - x`` (3.31) and surfaces ``S = e_dot + c e`` (3.32)."""
        if not self._started:
            self.filter.reset(np.array([x.attitude[0], x.attitude[1], x.attitude[2]]))
            self._started = True
        gamma_dot = euler_rate_matrix(x.attitude[0], x.attitude[1]) @ x.body_rates
        e = np.empty(6)
        ed = np.empty(6)
        e[:3] = ref.position - x.position
        ed[:3] = ref.velocity - x.velocity
        e[3:] = self.filter.value - x.attitude
        e[5] = wrap_angle(e[5])
        ed[3:] = self.filter.rate - gamma_dot
        return TrackingErrors(e, ed, ed + self.c * e, gamma_dot)

    def adapt(self, err: TrackingErrors, dt: float) -> None:
        """Adaptation loop: nothing to adapt in the base law."""

    def approximate(self, err: TrackingErrors) -> None:
        """Approximation loop: the base law's residual estimate stays zero."""

    def control(self, x: VehicleState, ref: Reference, err: TrackingErrors) -> ControlOutput:
        """Control loop: U from the current errors and ``f_hat``, then advance the command filter."""
        p = self.params
        bl = self.gains.boundary_layer
        sw = np.clip(err.s / bl, -1.0, 1.0) if bl > 0.0 else np.sign(err.s)
        v = self.c * err.e_dot + self.k * err.s + self.eta * sw - self.f_hat
        # Position loop -> desired force (world frame), tilt-limited.
        fx, fy, fz = (p.m * (ref.acceleration + v[:3])).tolist()
        fz += p.m * p.g
        fz = max(fz, 0.1 * p.m * p.g)
        h = math.hypot(fx, fy)
        hmax = fz * self.tan_tilt
        if h > hmax:
            fx, fy = fx * hmax / h, fy * hmax / h
        phi, theta, psi = x.attitude.tolist()
        cf, sf, ct, st = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
        cp, sp = math.cos(psi), math.sin(psi)
        r3 = (cf * cp * st + sf * sp, cf * sp * st - sf * cp, ct * cf)
        tm = fx * r3[0] + fy * r3[1] + fz * r3[2]
        # Desired roll/pitch: body z along the force, with the desired yaw.
        norm = math.sqrt(fx * fx + fy * fy + fz * fz)
        zx, zy, zz = fx / norm, fy / norm, fz / norm
        cy, sy = math.cos(ref.yaw), math.sin(ref.yaw)
        zx, zy = cy * zx + sy * zy, -sy * zx + cy * zy
        phi_c = math.atan2(-zy, math.hypot(zx, zz))
        theta_c = math.atan2(zx, zz)
        # Attitude loop -> Q = J omega_dot + omega x J omega, omega_dot = H^-1 (gdd - H_dot omega).
        # Scalar on purpose: the 3x3 products are cheaper than numpy calls at this size.
        g1, g2, g3 = (self.filter.acceleration + v[3:]).tolist()
        wp, wq, wr = x.body_rates.tolist()
        phid, thd = float(err.gamma_dot[0]), float(err.gamma_dot[1])
        tt, sec = st / ct, 1.0 / ct
        sec2 = sec * sec
        # H_dot omega (rows of euler_rate_matrix_dot; its first column is zero).
        hw1 = (phid * tt * cf + thd * sf * sec2) * wq + (-phid * tt * sf + thd * cf * sec2) * wr
        hw2 = -phid * sf * wq - phid * cf * wr
        hw3 = (phid * cf * sec + thd * sf * st * sec2) * wq + (-phid * sf * sec + thd * cf * st * sec2) * wr
        b1, b2, b3 = g1 - hw1, g2 - hw2, g3 - hw3
        # H^-1 = [[1, 0, -s(theta)], [0, c(phi), s(phi) c(theta)], [0, -s(phi), c(phi) c(theta)]].
        a1 = b1 - st * b3
        a2 = cf * b2 + sf * ct * b3
        a3 = -sf * b2 + cf * ct * b3
        ixx, iyy, izz, ixz = p.Ixx, p.Iyy, p.Izz, p.Ixz
        jx, jy, jz = ixx * wp - ixz * wr, iyy * wq, -ixz * wp + izz * wr
        q1 = ixx * a1 - ixz * a3 + (wq * jz - wr * jy)
        q2 = iyy * a2 + (wr * jx - wp * jz)
        q3 = -ixz * a1 + izz * a3 + (wp * jy - wq * jx)
        # Advance the filter towards the new command (yaw unwrapped next to the filter's value).
        psi_c = self.filter.value[2] + wrap_angle(ref.yaw - self.filter.value[2])
        command = np.array([phi_c, theta_c, psi_c])
        self.filter.advance(command)
        return ControlOutput(np.array([tm, q1, q2, q3]), err, self.f_hat.copy(), command)

    def step(self, x: VehicleState, ref: Reference, loops: Loops = ALL_LOOPS) -> ControlOutput | None:
        """Run the loops due at this tick in the order adaptation, approximation, control."""
        err = self.errors(x, ref)
        if loops.adaptation:
            self.adapt(err, 1.0 / self.config.rates.adaptation_hz)
        if loops.approximation:
            self.approximate(err)
        if loops.control:
            return self.control(x, ref, err)
        return None


class SMC(SlidingController):
    """Traditional sliding-mode control (3.34) on the nominal model, hierarchical."""

    name = "smc"

    def __init__(self, config: ControllerConfig, params: HeliParams = NOMINAL) -> None:
        super().__init__(config, config.smc, params)

    def _gains_of(self, config: ControllerConfig) -> SwitchingGains:
        return config.smc


class AFSMC(SlidingController):
    """Adaptive fuzzy sliding-mode control (3.43) with the adaptive law from (3.46)-(3.47).

    Parameters
    ----------
    config : ControllerConfig
    params : HeliParams
    adaptation_sign : float
        +1 for the law derived from the Lyapunov function (``theta_dot = -(1/rho) S xi``);
        -1 reverses it. Only tests use -1, to show that the derived sign is the stable one.
    """

    name = "afsmc"

    def __init__(self, config: ControllerConfig, params: HeliParams = NOMINAL, adaptation_sign: float = 1.0) -> None:
        self.adaptation_sign = adaptation_sign
        super().__init__(config, config.afsmc, params)
        self.basis = FuzzyBasis(config.fuzzy_e_centers, config.fuzzy_e_sigma, config.fuzzy_edot_centers, config.fuzzy_edot_sigma)
        self.theta = np.zeros((6, self.basis.rules))

    def _gains_of(self, config: ControllerConfig) -> SwitchingGains:
        return config.afsmc

    def retune(self, config: ControllerConfig) -> None:
        """New gains and adaptation gains/bounds; the weights are kept (then projected on the new bound).
        The fuzzy sets are fixed at construction."""
        super().retune(config)
        self.gain = np.array([config.gain_position] * 3 + [config.gain_attitude] * 3).reshape(6, 1) * self.adaptation_sign
        self.theta_max = np.array([config.theta_max_position] * 3 + [config.theta_max_attitude] * 3).reshape(6, 1)
        if hasattr(self, "theta"):
            np.clip(self.theta, -self.theta_max, self.theta_max, out=self.theta)

    def reset(self) -> None:
        super().reset()
        self.theta = np.zeros((6, self.basis.rules))

    def adapt(self, err: TrackingErrors, dt: float) -> None:
        """theta <- Proj(theta - dt (1/rho) S xi)."""
        xi = self.basis(err.e, err.e_dot)
        self.theta -= (dt * err.s).reshape(6, 1) * self.gain * xi
        np.clip(self.theta, -self.theta_max, self.theta_max, out=self.theta)

    def approximate(self, err: TrackingErrors) -> None:
        """f_hat = theta^T xi(x), per channel (3.40)."""
        xi = self.basis(err.e, err.e_dot)
        self.f_hat = np.einsum("ij,ij->i", self.theta, xi)


def make_controller(config: ControllerConfig, name: str | None = None, params: HeliParams = NOMINAL) -> SlidingController:
    """The controller called ``name`` (default: ``config.controller``)."""
    name = name or config.controller
    if name == "afsmc":
        return AFSMC(config, params)
    if name == "smc":
        return SMC(config, params)
    raise ValueError(f"controller: unknown {name!r}; choose afsmc or smc")
