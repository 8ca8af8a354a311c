"""Adaptive fuzzy sliding-mode control (3.43) with the adaptive law from (3.46)-(3.47): :class:`AFSMC`.

Its sections ``afsmc.*`` (switching gains, adaptation gains and bounds, the robust
modifications, the windup guard) and ``fuzzy.*`` (the sets of (3.38)-(3.40)). Three loops:
control, approximation ``f_hat = theta^T xi`` and adaptation ``theta_dot = -(1/rho) S xi``, each at
its own rate (Fig. 5).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from heli_common.params import NOMINAL, HeliParams
from heli_common.paramspec import ParamSpec
from heli_controller_node import kernel
from heli_controller_node.config import SwitchingGains
from heli_controller_node.fuzzy import FuzzyBasis
from heli_controller_node.sliding import SlidingController, switching_gains, switching_specs

_BIG = 1e6


@dataclass(frozen=True)
class AdaptiveGains(SwitchingGains):
    """AFSMC's section: its switching gains, the adaptive law's gains, bounds and robust
    modifications, and the fuzzy sets (rows x, y, z, phi, theta, psi)."""

    gain_position: float
    gain_attitude: float
    theta_max_position: float
    theta_max_attitude: float
    sigma_modification: float
    dead_zone_position: float
    dead_zone_attitude: float
    freeze_outside_domain: bool
    fuzzy_e_centers: np.ndarray  # (6, n)
    fuzzy_e_sigma: np.ndarray  # (6,)
    fuzzy_edot_centers: np.ndarray
    fuzzy_edot_sigma: np.ndarray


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
    LOOPS = ("control", "approximation", "adaptation")
    SPECS = switching_specs("afsmc", "AFSMC", [10.1, 14.6, 5.7], [16.0, 12.0, 2.4]) + (
        ParamSpec("afsmc.gain_position", "float", 60.0, "Adaptation gain 1/rho, position channels", 0.0, _BIG),
        ParamSpec("afsmc.gain_attitude", "float", 300.0, "Adaptation gain 1/rho, attitude channels", 0.0, _BIG),
        ParamSpec("afsmc.theta_max_position", "float", 8.0, "Projection bound on each position weight, m/s^2", 0.0, _BIG),
        ParamSpec("afsmc.theta_max_attitude", "float", 30.0, "Projection bound on each attitude weight, rad/s^2", 0.0, _BIG),
        ParamSpec("afsmc.sigma_modification", "float", 0.0, "Robust adaptation: leakage sigma of theta_dot = -(1/rho) S xi - sigma theta, "
                  "1/s (0 = the paper's law)", 0.0, _BIG),
        ParamSpec("afsmc.dead_zone_position", "float", 0.0, "Robust adaptation: no learning while |S| <= this, position channels, m/s "
                  "(0 = off)", 0.0, _BIG),
        ParamSpec("afsmc.dead_zone_attitude", "float", 0.0, "Robust adaptation: no learning while |S| <= this, attitude channels, rad/s "
                  "(0 = off)", 0.0, _BIG),
        ParamSpec("afsmc.freeze_outside_domain", "bool", False,
                  "Windup guard: hold a channel's weights while |S| is beyond its fuzzy domain (max |e_dot centre| + c max |e centre|)"),
        ParamSpec("fuzzy.position_e_centers", "float[]", [-1.0, -0.5, 0.0, 0.5, 1.0], "Centres of the position-error sets, m", -_BIG, _BIG),
        ParamSpec("fuzzy.position_e_sigma", "float", 0.25, "Width of the position-error sets, m", 1e-9, _BIG),
        ParamSpec("fuzzy.position_edot_centers", "float[]", [-2.0, -1.0, 0.0, 1.0, 2.0], "Centres of the velocity-error sets, m/s", -_BIG, _BIG),
        ParamSpec("fuzzy.position_edot_sigma", "float", 0.5, "Width of the velocity-error sets, m/s", 1e-9, _BIG),
        ParamSpec("fuzzy.attitude_e_centers", "float[]", [-0.2, -0.1, 0.0, 0.1, 0.2], "Centres of the attitude-error sets, rad", -_BIG, _BIG),
        ParamSpec("fuzzy.attitude_e_sigma", "float", 0.05, "Width of the attitude-error sets, rad", 1e-9, _BIG),
        ParamSpec("fuzzy.attitude_edot_centers", "float[]", [-1.0, -0.5, 0.0, 0.5, 1.0], "Centres of the attitude-rate-error sets, rad/s",
                  -_BIG, _BIG),
        ParamSpec("fuzzy.attitude_edot_sigma", "float", 0.25, "Width of the attitude-rate-error sets, rad/s", 1e-9, _BIG),
    )
    """AFSMC's section; the fuzzy sets are named ``fuzzy.*`` in the parameter file (the paper's (3.38))."""

    @classmethod
    def parse(cls, values) -> AdaptiveGains:
        v = values
        a = lambda k: np.asarray(v[k], dtype=float)  # noqa: E731
        pe, pd = a("fuzzy.position_e_centers"), a("fuzzy.position_edot_centers")
        ae, ad = a("fuzzy.attitude_e_centers"), a("fuzzy.attitude_edot_centers")
        if not (len(pe) == len(pd) == len(ae) == len(ad) >= 1):
            raise ValueError("fuzzy: all four centre lists must have the same length (sets per input)")
        g = switching_gains(v, cls.name)
        return AdaptiveGains(
            g.eta_position, g.eta_attitude, g.boundary_layer,
            gain_position=v["afsmc.gain_position"], gain_attitude=v["afsmc.gain_attitude"],
            theta_max_position=v["afsmc.theta_max_position"], theta_max_attitude=v["afsmc.theta_max_attitude"],
            sigma_modification=v["afsmc.sigma_modification"],
            dead_zone_position=v["afsmc.dead_zone_position"], dead_zone_attitude=v["afsmc.dead_zone_attitude"],
            freeze_outside_domain=v["afsmc.freeze_outside_domain"],
            fuzzy_e_centers=np.vstack([pe] * 3 + [ae] * 3),
            fuzzy_e_sigma=np.array([v["fuzzy.position_e_sigma"]] * 3 + [v["fuzzy.attitude_e_sigma"]] * 3),
            fuzzy_edot_centers=np.vstack([pd] * 3 + [ad] * 3),
            fuzzy_edot_sigma=np.array([v["fuzzy.position_edot_sigma"]] * 3 + [v["fuzzy.attitude_edot_sigma"]] * 3),
        )

    def __init__(self, config, params: HeliParams = NOMINAL, adaptation_sign: float = 1.0) -> None:
        self.adaptation_sign = adaptation_sign
        super().__init__(config, params)

    def sets(self, config) -> int:
        g: AdaptiveGains = config.sections[self.name]
        self.basis = FuzzyBasis(g.fuzzy_e_centers, g.fuzzy_e_sigma, g.fuzzy_edot_centers, g.fuzzy_edot_sigma)
        if self.basis.channels != 6:
            raise ValueError(f"fuzzy sets: need 6 channels, got {self.basis.channels}")
        return self.basis.e_centers.shape[1]

    def fuzzy_domain_s(self) -> np.ndarray:
        """``|S|`` (6,) at the edge of each channel's fuzzy domain: ``max |e_dot centre| + c max |e centre|``."""
        b = self.basis
        return np.abs(b.edot_centers).max(axis=1) + self.c * np.abs(b.e_centers).max(axis=1)

    def _pack(self, config, law: np.ndarray) -> None:
        super()._pack(config, law)
        g: AdaptiveGains = config.sections[self.name]
        b, n = self.basis, int(law[kernel.NSETS])
        self.gain = np.array([g.gain_position] * 3 + [g.gain_attitude] * 3) * self.adaptation_sign
        self.theta_max = np.array([g.theta_max_position] * 3 + [g.theta_max_attitude] * 3)
        law[kernel.GAIN:kernel.GAIN + 6] = self.gain
        law[kernel.THETA_MAX:kernel.THETA_MAX + 6] = self.theta_max
        law[kernel.FUZZY] = 1.0
        law[kernel.SIGMA_MOD] = g.sigma_modification
        law[kernel.DEAD_ZONE:kernel.DEAD_ZONE + 6] = [g.dead_zone_position] * 3 + [g.dead_zone_attitude] * 3
        law[kernel.S_FREEZE:kernel.S_FREEZE + 6] = self.fuzzy_domain_s() if g.freeze_outside_domain else 0.0
        sets = kernel.SETS
        law[sets:sets + 6 * n] = b.e_centers.ravel()
        law[sets + 6 * n:sets + 6 * n + 6] = b.e_inv
        law[sets + 6 * n + 6:sets + 12 * n + 6] = b.edot_centers.ravel()
        law[sets + 12 * n + 6:sets + 12 * n + 12] = b.edot_inv

    def retune(self, config) -> None:
        """New gains and adaptation gains/bounds; the weights are kept (then projected on the new bound).
        The fuzzy sets are fixed at construction."""
        super().retune(config)
        np.clip(self.theta, -self.theta_max.reshape(6, 1), self.theta_max.reshape(6, 1), out=self.theta)

    def needs_fresh(self, config) -> bool:
        old, new = self.config.sections[self.name], config.sections[self.name]
        return super().needs_fresh(config) or any(not np.array_equal(getattr(new, n), getattr(old, n)) for n in
                                                  ("fuzzy_e_centers", "fuzzy_edot_centers", "fuzzy_e_sigma", "fuzzy_edot_sigma"))
