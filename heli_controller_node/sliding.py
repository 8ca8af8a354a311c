"""The hierarchical sliding-mode family (SMC, AFSMC, ISMC): the law object they share.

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

``f_hat`` is the learned residual on top of the nominal model: zero for SMC and ISMC,
``theta^T xi`` for AFSMC (3.40), with the adaptive law derived from (3.46)-(3.47) for
``e = x_d - x``: ``theta_dot = -(1/rho) S xi`` (ERRATA 6), projected onto ``|theta| <= theta_max``
(:mod:`.afsmc`). ISMC adds ``c_i`` times the integral of e to S (:mod:`.ismc`).

The three AFSMC loops - adaptation, approximation, control law - are separate parts of the
tick's kernel (:mod:`.kernel`), each switched on by a bit, so that they can run at separate
rates (Fig. 5); :meth:`~.law.ControlLaw.step` runs the ones due at a tick in that fixed order,
after computing the tracking errors once.
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from heli_common.params import NOMINAL, HeliParams
from heli_common.paramspec import ParamSpec
from heli_controller_node import kernel
from heli_controller_node.command_filter import CommandFilter
from heli_controller_node.config import SwitchingGains, vector_spec
from heli_controller_node.law import ControlLaw


def switching_specs(name: str, label: str, eta_position, eta_attitude) -> tuple[ParamSpec, ...]:
    """The switching section ``<name>.eta_position``, ``eta_attitude``, ``boundary_layer`` of a sliding law."""
    return (vector_spec(f"{name}.eta_position", eta_position, f"{label} switching gain eta per axis, m/s^2"),
            vector_spec(f"{name}.eta_attitude", eta_attitude, f"{label} switching gain eta per Euler angle, rad/s^2"),
            ParamSpec(f"{name}.boundary_layer", "float", 0.0, f"{label} boundary layer width (0 = sign(S))", 0.0, 1e6))


def switching_gains(values, name: str) -> SwitchingGains:
    """The switching section of law ``name`` from validated flat values."""
    return SwitchingGains(np.asarray(values[f"{name}.eta_position"], dtype=float), np.asarray(values[f"{name}.eta_attitude"], dtype=float),
                          values[f"{name}.boundary_layer"])


class SlidingController(ControlLaw):
    """The hierarchical sliding-mode law shared by SMC, AFSMC and ISMC.

    The arithmetic of a tick is :func:`heli_controller_node.kernel.step` (compiled); this
    object packs its gains into ``law_params`` and keeps the command filter, the integral of e,
    the learned weights and ``f_hat`` in ``law_state`` (the layouts of :mod:`.kernel`);
    :attr:`theta`, :attr:`xi`, :attr:`integral` and ``filter.x`` are views of it.
    A subclass sets ``name``, its SPECS and parse, and ``sets`` (fuzzy sets per input).
    """

    DIAGNOSTICS: ClassVar = {"e": kernel.OUT_E, "e_dot": kernel.OUT_E_DOT, "gamma_dot": kernel.OUT_GAMMA_DOT,
                             "attitude_command": kernel.OUT_ATTITUDE_COMMAND, "integral": kernel.OUT_INTEGRAL}
    kernel = kernel.step  # the class attribute of the protocol; below it, methods still see the module

    def sets(self, config) -> int:
        """Fuzzy sets per input of this law (1 placeholder set for a law without a fuzzy system)."""
        return 1

    def setup(self, config) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        n = self.sets(config)
        law = np.zeros(kernel.params_size(n))
        law[kernel.NSETS] = n
        self._pack(config, law)
        state = np.zeros(kernel.state_size(n))
        return law, state, np.zeros(kernel.OUTPUTS_SIZE)

    def __init__(self, config, params: HeliParams = NOMINAL) -> None:
        super().__init__(config, params)
        self._views()

    def _views(self) -> None:
        n = int(self.law_params[kernel.NSETS])
        s, rules = self.law_state, n * n
        self.filter.x = s[kernel.FILTER:kernel.FILTER + 9].reshape(3, 3)
        self.integral = s[kernel.Z:kernel.Z + 6]
        self.theta = s[kernel.THETA:kernel.THETA + 6 * rules].reshape(6, rules)
        self.xi = s[kernel.THETA + 6 * rules:kernel.THETA + 12 * rules].reshape(6, rules)

    @property
    def f_hat(self) -> np.ndarray:
        """The approximation ``f_hat`` (6,): the law's state (a view)."""
        return self.law_state[kernel.FHAT:kernel.FHAT + 6]

    def gains(self, config) -> SwitchingGains:
        """This law's switching section."""
        return config.sections[self.name]

    def _pack(self, config, law: np.ndarray) -> None:
        """Write the gains into ``law`` (the layout of :mod:`.kernel`)."""
        self.filter = CommandFilter(config.filter_omega, 1.0 / config.rates.control_hz, 3)
        self.c = np.concatenate([config.c_position, config.c_attitude])
        self.k = np.concatenate([config.k_position, config.k_attitude])
        g = self.gains(config)
        self.eta = np.concatenate([g.eta_position, g.eta_attitude])
        p = self.params
        law[kernel.C:kernel.C + 6] = self.c
        law[kernel.K:kernel.K + 6] = self.k
        law[kernel.ETA:kernel.ETA + 6] = self.eta
        law[kernel.BL] = g.boundary_layer
        law[kernel.TAN_TILT] = math.tan(math.radians(config.tilt_max_deg))
        law[kernel.MASS], law[kernel.GRAV] = p.m, p.g
        law[kernel.IXX], law[kernel.IYY], law[kernel.IZZ], law[kernel.IXZ] = p.Ixx, p.Iyy, p.Izz, p.Ixz
        law[kernel.DT_ADAPT] = 1.0 / config.rates.adaptation_hz
        law[kernel.DT_CONTROL] = 1.0 / config.rates.control_hz
        law[kernel.TRANSITION:kernel.TRANSITION + 9] = self.filter.transition.ravel()
        law[kernel.INPUT_GAIN:kernel.INPUT_GAIN + 3] = self.filter.input_gain
        n = int(law[kernel.NSETS])
        law[kernel.SETS + 6 * n:kernel.SETS + 6 * n + 6] = 1.0  # inverse widths of the placeholder sets (never read without fuzzy)
        law[kernel.SETS + 12 * n + 6:kernel.SETS + 12 * n + 12] = 1.0

    def retune(self, config) -> None:
        """Take new gains (same rates), keeping the filter state and what was learned or integrated.

        The command filter's pole is fixed at construction: changing it needs a new controller."""
        super().retune(config)
        self._views()

    def needs_fresh(self, config) -> bool:
        return config.filter_omega != self.config.filter_omega

    def reset(self) -> None:
        super().reset()
        self._views()
