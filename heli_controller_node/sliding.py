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

``sw`` is ``sign`` (boundary layer 0, the paper's laws) or ``sat(S / phi)``: inside the boundary layer
(``|S| < phi``) that is the linear gain ``eta / phi`` beside ``k``, so there a smooth law is a linear
controller of S with no switching.

``f_hat`` is the learned residual on top of the nominal model: zero for SMC, ``theta^T xi``
for AFSMC (3.40), with the adaptive law derived from (3.46)-(3.47) for ``e = x_d - x``:
``theta_dot = -(1/rho) S xi`` (ERRATA 6), projected onto ``|theta| <= theta_max``.

The three AFSMC loops - adaptation, approximation, control law - are separate parts of the
tick's kernel (:mod:`.kernel`), each switched on by a bit, so that they can run at separate
rates (Fig. 5); :meth:`SlidingController.step` runs the ones due at a tick in that fixed order,
after computing the tracking errors once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from heli_common.params import NOMINAL, HeliParams
from heli_common.signals import REFERENCE_SIZE, STATE_SIZE, Reference, VehicleState
from heli_controller_node import kernel
from heli_controller_node.command_filter import CommandFilter
from heli_controller_node.config import ControllerConfig, SwitchingGains
from heli_controller_node.fuzzy import FuzzyBasis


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
    demanded_force: np.ndarray = field(default_factory=lambda: np.zeros(3))  # world frame, N, before the tilt limiter


def loop_bits(loops: Loops) -> int:
    """``loops`` as the kernel's bit mask."""
    return ((kernel.CONTROL if loops.control else 0) | (kernel.APPROX if loops.approximation else 0)
            | (kernel.ADAPT if loops.adaptation else 0))


class SlidingController:
    """The hierarchical sliding-mode law shared by SMC and AFSMC.

    The arithmetic of a tick is :func:`heli_controller_node.kernel.step` (compiled); this
    object holds its gains (``law``), the command filter, the learned weights and ``f_hat``.

    Parameters
    ----------
    config : ControllerConfig
        Gains, filter, rates; each subclass takes its own switching gains from it.
    params : HeliParams
        The model the controller believes in (always the nominal Table 2).
    """

    name = "sliding"
    fuzzy = False

    def __init__(self, config: ControllerConfig, params: HeliParams = NOMINAL) -> None:
        self.params = params
        self.dt = 1.0 / config.rates.control_hz
        self.law_params = np.zeros(kernel.PARAMS_SIZE)
        self._init_basis(config)
        self.retune(config)
        self.filter = CommandFilter(config.filter_omega, self.dt, 3)
        self.f_hat = np.zeros(6)
        self.outputs = np.zeros(kernel.OUTPUTS_SIZE)
        self._meas = np.empty(STATE_SIZE)
        self._ref = np.empty(REFERENCE_SIZE)
        self._restart = True
        self._load_kernel()

    def _load_kernel(self) -> None:
        """Load the compiled tick (numba's disk cache, ~0.2 s once per process) now, on scratch
        copies of the state, so that the first real tick is not late (in a paced flight a late
        first command would trip the plant's failsafe)."""
        kernel.step(np.zeros(STATE_SIZE), np.zeros(REFERENCE_SIZE), kernel.RESTART | kernel.ADAPT | kernel.APPROX | kernel.CONTROL,
                    *(a.copy() for a in self.kernel_arguments()))

    def kernel_arguments(self) -> tuple:
        """:func:`kernel.step`'s arguments after ``loops``: this controller's gains, filter state and
        matrices, weights, approximation, fuzzy sets, basis and output buffers (updated in place by a tick)."""
        b, f = self.basis, self.filter
        return (self.law_params, f.x, f.transition, f.input_gain, self.theta, self.f_hat, b.e_centers, b.e_inv, b.edot_centers,
                b.edot_inv, self.xi, self.outputs)

    def take_restart(self) -> bool:
        """Whether the next tick restarts the command filter (its first tick), and clear that: for a caller that runs the tick itself."""
        restart, self._restart = self._restart, False
        return restart

    def _init_basis(self, config: ControllerConfig) -> None:
        # The base law has no fuzzy system: placeholders of the kernel's types, never read.
        self.basis = FuzzyBasis(np.zeros((6, 1)), np.ones(6), np.zeros((6, 1)), np.ones(6))
        self.theta = np.zeros((6, 1))
        self.xi = np.zeros((6, 1))

    def retune(self, config: ControllerConfig) -> None:
        """Take new gains (same rates), keeping the filter state and what was learned.

        The command filter's pole is fixed at construction: changing it needs a new controller."""
        self.config = config
        self.gains: SwitchingGains = getattr(config, self.name)  # config.smc or config.afsmc
        self.c = np.concatenate([config.c_position, config.c_attitude])
        self.k = np.concatenate([config.k_position, config.k_attitude])
        self.eta = np.concatenate([self.gains.eta_position, self.gains.eta_attitude])
        p, law = self.params, self.law_params
        law[kernel.C:kernel.C + 6] = self.c
        law[kernel.K:kernel.K + 6] = self.k
        law[kernel.ETA:kernel.ETA + 6] = self.eta
        law[kernel.BL] = self.gains.boundary_layer
        law[kernel.TAN_TILT] = math.tan(math.radians(config.tilt_max_deg))
        law[kernel.MASS], law[kernel.GRAV] = p.m, p.g
        law[kernel.IXX], law[kernel.IYY], law[kernel.IZZ], law[kernel.IXZ] = p.Ixx, p.Iyy, p.Izz, p.Ixz
        law[kernel.DT_ADAPT] = 1.0 / config.rates.adaptation_hz
        law[kernel.FUZZY] = 1.0 if self.fuzzy else 0.0

    def step_vector(self, meas: np.ndarray, ref: np.ndarray, loops: int) -> np.ndarray:
        """One tick on packed inputs (the engines' fast path).

        Parameters
        ----------
        meas : ndarray, shape (12,)
            Measured state, the state layout of :mod:`heli_common.signals`.
        ref : ndarray, shape (10,)
            The reference layout of :mod:`heli_common.signals`.
        loops : int
            Bit mask of the loops due (:func:`loop_bits`).

        Returns
        -------
        ndarray, shape (kernel.OUTPUTS_SIZE,)
            The controller's own output buffer (overwritten by the next call), read with
            ``kernel.OUT_U`` (U), ``OUT_E``, ``OUT_E_DOT``, ``OUT_S``, ``OUT_GAMMA_DOT``, ``OUT_ATTITUDE_COMMAND``, ``OUT_FORCE``.
        """
        if self._restart:
            loops |= kernel.RESTART
            self._restart = False
        kernel.step(meas, ref, loops, *self.kernel_arguments())
        return self.outputs

    def step(self, x: VehicleState, ref: Reference, loops: Loops = ALL_LOOPS) -> ControlOutput | None:
        """Run the loops due at this tick in the order adaptation, approximation, control."""
        out = self.step_vector(x.pack(self._meas), ref.pack(self._ref), loop_bits(loops))
        if not loops.control:
            return None
        errs = TrackingErrors(out[kernel.OUT_E].copy(), out[kernel.OUT_E_DOT].copy(), out[kernel.OUT_S].copy(), out[kernel.OUT_GAMMA_DOT].copy())
        return ControlOutput(out[kernel.OUT_U].copy(), errs, self.f_hat.copy(), out[kernel.OUT_ATTITUDE_COMMAND].copy(),
                             out[kernel.OUT_FORCE].copy())


class SMC(SlidingController):
    """Traditional sliding-mode control (3.34) on the nominal model, hierarchical."""

    name = "smc"


class AFSMC(SlidingController):
    """Adaptive fuzzy sliding-mode control (3.43) with the adaptive law from (3.46)-(3.47).

    Windup guard (``afsmc.freeze_outside_domain``, off by default: the paper's law): the weights
    of a channel are held while its ``|S|`` exceeds ``S_max = max |e_dot centre| + c max |e centre|``,
    the sliding variable at the edge of the fuzzy sets. The fuzzy system's approximation bound
    ``eps_N`` of (3.48) holds on that compact domain only, so the Lyapunov argument of
    (3.46)-(3.47) says nothing outside it; inside it the law is unchanged, and outside it theta is
    constant (still within the projection's box), so the parameter error stays bounded. What it
    guards against is measured: with a rate-limited servo the tail servo cannot follow, ``S_psi``
    leaves the domain and the yaw weights, integrating an error the actuator cannot remove,
    drive the loop into a growing limit cycle (``tests/test_adaptation_guard.py``).

    Parameters
    ----------
    config : ControllerConfig
    params : HeliParams
    adaptation_sign : float
        +1 for the law derived from the Lyapunov function (``theta_dot = -(1/rho) S xi``);
        -1 reverses it. Only tests use -1, to show that the derived sign is the stable one.
    """

    name = "afsmc"
    fuzzy = True

    def __init__(self, config: ControllerConfig, params: HeliParams = NOMINAL, adaptation_sign: float = 1.0) -> None:
        self.adaptation_sign = adaptation_sign
        super().__init__(config, params)

    def _init_basis(self, config: ControllerConfig) -> None:
        self.basis = FuzzyBasis(config.fuzzy_e_centers, config.fuzzy_e_sigma, config.fuzzy_edot_centers, config.fuzzy_edot_sigma)
        if self.basis.channels != 6:
            raise ValueError(f"fuzzy sets: need 6 channels, got {self.basis.channels}")
        self.theta = np.zeros((6, self.basis.rules))
        self.xi = np.zeros((6, self.basis.rules))

    def fuzzy_domain_s(self) -> np.ndarray:
        """``|S|`` (6,) at the edge of each channel's fuzzy domain: ``max |e_dot centre| + c max |e centre|``."""
        b = self.basis
        return np.abs(b.edot_centers).max(axis=1) + self.c * np.abs(b.e_centers).max(axis=1)

    def retune(self, config: ControllerConfig) -> None:
        """New gains and adaptation gains/bounds; the weights are kept (then projected on the new bound).
        The fuzzy sets are fixed at construction."""
        super().retune(config)
        self.gain = np.array([config.gain_position] * 3 + [config.gain_attitude] * 3) * self.adaptation_sign
        self.theta_max = np.array([config.theta_max_position] * 3 + [config.theta_max_attitude] * 3)
        self.law_params[kernel.GAIN:kernel.GAIN + 6] = self.gain
        self.law_params[kernel.THETA_MAX:kernel.THETA_MAX + 6] = self.theta_max
        self.law_params[kernel.SIGMA_MOD] = config.sigma_modification
        self.law_params[kernel.DEAD_ZONE:kernel.DEAD_ZONE + 6] = [config.dead_zone_position] * 3 + [config.dead_zone_attitude] * 3
        self.law_params[kernel.S_FREEZE:kernel.S_FREEZE + 6] = self.fuzzy_domain_s() if config.freeze_outside_domain else 0.0
        np.clip(self.theta, -self.theta_max.reshape(6, 1), self.theta_max.reshape(6, 1), out=self.theta)


def make_controller(config: ControllerConfig, name: str | None = None, params: HeliParams = NOMINAL) -> SlidingController:
    """The controller called ``name`` (default: ``config.controller``)."""
    cls = {"afsmc": AFSMC, "smc": SMC}.get(name or config.controller)
    if cls is None:
        raise ValueError(f"controller: unknown {name or config.controller!r}; choose afsmc or smc")
    return cls(config, params)


def reconfigured(controller: SlidingController, config: ControllerConfig) -> SlidingController:
    """``controller`` under ``config``, changed at run time (the node's parameters): new gains keep
    the filter state and the learned weights (:meth:`SlidingController.retune`); a new controller
    type, command-filter pole or fuzzy sets need a fresh controller, which is returned instead."""
    old = controller.config
    fresh = (config.controller != old.controller or config.filter_omega != old.filter_omega
             or any(not np.array_equal(getattr(config, n), getattr(old, n))
                    for n in ("fuzzy_e_centers", "fuzzy_edot_centers", "fuzzy_e_sigma", "fuzzy_edot_sigma")))
    if fresh:
        return make_controller(config)
    controller.retune(config)
    return controller
