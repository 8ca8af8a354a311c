"""Controller configuration: the parameter specs of ``heli_controller_node`` and their dataclass."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from heli_common.paramspec import ParamSpec, load_node_parameters, validate
from heli_common.rates import RATE_SPECS, Rates
from heli_controller_node import law_names

NODE_NAME = "heli_controller_node"

_BIG = 1e6


def _vec(name: str, default, desc: str, low: float = 0.0, high: float = _BIG, strict_positive: bool = False) -> ParamSpec:
    return ParamSpec(name, "float[]", list(default), desc, low=(1e-9 if strict_positive else low), high=high, length=3)


vector_spec = _vec
"""A ``float[]`` of 3 (per axis or per Euler angle), for the laws' sections too."""


SHARED_SPECS: tuple[ParamSpec, ...] = (
    _vec("shared.c_position", [1.5, 1.5, 1.5], "Position sliding-surface slope c (S = e_dot + c e) per axis, 1/s", strict_positive=True),
    _vec("shared.k_position", [2.0, 2.0, 2.0], "Position linear reaching gain k per axis, 1/s"),
    _vec("shared.c_attitude", [15.0, 15.0, 10.0], "Attitude sliding-surface slope c per Euler angle, 1/s", strict_positive=True),
    _vec("shared.k_attitude", [20.0, 20.0, 10.0], "Attitude linear reaching gain k per Euler angle, 1/s"),
    ParamSpec("shared.filter_omega", "float", 30.0, "Desired-attitude command filter triple pole, rad/s", 0.1, 1e4),
    ParamSpec("shared.tilt_max_deg", "float", 35.0, "Limit on the desired thrust tilt from vertical, deg", 1.0, 80.0),
    ParamSpec("shared.design_uncertainty", "float", 0.2, "Relative parameter uncertainty covered by the SMC mismatch bound", 0.0, 0.9),
    _vec("shared.disturbance_bound", [1.0, 1.0, 1.0], "D: bound on the wind acceleration per axis, m/s^2"),
)
"""The gains every law that has them shares (README "Comparing laws": laws share every gain they have in common)."""

COMPENSATION_SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("compensation.delay_s", "float", 0.0, "Actuator transport delay the predictor looks ahead over, s, rounded to "
              "whole control periods (heli_controller_node/predictor.py); 0: off, the paper", 0.0, 1.0, read_only=True),
    ParamSpec("compensation.flapping_tau_s", "float", 0.0, "Flapping lag whose rate damping (the tip-path plane lagging the body "
              "rate) the command adds back, s (heli_controller_node/predictor.py); 0: off, the paper", 0.0, 10.0, read_only=True),
)
"""Delay compensation, in front of every law (the actuators' model, not a gain: the same for every law)."""


def controller_specs() -> tuple[ParamSpec, ...]:
    """Every parameter of the controller node: rates, the law's name, the shared gains, then
    each registered law's own section (:attr:`heli_controller_node.law.ControlLaw.SPECS`)."""
    from heli_controller_node.registry import law_specs

    names = law_names()
    choice = ParamSpec("controller", "str", "afsmc", "Control law, one of the registered laws: " + ", ".join(names), choices=names)
    return RATE_SPECS + (choice, STATE_INPUT_SPEC) + SHARED_SPECS + COMPENSATION_SPECS + law_specs()


STATE_INPUTS = ("plant", "estimate")
STATE_INPUT_SPEC = ParamSpec("state_input", "str", "plant", "The state the law reads: plant (/heli/pose, /heli/twist) or estimate "
                             "(heli_estimator_node's /heli/estimate/pose and /heli/estimate/twist, with a sensor suite)",
                             choices=STATE_INPUTS, read_only=True)


def __getattr__(name: str):
    if name == "CONTROLLER_SPECS":  # computed: a law installed after this import has its section in it
        return controller_specs()
    raise AttributeError(name)


@dataclass(frozen=True)
class SwitchingGains:
    """The non-shared part of one controller: eta per channel and the boundary layer."""

    eta_position: np.ndarray  # (3,) m/s^2
    eta_attitude: np.ndarray  # (3,) rad/s^2
    boundary_layer: float


@dataclass(frozen=True)
class ControllerConfig:
    """Everything the laws need, built from validated flat parameters: the shared gains and
    rates, and each registered law's section by name (``config.sections["smc"]``, also ``config.smc``)."""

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
    sections: Mapping[str, Any] = field(default_factory=dict)
    compensation_delay_s: float = 0.0
    compensation_flapping_tau_s: float = 0.0

    def __getattr__(self, name: str) -> Any:
        sections = self.__dict__.get("sections")
        if sections is not None and not name.startswith("_") and name in sections:
            return sections[name]
        raise AttributeError(f"{type(self).__name__} has no attribute or law section {name!r}")

    def with_section(self, name: str, section: Any) -> ControllerConfig:
        """This configuration with law ``name``'s section replaced."""
        return replace(self, sections={**self.sections, name: section})

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any], strict: bool = False) -> ControllerConfig:
        """Validate flat (dotted) parameter values; missing ones take their defaults.

        Raises ValueError with the parameter's name for a bad value; for an unknown name too
        when ``strict``.
        """
        from heli_controller_node.registry import law_classes

        v = validate(controller_specs(), values, strict=strict)
        a = lambda k: np.asarray(v[k], dtype=float)  # noqa: E731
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
            sections={name: law.parse(v) for name, law in law_classes().items()},
            compensation_delay_s=v["compensation.delay_s"],
            compensation_flapping_tau_s=v["compensation.flapping_tau_s"],
        )

    @classmethod
    def from_file(cls, path: Path | str | None = None, overrides: Mapping[str, Any] | None = None) -> ControllerConfig:
        """Load the controller's section (and ``/**``) of a params file, then apply ``overrides``."""
        values = load_node_parameters(NODE_NAME, path)
        values.update(overrides or {})
        return cls.from_parameters(values, strict=True)
