"""Controller configuration: the parameter specs of ``heli_controller_node`` and their dataclass."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from heli_common.paramspec import ParamSpec, load_node_parameters, validate
from heli_common.rates import RATE_SPECS, Rates
from heli_controller_node import CONTROLLERS

NODE_NAME = "heli_controller_node"

_BIG = 1e6


def _vec(name: str, default, desc: str, low: float = 0.0, high: float = _BIG, strict_positive: bool = False) -> ParamSpec:
    return ParamSpec(name, "float[]", list(default), desc, low=(1e-9 if strict_positive else low), high=high, length=3)


CONTROLLER_SPECS: tuple[ParamSpec, ...] = RATE_SPECS + (
    ParamSpec("controller", "str", "afsmc", "Control law: afsmc (adaptive fuzzy SMC) or smc (traditional SMC, eq 3.34)", choices=CONTROLLERS),
    _vec("shared.c_position", [1.5, 1.5, 1.5], "Position sliding-surface slope c (S = e_dot + c e) per axis, 1/s", strict_positive=True),
    _vec("shared.k_position", [2.0, 2.0, 2.0], "Position linear reaching gain k per axis, 1/s"),
    _vec("shared.c_attitude", [15.0, 15.0, 10.0], "Attitude sliding-surface slope c per Euler angle, 1/s", strict_positive=True),
    _vec("shared.k_attitude", [20.0, 20.0, 10.0], "Attitude linear reaching gain k per Euler angle, 1/s"),
    ParamSpec("shared.filter_omega", "float", 30.0, "Desired-attitude command filter triple pole, rad/s", 0.1, 1e4),
    ParamSpec("shared.tilt_max_deg", "float", 35.0, "Limit on the desired thrust tilt from vertical, deg", 1.0, 80.0),
    ParamSpec("shared.design_uncertainty", "float", 0.2, "Relative parameter uncertainty covered by the SMC mismatch bound", 0.0, 0.9),
    _vec("shared.disturbance_bound", [1.0, 1.0, 1.0], "D: bound on the wind acceleration per axis, m/s^2"),
    _vec("smc.eta_position", [11.0, 13.6, 11.6], "SMC switching gain eta per axis, m/s^2"),
    _vec("smc.eta_attitude", [18.0, 12.9, 9.0], "SMC switching gain eta per Euler angle, rad/s^2"),
    ParamSpec("smc.boundary_layer", "float", 0.0, "SMC boundary layer width (0 = sign(S))", 0.0, _BIG),
    _vec("afsmc.eta_position", [10.1, 14.6, 5.7], "AFSMC switching gain eta per axis, m/s^2"),
    _vec("afsmc.eta_attitude", [16.0, 12.0, 2.4], "AFSMC switching gain eta per Euler angle, rad/s^2"),
    ParamSpec("afsmc.boundary_layer", "float", 0.0, "AFSMC boundary layer width (0 = sign(S))", 0.0, _BIG),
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
    ParamSpec("fuzzy.attitude_edot_centers", "float[]", [-1.0, -0.5, 0.0, 0.5, 1.0], "Centres of the attitude-rate-error sets, rad/s", -_BIG, _BIG),
    ParamSpec("fuzzy.attitude_edot_sigma", "float", 0.25, "Width of the attitude-rate-error sets, rad/s", 1e-9, _BIG),
)


@dataclass(frozen=True)
class SwitchingGains:
    """The non-shared part of one controller: eta per channel and the boundary layer."""

    eta_position: np.ndarray  # (3,) m/s^2
    eta_attitude: np.ndarray  # (3,) rad/s^2
    boundary_layer: float


@dataclass(frozen=True)
class ControllerConfig:
    """Everything the controllers need; built from validated flat parameters."""

    controller: str
    rates: Rates
    c_position: np.ndarray
    k_position: np.ndarray
    c_attitude: np.ndarray
    k_attitude: np.ndarray
    filter_omega: float
    tilt_max_deg: float
    design_uncertainty: float
    disturbance_bound: np.ndarray
    smc: SwitchingGains
    afsmc: SwitchingGains
    gain_position: float
    gain_attitude: float
    theta_max_position: float
    theta_max_attitude: float
    sigma_modification: float
    dead_zone_position: float
    dead_zone_attitude: float
    freeze_outside_domain: bool
    fuzzy_e_centers: np.ndarray  # (6, n): x, y, z, phi, theta, psi
    fuzzy_e_sigma: np.ndarray  # (6,)
    fuzzy_edot_centers: np.ndarray
    fuzzy_edot_sigma: np.ndarray

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any], strict: bool = False) -> ControllerConfig:
        """Validate flat (dotted) parameter values; missing ones take their defaults.

        Raises ValueError with the parameter's name for a bad value; for an unknown name too
        when ``strict``.
        """
        v = validate(CONTROLLER_SPECS, values, strict=strict)
        a = lambda k: np.asarray(v[k], dtype=float)  # noqa: E731
        pe, pd = a("fuzzy.position_e_centers"), a("fuzzy.position_edot_centers")
        ae, ad = a("fuzzy.attitude_e_centers"), a("fuzzy.attitude_edot_centers")
        if not (len(pe) == len(pd) == len(ae) == len(ad) >= 1):
            raise ValueError("fuzzy: all four centre lists must have the same length (sets per input)")
        return cls(
            controller=v["controller"],
            rates=Rates.from_parameters(v),
            c_position=a("shared.c_position"),
            k_position=a("shared.k_position"),
            c_attitude=a("shared.c_attitude"),
            k_attitude=a("shared.k_attitude"),
            filter_omega=v["shared.filter_omega"],
            tilt_max_deg=v["shared.tilt_max_deg"],
            design_uncertainty=v["shared.design_uncertainty"],
            disturbance_bound=a("shared.disturbance_bound"),
            smc=SwitchingGains(a("smc.eta_position"), a("smc.eta_attitude"), v["smc.boundary_layer"]),
            afsmc=SwitchingGains(a("afsmc.eta_position"), a("afsmc.eta_attitude"), v["afsmc.boundary_layer"]),
            gain_position=v["afsmc.gain_position"],
            gain_attitude=v["afsmc.gain_attitude"],
            theta_max_position=v["afsmc.theta_max_position"],
            theta_max_attitude=v["afsmc.theta_max_attitude"],
            sigma_modification=v["afsmc.sigma_modification"],
            dead_zone_position=v["afsmc.dead_zone_position"],
            dead_zone_attitude=v["afsmc.dead_zone_attitude"],
            freeze_outside_domain=v["afsmc.freeze_outside_domain"],
            fuzzy_e_centers=np.vstack([pe] * 3 + [ae] * 3),
            fuzzy_e_sigma=np.array([v["fuzzy.position_e_sigma"]] * 3 + [v["fuzzy.attitude_e_sigma"]] * 3),
            fuzzy_edot_centers=np.vstack([pd] * 3 + [ad] * 3),
            fuzzy_edot_sigma=np.array([v["fuzzy.position_edot_sigma"]] * 3 + [v["fuzzy.attitude_edot_sigma"]] * 3),
        )

    @classmethod
    def from_file(cls, path: Path | str | None = None, overrides: Mapping[str, Any] | None = None) -> ControllerConfig:
        """Load the controller's section (and ``/**``) of a params file, then apply ``overrides``."""
        values = load_node_parameters(NODE_NAME, path)
        values.update(overrides or {})
        return cls.from_parameters(values, strict=True)
